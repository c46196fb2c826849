"""The store under crashes, concurrent writers and corruption: nothing partial or corrupt is served."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import FIXTURES, ROOT, TextJob, spinup, statuses


def popen_make(job: TextJob, report: str) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(FIXTURES), str(ROOT)])}
    return subprocess.Popen([sys.executable, "-m", "spinup.cli", "make", "job.toml", "--report", report],
                            cwd=job.root, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            start_new_session=True, text=True)


def outputs(job: TextJob, report: str = "r.json") -> dict:
    return json.loads((job.root / report).read_text())["outputs"]


def object_of(job: TextJob, node: str, report: str = "r.json") -> Path:
    digest = outputs(job, report)[node]["files"]["text.txt"]
    return job.root / ".spinup" / "objects" / digest[:2] / digest


@pytest.mark.parametrize("finished", [1, 3, 5, 8])
def test_sigkill_at_any_moment_leaves_nothing_partial(tmp_path: Path, finished: int):
    job = TextJob(tmp_path, chars=("a", "b", "c"), motions=("walk",))
    job.params["wf_strip"] = "sleep = 0.5"  # every strip writes half its file, sleeps, then finishes
    job.write()
    total = 10  # 4 strips, 3 uppers, 3 joins
    actions = tmp_path / ".spinup" / "actions"
    p = popen_make(job, "killed.json")
    deadline = time.monotonic() + 60
    while len(list(actions.rglob("*.json"))) < finished and p.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)  # kill once `finished` results exist: a moment chosen by progress, not by the clock
    os.killpg(p.pid, signal.SIGKILL)  # the make and its workers, mid-flight
    p.wait()
    done_at_kill = len(list(actions.rglob("*.json")))
    assert 0 < done_at_kill < total, f"the kill did not land mid-build ({done_at_kill}/{total} finished)"
    spinup("store", "verify", cwd=tmp_path)
    for entry in (tmp_path / ".spinup" / "actions").rglob("*.json"):
        doc = json.loads(entry.read_text())  # every visible result is complete and intact
        for meta in doc["outputs"]["entries"].values():
            obj = tmp_path / ".spinup" / "objects" / meta["digest"][:2] / meta["digest"]
            assert obj.stat().st_size == meta["size"]
    before = len(list((tmp_path / ".spinup" / "actions").rglob("*.json")))
    st = job.make()
    assert list(st.values()).count("cached") == before  # finished work is kept, only the rest re-runs
    spinup("export", "job.toml", "out", cwd=tmp_path)
    assert (tmp_path / "out" / "c" / "walk" / "wf_join" / "text.txt").read_text() == "DRAWING C+motion walk"


def test_concurrent_makes_share_work_and_both_succeed(tmp_path: Path):
    job = TextJob(tmp_path, chars=("a", "b", "c"), motions=("walk",))
    job.params["wf_strip"] = "sleep = 0.4"
    job.write()
    (tmp_path / ".spinup").mkdir()  # both start on an initialised, empty store
    procs = [popen_make(job, f"r{i}.json") for i in range(2)]
    for p in procs:
        out, err = p.communicate(timeout=120)
        assert p.returncode == 0, err
    r0, r1 = statuses(tmp_path / "r0.json"), statuses(tmp_path / "r1.json")
    assert set(r0) == set(r1)
    for node in r0:
        assert sorted([r0[node], r1[node]]) == ["cached", "ran"] or r0[node] == r1[node] == "cached", node
    ran = sum(v == "ran" for v in r0.values()) + sum(v == "ran" for v in r1.values())
    assert ran == len(r0)  # each task ran exactly once between the two processes
    assert outputs(job, "r0.json") == outputs(job, "r1.json")
    spinup("store", "verify", cwd=tmp_path)


@pytest.mark.parametrize("damage", ["flip", "truncate", "delete"])
def test_damaged_object_is_a_miss_and_rebuilt(textjob: TextJob, damage: str):
    textjob.make()
    obj = object_of(textjob, "a:wf_upper")
    good = obj.read_bytes()
    if damage == "flip":
        os.chmod(obj, 0o644)
        with open(obj, "r+b") as f:
            f.seek(3)
            b = f.read(1)
            f.seek(3)
            f.write(bytes([b[0] ^ 0x01]))
    elif damage == "truncate":
        os.chmod(obj, 0o644)
        os.truncate(obj, 2)
    else:
        obj.unlink()
    st = textjob.make()
    assert st[("wf_upper", "a")] == "ran"
    assert st[("wf_join", "a/walk")] == "cached"  # rebuilt bytes are identical: dependents stay cached
    assert obj.read_bytes() == good
    spinup("store", "verify", cwd=textjob.root)


def test_silent_corruption_is_never_served_and_verify_quarantines(textjob: TextJob):
    textjob.make()
    obj = object_of(textjob, "a:wf_strip")
    st = os.stat(obj)
    os.chmod(obj, 0o644)
    data = bytearray(obj.read_bytes())
    data[0] ^= 0x20
    obj.write_bytes(bytes(data))
    os.utime(obj, ns=(st.st_atime_ns, st.st_mtime_ns))  # bit rot: same size, same mtime
    textjob.params["wf_upper"] = "repeat = 2"  # wf_upper must now read the corrupt object
    textjob.write()
    # the reader quarantines it, the scheduler rebuilds the producer and runs the reader again, in one make
    st2 = textjob.make()
    assert st2[("wf_strip", "a")] == "ran" and st2[("wf_upper", "a")] == "ran"
    assert (textjob.root / ".spinup" / "quarantine" / obj.name).exists()
    assert obj.read_bytes() != bytes(data)  # the rebuilt object, not the rotten one
    spinup("store", "verify", cwd=textjob.root)


def test_workers_exit_when_the_make_is_killed(tmp_path: Path):
    job = TextJob(tmp_path, chars=("a", "b"), motions=("walk",))
    job.params["wf_strip"] = "sleep = 30"  # long tasks: the workers are busy when the make dies
    job.write()
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(FIXTURES), str(ROOT)])}
    p = subprocess.Popen([sys.executable, "-m", "spinup.cli", "make", "job.toml", "-j", "2"], cwd=job.root, env=env,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)

    def workers() -> list[str]:
        out = subprocess.run(["ps", "-eww", "-o", "pid,args"], capture_output=True, text=True).stdout
        return [line for line in out.splitlines() if "forkserver" in line and str(tmp_path) in line]

    deadline = time.monotonic() + 10
    while len(workers()) < 2 and time.monotonic() < deadline:
        time.sleep(0.2)
    assert workers(), "the make never started its workers"
    time.sleep(1.0)
    p.kill()  # only the CLI: its workers must notice on their own
    p.wait()
    deadline = time.monotonic() + 10
    while workers() and time.monotonic() < deadline:
        time.sleep(0.5)
    assert not workers()
