"""Engine hardening (issue 13) through the real CLI and the runs API: nothing a user owns is lost,
overwritten or written outside the folders they named; every object a task gets is re-hashed."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from conftest import InlineExecutor, TextJob, spinup


def test_store_option_refuses_a_folder_that_is_not_a_store(textjob: TextJob):
    home = textjob.root / "home"
    home.mkdir()
    (home / "notes.txt").write_text("mine")
    p = spinup("make", "job.toml", "--store", "home", cwd=textjob.root, check=False)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 1 and len(lines) == 1 and "not empty" in lines[0], p.stderr
    g = spinup("--store", "home", "store", "gc", cwd=textjob.root, check=False)
    assert g.returncode != 0 and "no store" in g.stderr
    assert sorted(x.name for x in home.iterdir()) == ["notes.txt"]  # nothing written, nothing deleted


def test_a_variant_run_never_replaces_the_jobs_run_record(textjob: TextJob):
    """`spinup eval motion --sheet` reloads the job with other params and cameras: gc must keep the job's results."""
    from spinup import runs
    from store import Store, maintenance

    st = Store(textjob.root / ".spinup")
    full = runs.load(textjob.path)
    runs.make(full, st, InlineExecutor(), lambda e: None)
    variant = runs.load(textjob.path, (), params={"wf_upper": {"repeat": 2}})
    assert variant.job_id != full.job_id
    runs.make(variant, st, InlineExecutor(), lambda e: None)
    with st.session_lock(exclusive=True):
        maintenance.gc(st)
    again = runs.dry_run(runs.load(textjob.path), st)
    assert {o.status for o in again.values()} == {"cached"}  # the job's results survived the variant and gc


def test_a_silently_corrupted_ingested_input_is_never_served(textjob: TextJob):
    from store import hash_bytes

    textjob.make()
    digest = hash_bytes((textjob.root / "a.txt").read_bytes())
    obj = textjob.root / ".spinup" / "objects" / digest[:2] / digest
    st = os.stat(obj)
    os.chmod(obj, 0o644)
    data = bytearray(obj.read_bytes())
    data[3] ^= 0x20  # "drawing a" -> "drAwing a" in the store's copy: same size, same mtime
    obj.write_bytes(bytes(data))
    os.utime(obj, ns=(st.st_atime_ns, st.st_mtime_ns))
    textjob.params["wf_strip"] = "sleep = 0.001"  # the strips re-run and read the ingested sources
    textjob.write()
    textjob.make()
    spinup("export", "job.toml", "out", cwd=textjob.root)
    assert (textjob.root / "out" / "a" / "wf_strip" / "text.txt").read_text() == "drawing a"
    assert (textjob.root / ".spinup" / "quarantine" / digest).exists()
    spinup("store", "verify", cwd=textjob.root)


def test_export_never_follows_a_symlink_in_dir(textjob: TextJob):
    textjob.make()
    outside = textjob.root / "outside"
    outside.mkdir()
    out = textjob.root / "out"
    out.mkdir()
    (out / "a").symlink_to(outside)
    p = spinup("export", "job.toml", "out", cwd=textjob.root, check=False)
    lines = p.stderr.strip().splitlines()
    assert p.returncode == 1 and len(lines) == 1 and "symlink" in lines[0], p.stderr
    assert list(outside.iterdir()) == []  # nothing written outside DIR
    (out / "a").unlink()
    victim = outside / "victim.txt"
    victim.write_text("keep")
    (out / "b" / "wf_strip").mkdir(parents=True)
    (out / "b" / "wf_strip" / "text.txt").symlink_to(victim)
    spinup("export", "job.toml", "out", cwd=textjob.root)
    assert victim.read_text() == "keep"  # the symlink was replaced, not written through
    assert (out / "b" / "wf_strip" / "text.txt").read_text() == "drawing b"
    assert not list(out.rglob(".*spinup-*"))  # no temp file left behind


def test_a_bad_pin_name_cannot_write_outside_the_store(textjob: TextJob):
    p = spinup("make", "job.toml", "--pin", "../../escaped", cwd=textjob.root, check=False)
    assert p.returncode == 1 and "pin" in p.stderr.strip().splitlines()[-1]
    assert not (textjob.root.parent / "escaped.json").exists()


def test_device_and_thread_share_reach_a_dask_worker(tmp_path: Path):
    pytest.importorskip("distributed")
    (tmp_path / "a.txt").write_text("a")
    (tmp_path / "job.toml").write_text('workflow = "envwf"\n[[characters]]\nname = "a"\ndrawing = "a.txt"\n')
    spinup("make", "job.toml", "--executor", "dask", "-j", "2", "--device", "cpu", cwd=tmp_path,
           env={"SPINUP_THREADS": "", "SPINUP_DEVICE": ""})  # nothing inherited: only the spec carries them
    spinup("export", "job.toml", "out", cwd=tmp_path)
    device, threads, pid = (tmp_path / "out" / "a" / "wf_env" / "env.txt").read_text().split()
    assert (device, threads) == ("cpu", str(max(1, (os.cpu_count() or 1) // 2))) and int(pid) != os.getpid()
