"""Store hardening (issue 13): what a store adopts and deletes, permissions, durability, integrity."""

from __future__ import annotations

import json
import os
import stat
import threading
import time
from pathlib import Path

import pytest

import store.objects as objects
import store.statcache as statcache
from spinup.errors import CorruptObjectError, StoreError
from store import Store, maintenance
from store.objects import SEALED_MTIME_NS, hash_bytes


@pytest.fixture
def st(tmp_path: Path) -> Store:
    return Store(tmp_path / "s").init()


# -- data loss ---------------------------------------------------------------------------------------


def test_a_store_is_never_created_in_a_non_empty_folder(tmp_path: Path):
    home = tmp_path / "home"
    home.mkdir()
    (home / "thesis.tex").write_text("years of work")
    with pytest.raises(StoreError, match="not empty"):
        Store(home).init()
    assert sorted(p.name for p in home.iterdir()) == ["thesis.tex"]  # no FORMAT marker, nothing adopted
    with pytest.raises(StoreError):
        maintenance.gc(Store(home))
    assert (home / "thesis.tex").read_text() == "years of work"
    Store(tmp_path / "empty").init()  # a missing folder is fine
    (tmp_path / "e2").mkdir()
    Store(tmp_path / "e2").init()  # and so is an empty one


def test_a_dry_run_writes_nothing_into_a_folder_that_is_not_a_store(tmp_path: Path):
    (tmp_path / "f.txt").write_text("x")
    sc = Store(tmp_path).stats
    sc.digest(tmp_path / "f.txt")
    sc.flush()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["f.txt"]


def test_gc_deletes_only_what_the_store_wrote(st: Store):
    keep = {
        st.root / "objects" / "notes.txt": "mine",  # not a shard
        st.root / "objects" / "ab" / "holiday.jpg": "photo",  # not a digest
        st.root / "logs" / "diary.log": "mine",  # not a key
        st.root / "tmp" / "draft.txt": "mine",  # not a temp name the store uses
        st.root / "locks" / "mine.lock": "mine",
    }
    for p, text in keep.items():
        p.parent.mkdir(parents=True, exist_ok=True)
        p.write_text(text)
        os.utime(p, (0, 0))  # old: a tmp-age rule alone would delete it
    orphan = st.objects.put_bytes(b"unreferenced")
    old_tmp = st.root / "tmp" / "obj-leftover"
    old_tmp.write_bytes(b"partial")
    os.utime(old_tmp, (0, 0))
    key = "0" * 32
    with st.actions.lock(key):
        pass
    with st.session_lock(exclusive=True):
        rep = maintenance.gc(st)
    assert orphan in rep.objects and not st.objects.path(orphan).exists()
    assert not old_tmp.exists()
    assert all(p.read_text() == t for p, t in keep.items())  # every foreign file survives
    assert f"{key}.lock" in rep.locks and not (st.root / "locks" / f"{key}.lock").exists()  # gc cleans locks/


def test_verify_waits_for_the_store_lock(st: Store):
    st.objects.put_bytes(b"x")
    done = threading.Event()
    with st.session_lock():  # a make is running
        t = threading.Thread(target=lambda: (maintenance.verify(st), done.set()))
        t.start()
        time.sleep(0.5)
        assert not done.is_set()  # verify does not race the make
    t.join(10)
    assert done.is_set()


def test_run_records_are_merged_under_a_lock(st: Store, monkeypatch):
    """Two makes of one job with different targets: each keeps the other's entries."""
    from spinup import runs

    class Node:
        def __init__(self, nid):
            self.id = nid

    class O:
        status = "ran"

        def __init__(self, key):
            self.key = key

    class Loaded:
        job_id = "job1"
        variant = ""

        class job:  # noqa: N801
            path = "job.toml"

        class graph:  # noqa: N801
            nodes = {"a:t": 1, "b:t": 1}

    real = st.actions.read_ref

    def slow_read(kind, name):
        doc = real(kind, name)
        time.sleep(0.3)  # both makes read before either writes, without the lock
        return doc

    monkeypatch.setattr(st.actions, "read_ref", slow_read)
    ts = [threading.Thread(target=runs._record, args=(st, Loaded, {nid: O(k)}, None))
          for nid, k in (("a:t", "1" * 32), ("b:t", "2" * 32))]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert real("runs", "job1")["nodes"] == {"a:t": "1" * 32, "b:t": "2" * 32}


def test_objects_respect_the_umask_and_the_source_mode(st: Store, tmp_path: Path):
    old = os.umask(0o077)
    try:
        d = st.objects.put_bytes(b"private drawing")
    finally:
        os.umask(old)
    assert stat.S_IMODE(st.objects.path(d).stat().st_mode) == 0o400
    src = tmp_path / "drawing.png"
    src.write_bytes(b"another private drawing")
    os.chmod(src, 0o600)
    old = os.umask(0o022)
    try:
        d2, _ = st.objects.put_file(src)
    finally:
        os.umask(old)
    assert stat.S_IMODE(st.objects.path(d2).stat().st_mode) == 0o400  # never wider than the source


def test_new_shard_directories_are_fsynced_in_their_parent(st: Store, monkeypatch):
    synced = []
    real = objects.fsync_dir
    monkeypatch.setattr(objects, "fsync_dir", lambda p: synced.append(Path(p)) or real(p))
    d = st.objects.put_bytes(b"first object of its shard")
    assert st.objects.objects in synced  # the new objects/ab entry is durable in objects/
    assert st.objects.path(d).parent in synced  # and the object's entry in objects/ab


# -- integrity ---------------------------------------------------------------------------------------


def test_stat_cache_notices_a_same_size_rewrite_that_keeps_the_mtime(tmp_path: Path, monkeypatch):
    Store(tmp_path / "s").init()
    monkeypatch.setattr(statcache, "RACY_NS", 0)
    f = tmp_path / "drawing.png"
    f.write_bytes(b"a" * 100)
    old = 1_600_000_000_000_000_000
    os.utime(f, ns=(old, old))
    sc = statcache.StatCache(tmp_path / "s" / "statcache.sqlite")
    assert sc.digest(f)[0] == hash_bytes(b"a" * 100)
    sc.flush()
    time.sleep(0.05)  # a later ctime tick
    with open(f, "r+b") as fh:  # `cp -p` / `rsync -t`: same size, same inode, mtime restored
        fh.write(b"b" * 100)
    os.utime(f, ns=(old, old))
    sc2 = statcache.StatCache(tmp_path / "s" / "statcache.sqlite")
    assert sc2.digest(f)[0] == hash_bytes(b"b" * 100)


def _open_stat_cache_at(root: str, t0: float, n: int) -> None:
    statcache.RACY_NS = 0
    sc = statcache.StatCache(Path(root) / "statcache.sqlite")
    f = Path(root) / f"in{n}.bin"
    f.write_bytes(bytes([n]) * 64)
    while time.time() < t0:  # every process opens the brand-new database in the same instant
        pass
    sc.digest(f)
    sc.flush()


def test_stat_cache_opened_by_processes_at_once_never_fails(tmp_path: Path):
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    for trial in range(12):  # before the open lock, about one process in 15 failed "database is locked"
        root = Store(tmp_path / f"s{trial}").init().root
        t0 = time.time() + 0.05
        procs = [ctx.Process(target=_open_stat_cache_at, args=(str(root), t0, n)) for n in range(4)]
        for p in procs:
            p.start()
        for p in procs:
            p.join(30)
        assert [p.exitcode for p in procs] == [0] * 4
        assert len(statcache.StatCache(root / "statcache.sqlite")._load()) == 4  # every digest was kept


def test_a_damaged_stat_cache_only_costs_rehashing(st: Store, tmp_path: Path):
    (st.root / "statcache.sqlite").write_bytes(b"not a database at all" * 50)
    f = tmp_path / "drawing.png"
    f.write_bytes(b"a" * 100)
    sc = statcache.StatCache(st.root / "statcache.sqlite")
    assert sc.digest(f)[0] == hash_bytes(b"a" * 100)
    sc.flush()


@pytest.mark.parametrize("rel", ["../escape.txt", "/etc/evil", "a/../../x", "a\0b", "", "a//b", "./a", "a\\..\\b"])
def test_materialize_refuses_unsafe_manifest_paths(st: Store, tmp_path: Path, rel: str):
    d = st.objects.put_bytes(b"payload")
    dest = tmp_path / "work" / "in"
    with pytest.raises(CorruptObjectError):
        st.objects.materialize({rel: {"digest": d, "size": 7}}, dest)
    assert not (tmp_path / "work" / "escape.txt").exists() and not (tmp_path / "escape.txt").exists()


def test_materialize_never_writes_through_a_symlink(st: Store, tmp_path: Path):
    d = st.objects.put_bytes(b"payload")
    outside = tmp_path / "outside"
    outside.mkdir()
    dest = tmp_path / "dest"
    dest.mkdir()
    (dest / "sub").symlink_to(outside)
    with pytest.raises(StoreError, match="symlink"):
        st.objects.materialize({"sub/f.txt": {"digest": d, "size": 7}}, dest, link=False)
    assert list(outside.iterdir()) == []
    victim = outside / "victim.txt"
    victim.write_text("keep")
    (dest / "f.txt").symlink_to(victim)  # a symlink in the file's place is replaced, not followed
    st.objects.materialize({"f.txt": {"digest": d, "size": 7}}, dest, link=False)
    assert victim.read_text() == "keep" and not (dest / "f.txt").is_symlink()
    assert (dest / "f.txt").read_bytes() == b"payload"


def _entry(st: Store, entries: dict) -> dict:
    m = st.objects.put_manifest(entries)
    return {"key": "", "outputs": {"manifest": m, "manifest_size": st.objects.path(m).stat().st_size,
                                   "entries": entries}}


def test_tampered_action_entries_are_never_served(st: Store):
    d = st.objects.put_bytes(b"payload")
    good = {"out.txt": {"digest": d, "size": 7}}
    key = "1" * 32
    entry = {**_entry(st, good), "key": key}
    st.actions.put(key, entry)
    assert st.actions.get(key) is not None
    evil = json.loads(json.dumps(entry))
    evil["outputs"]["entries"] = {"../../escape.txt": {"digest": d, "size": 7}}  # not what the manifest lists
    st.actions.put(key, evil)
    assert st.actions.get(key) is None
    evil2 = {**_entry(st, {"../../escape.txt": {"digest": d, "size": 7}}), "key": key}  # a consistent lie
    st.actions.put(key, evil2)
    assert st.actions.get(key) is None
    rep = maintenance.verify(st)
    assert any(key in e for e in rep.broken_entries) and st.actions.read(key) is None


def test_refs_and_keys_cannot_name_paths(st: Store):
    with pytest.raises(StoreError):
        st.actions.write_ref("pins", "../../escape", {"nodes": {}})
    with pytest.raises(StoreError):
        st.actions.log_path("../x")
    assert not (st.root.parent / "escape.json").exists()


def test_sealed_object_mtime_is_still_the_sentinel(st: Store):
    d = st.objects.put_bytes(b"z")
    assert st.objects.path(d).stat().st_mtime_ns == SEALED_MTIME_NS
