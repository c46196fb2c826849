"""Hardening, second pass (issue 30): writers outside the store, damaged store files, stale caches,
locks. Each test fails on the code before the fix (docs/hardening.md: hazard -> test -> behaviour)."""

from __future__ import annotations

import fcntl
import json
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import FIXTURES, ROOT, InlineExecutor, TextJob, spinup


def _objects(job: TextJob) -> Path:
    return job.root / ".spinup" / "objects"


def _object_of(job: TextJob, node: str, report: str = "r.json") -> Path:
    digest = json.loads((job.root / report).read_text())["outputs"][node]["files"]["text.txt"]
    return _objects(job) / digest[:2] / digest


# -- writers outside the store --------------------------------------------------------------------


def test_report_never_writes_through_a_planted_symlink(textjob: TextJob):
    textjob.make()
    dest = textjob.root / "rep"
    dest.mkdir()
    victim, victim2 = textjob.root / "thesis.tex", textjob.root / "notes.txt"
    victim.write_text("years of work")
    victim2.write_text("mine")
    (dest / "index.html.part").symlink_to(victim)  # the old temp name
    (dest / "index.html").symlink_to(victim2)
    spinup("report", "job.toml", "rep", cwd=textjob.root)
    assert victim.read_text() == "years of work" and victim2.read_text() == "mine"
    page = dest / "index.html"
    assert page.is_file() and not page.is_symlink() and "spinup report" in page.read_text()


def test_make_report_json_never_writes_through_a_symlink(textjob: TextJob):
    victim = textjob.root / "thesis.tex"
    victim.write_text("years of work")
    (textjob.root / "r.json").symlink_to(victim)
    spinup("make", "job.toml", "--report", "r.json", cwd=textjob.root)
    assert victim.read_text() == "years of work"
    assert not (textjob.root / "r.json").is_symlink() and json.loads((textjob.root / "r.json").read_text())["tasks"]


# -- damaged store files ---------------------------------------------------------------------------


def test_a_damaged_run_record_makes_gc_refuse_and_verify_report_it(textjob: TextJob):
    textjob.make()
    (record,) = (textjob.root / ".spinup" / "refs" / "runs").glob("*.json")
    data = bytearray(record.read_bytes())
    data[0] ^= 0x01  # one flipped byte
    record.write_bytes(bytes(data))
    v = spinup("store", "verify", cwd=textjob.root, check=False)
    assert v.returncode == 1 and record.name in v.stdout and "damaged run record" in v.stdout, v.stdout
    g = spinup("store", "gc", cwd=textjob.root, check=False)
    lines = g.stderr.strip().splitlines()
    assert g.returncode == 1 and len(lines) == 1 and record.name in lines[0] and "gc deletes nothing" in lines[0], g.stderr
    assert set(textjob.make().values()) == {"cached"}  # nothing was collected; the make rewrote the record
    g = spinup("store", "gc", cwd=textjob.root)
    assert "removed 0 results" in g.stdout and set(textjob.make().values()) == {"cached"}


@pytest.mark.parametrize("kind", ["symlink", "directory"])
def test_an_object_that_is_not_a_regular_file_is_corrupt_and_rebuilt(textjob: TextJob, kind: str):
    textjob.make()
    obj = _object_of(textjob, "a:wf_strip")
    good = obj.read_bytes()
    st = os.stat(obj)
    obj.unlink()
    if kind == "symlink":  # pointing at a rotten copy with the sealed size and mtime: stat alone says intact
        rotten = textjob.root / "rotten"
        rotten.write_bytes(bytes([good[0] ^ 0x20]) + good[1:])
        os.utime(rotten, ns=(st.st_atime_ns, st.st_mtime_ns))
        obj.symlink_to(rotten)
    else:
        obj.mkdir()
    textjob.params["wf_upper"] = "repeat = 2"  # wf_upper must read the object now
    textjob.write()
    s = textjob.make()
    assert s[("wf_strip", "a")] == "ran" and s[("wf_upper", "a")] == "ran", s
    assert obj.is_file() and not obj.is_symlink() and obj.read_bytes() == good
    upper = json.loads((textjob.root / "r.json").read_text())["outputs"]["a:wf_upper"]["files"]["text.txt"]
    assert (_objects(textjob) / upper[:2] / upper).read_text() == "DRAWING A" * 2
    spinup("store", "verify", cwd=textjob.root)


@pytest.mark.parametrize("kind", ["symlink", "directory"])
def test_verify_quarantines_an_object_that_is_not_a_regular_file(textjob: TextJob, kind: str):
    textjob.make()
    obj = _object_of(textjob, "a:wf_strip")
    good = obj.read_bytes()
    obj.unlink()
    if kind == "symlink":
        (textjob.root / "copy").write_bytes(good)  # even with the right bytes: the store holds files, not links
        obj.symlink_to(textjob.root / "copy")
    else:
        obj.mkdir()
    v = spinup("store", "verify", cwd=textjob.root, check=False)
    assert v.returncode == 1 and obj.name in v.stdout, v.stdout
    assert not os.path.lexists(obj) and list((textjob.root / ".spinup" / "quarantine").glob(obj.name + "*"))
    assert textjob.make()[("wf_strip", "a")] == "ran" and obj.read_bytes() == good


def test_a_stale_stat_cache_row_is_rehashed_not_a_permanent_failure(textjob: TextJob):
    import time as _t

    first = textjob.make()
    assert set(first.values()) == {"ran"}
    _t.sleep(2.1)  # past the racy window, so this make records the rows
    textjob.make()
    db = textjob.root / ".spinup" / "statcache.sqlite"
    with sqlite3.connect(db) as c:
        n = c.execute("UPDATE stats2 SET digest = ? WHERE path LIKE ?", ("0" * 32, "%a.txt")).rowcount
    assert n == 1
    for _ in range(2):  # it used to fail on every run ("changed while the build was running")
        s = textjob.make()
        assert set(s.values()) == {"cached"}, s


def test_store_du_names_a_damaged_action_entry(textjob: TextJob):
    textjob.make()
    entry = next((textjob.root / ".spinup" / "actions").rglob("*.json"))
    entry.write_text(json.dumps({"key": entry.stem, "task": "wf_strip"}))  # no outputs
    p = spinup("store", "du", cwd=textjob.root)
    assert f"damaged result {entry.stem}" in p.stdout and "internal error" not in p.stderr, p.stdout + p.stderr
    g = spinup("store", "gc", "-n", cwd=textjob.root)
    assert f"damaged result {entry.stem}" in g.stdout


# -- names and messages ----------------------------------------------------------------------------


def test_a_pin_name_with_a_trailing_newline_is_refused(textjob: TextJob):
    from spinup import runs
    from spinup.errors import StoreError
    from store import Store
    from store.objects import is_digest

    with pytest.raises(StoreError, match="pin name"):
        runs.make(runs.load(textjob.path), Store(textjob.root / ".spinup"), InlineExecutor(), lambda e: None,
                  pin="rel\n")
    assert not (textjob.root / ".spinup" / "refs" / "pins").exists()
    assert not is_digest("0" * 32 + "\n")
    from spinup.job import Character  # job names: pydantic's Rust regex, where "$" is the end of the text

    with pytest.raises(ValueError):
        Character(name="a\n", drawing="d.png")


def test_ansi_escapes_in_a_path_are_escaped(textjob: TextJob):
    p = spinup("make", "j\x1b[31mred.toml", cwd=textjob.root, check=False)
    assert "\x1b" not in p.stderr and "\\x1b[31mred.toml" in p.stderr, repr(p.stderr)


def test_a_make_waiting_on_the_store_lock_says_so(textjob: TextJob):
    textjob.make()
    lock = textjob.root / ".spinup" / "locks" / "store.lock"
    fd = os.open(lock, os.O_RDWR)
    fcntl.flock(fd, fcntl.LOCK_EX)  # as store gc holds it
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(FIXTURES), str(ROOT)])}
    p = subprocess.Popen([sys.executable, "-m", "spinup.cli", "make", "job.toml"], cwd=textjob.root, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        time.sleep(4.0)  # start-up plus the 1 s grace
        assert p.poll() is None  # still waiting
    finally:
        os.close(fd)
    out, _ = p.communicate(timeout=120)
    assert p.returncode == 0 and "waiting for the store lock" in out.splitlines()[0], out
