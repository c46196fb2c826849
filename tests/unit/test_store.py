"""Store invariants: content addressing, sealing, crash-safe publishing, the stat cache."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

import store.statcache as statcache
from spinup.errors import CorruptObjectError
from store import Store
from store.objects import SEALED_MTIME_NS, hash_bytes


@pytest.fixture
def st(tmp_path: Path) -> Store:
    return Store(tmp_path / "s").init()


def test_objects_are_named_by_xxh3_128_and_sealed(st: Store, tmp_path: Path):
    d = st.objects.put_bytes(b"hello")
    assert d == "b5e9c1ad071b3e7fc779cfaa5e523818" == hash_bytes(b"hello")
    p = st.objects.path(d)
    assert p.read_bytes() == b"hello" and p.stat().st_mtime_ns == SEALED_MTIME_NS
    assert st.objects.is_intact(d, 5)
    src = tmp_path / "f.bin"
    src.write_bytes(b"hello")
    assert st.objects.put_file(src) == (d, 5)  # same content, same object
    assert list(st.objects.iter_digests()) == [d]


def test_a_write_after_sealing_is_visible_to_stat(st: Store):
    d = st.objects.put_bytes(b"content")
    p = st.objects.path(d)
    os.chmod(p, 0o644)
    p.write_bytes(b"CONTENT")
    assert not st.objects.is_intact(d, 7)
    with pytest.raises(CorruptObjectError):
        st.objects.read_bytes(d)


def test_crash_while_copying_leaves_no_object(st: Store, tmp_path: Path, monkeypatch):
    src = tmp_path / "big.bin"
    src.write_bytes(os.urandom(3 << 20))
    monkeypatch.setattr("store.objects.CHUNK", 1 << 20)
    real = os.fsync

    def boom(fd):
        raise OSError("disk gone")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        st.objects.put_file(src)
    monkeypatch.setattr(os, "fsync", real)
    assert list(st.objects.iter_digests()) == []  # only a temp file was left, never an object


def test_manifest_round_trip_and_materialize(st: Store, tmp_path: Path):
    d = tmp_path / "out"
    (d / "sub").mkdir(parents=True)
    (d / "a.txt").write_text("A")
    (d / "sub" / "b.txt").write_text("B")
    m, entries = st.objects.put_tree(d)
    assert st.objects.read_manifest(m) == entries and set(entries) == {"a.txt", "sub/b.txt"}
    dest = tmp_path / "copy"
    st.objects.materialize(entries, dest, link=False)
    assert (dest / "sub" / "b.txt").read_text() == "B"


def test_stat_cache_rehashes_only_changed_files(tmp_path: Path, monkeypatch):
    f = tmp_path / "input.png"
    f.write_bytes(b"x" * 1000)
    old = 1_600_000_000_000_000_000
    os.utime(f, ns=(old, old))
    calls = []
    real = statcache.hash_file
    monkeypatch.setattr(statcache, "hash_file", lambda p: calls.append(p) or real(p))
    Store(tmp_path / "s").init()
    monkeypatch.setattr(statcache, "RACY_NS", 0)  # the ctime the utime above set is not "racy" here
    sc = statcache.StatCache(tmp_path / "s" / "stats.sqlite")
    first = sc.digest(f)
    sc.flush()
    sc2 = statcache.StatCache(tmp_path / "s" / "stats.sqlite")  # a later process
    assert sc2.digest(f) == first and len(calls) == 1
    monkeypatch.setattr(statcache, "RACY_NS", 2_000_000_000)
    f.write_bytes(b"y" * 1000)  # same size, new mtime: re-hashed, and too fresh to be cached
    assert sc2.digest(f) != first and sc2.digest(f)[0] == hash_bytes(b"y" * 1000)
    assert len(calls) == 3
