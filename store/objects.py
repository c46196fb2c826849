"""Immutable objects named by the xxh3-128 of their bytes, and directory manifests over them.

Layout under the store root::

    objects/ab/ab12...ef      one file per distinct content (read-only, mtime = SEALED_MTIME_NS)
    tmp/                      temp files; renamed into objects/ only once complete and fsynced
    quarantine/               objects that failed verification, kept for inspection

Publishing sets every object's mtime to a sentinel, so any later in-place write (which the
kernel stamps with the current time) is visible to a plain ``stat`` without re-hashing.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Iterator, Mapping

import xxhash

from store.errors import CorruptObjectError, StoreError

CHUNK = 8 << 20
SEALED_MTIME_NS = 1_000_000_000  # 1970-01-01T00:00:01Z: no ordinary write produces it
Manifest = dict[str, dict[str, int | str]]  # relpath -> {"digest": hex, "size": bytes}


def hash_bytes(data: bytes) -> str:
    """Return the xxh3-128 hex digest of `data`."""
    return xxhash.xxh3_128_hexdigest(data)


def hash_file(path: Path) -> tuple[str, int]:
    """Return (xxh3-128 hex digest, size in bytes) of the file at `path`, streamed."""
    h = xxhash.xxh3_128()
    size = 0
    with open(path, "rb", buffering=0) as f:
        buf = bytearray(CHUNK)
        view = memoryview(buf)
        while n := f.readinto(buf):
            h.update(view[:n])
            size += n
    return h.hexdigest(), size


def fsync_dir(path: Path) -> None:
    """Flush a directory entry so a rename inside it survives a crash."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def canonical_json(obj: object) -> bytes:
    """Encode `obj` as compact, key-sorted UTF-8 JSON (stable bytes for hashing)."""
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), ensure_ascii=False).encode()


class ObjectStore:
    """Content-addressed files under ``<root>/objects`` with atomic, crash-safe publishing."""

    def __init__(self, root: Path):
        self.root = root
        self.objects = root / "objects"
        self.tmp = root / "tmp"
        self.quarantine_dir = root / "quarantine"

    def path(self, digest: str) -> Path:
        """Return where the object `digest` lives (whether or not it exists)."""
        return self.objects / digest[:2] / digest

    def is_intact(self, digest: str, size: int) -> bool:
        """Tell cheaply whether `digest` exists, has `size` bytes and was not written since sealing."""
        try:
            st = os.stat(self.path(digest))
        except FileNotFoundError:
            return False
        return st.st_size == size and st.st_mtime_ns == SEALED_MTIME_NS

    def verify(self, digest: str) -> bool:
        """Re-hash object `digest`; True when its bytes still match its name."""
        p = self.path(digest)
        if not p.exists():
            return False
        return hash_file(p)[0] == digest

    def _seal(self, tmp_path: Path, digest: str) -> Path:
        """Move a complete temp file into place as object `digest` (atomic, durable)."""
        dest = self.path(digest)
        if self.is_intact(digest, tmp_path.stat().st_size):
            tmp_path.unlink()
            return dest
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.chmod(tmp_path, 0o444)
        os.utime(tmp_path, ns=(SEALED_MTIME_NS, SEALED_MTIME_NS))
        os.replace(tmp_path, dest)
        fsync_dir(dest.parent)
        return dest

    def _tempfile(self) -> tuple[int, Path]:
        self.tmp.mkdir(parents=True, exist_ok=True)
        fd, name = tempfile.mkstemp(dir=self.tmp, prefix="obj-")
        return fd, Path(name)

    def put_bytes(self, data: bytes) -> str:
        """Store `data` as an object; return its digest."""
        digest = hash_bytes(data)
        if self.is_intact(digest, len(data)):
            return digest
        fd, tmp = self._tempfile()
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        self._seal(tmp, digest)
        return digest

    def put_file(self, src: Path) -> tuple[str, int]:
        """Copy the file `src` into the store, hashing while copying; return (digest, size)."""
        fd, tmp = self._tempfile()
        h = xxhash.xxh3_128()
        size = 0
        with open(src, "rb") as fin, os.fdopen(fd, "wb") as fout:
            while chunk := fin.read(CHUNK):
                h.update(chunk)
                fout.write(chunk)
                size += len(chunk)
            fout.flush()
            os.fsync(fout.fileno())
        digest = h.hexdigest()
        self._seal(tmp, digest)
        return digest, size

    def read_bytes(self, digest: str) -> bytes:
        """Return the bytes of object `digest`, checking them against the name."""
        try:
            data = self.path(digest).read_bytes()
        except FileNotFoundError:
            raise CorruptObjectError(f"object {digest} is missing from the store") from None
        if hash_bytes(data) != digest:
            raise CorruptObjectError(f"object {digest} is corrupt: its bytes hash to {hash_bytes(data)}")
        return data

    def put_manifest(self, entries: Manifest) -> str:
        """Store a directory manifest; return its digest."""
        return self.put_bytes(canonical_json({"kind": "dir", "entries": entries}))

    def read_manifest(self, digest: str) -> Manifest:
        """Return the entries of manifest `digest` (checked)."""
        doc = json.loads(self.read_bytes(digest))
        if doc.get("kind") != "dir":
            raise CorruptObjectError(f"object {digest} is not a directory manifest")
        return doc["entries"]

    def put_tree(self, directory: Path) -> tuple[str, Manifest]:
        """Publish every file under `directory`, then its manifest (last); return (digest, entries)."""
        entries: Manifest = {}
        for path in sorted(p for p in directory.rglob("*") if p.is_file() or p.is_symlink()):
            if path.is_symlink():
                raise StoreError(f"{path}: task outputs must be plain files, saw a symlink")
            rel = path.relative_to(directory).as_posix()
            digest, size = self.put_file(path)
            entries[rel] = {"digest": digest, "size": size}
        return self.put_manifest(entries), entries

    def materialize(self, entries: Mapping[str, Mapping[str, int | str]], dest: Path, *, link: bool = True) -> None:
        """Lay out a manifest's files under `dest` (hard links, or copies), re-hashing each object first."""
        for rel, meta in entries.items():
            digest = str(meta["digest"])
            if not self.verify(digest):
                self.quarantine(digest)
                raise CorruptObjectError(f"object {digest} ({rel}) is missing or corrupt")
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            if link:
                os.link(self.path(digest), target)
            else:
                shutil.copyfile(self.path(digest), target)

    def quarantine(self, digest: str) -> Path | None:
        """Move object `digest` out of service into ``quarantine/``; return its new path."""
        src = self.path(digest)
        if not src.exists():
            return None
        self.quarantine_dir.mkdir(parents=True, exist_ok=True)
        dest = self.quarantine_dir / digest
        os.replace(src, dest)
        return dest

    def iter_digests(self) -> Iterator[str]:
        """Yield the digest of every object present."""
        if not self.objects.exists():
            return
        for sub in sorted(self.objects.iterdir()):
            for p in sorted(sub.iterdir()):
                yield p.name

    def remove(self, digest: str) -> int:
        """Delete object `digest`; return the bytes freed."""
        p = self.path(digest)
        try:
            size = p.stat().st_size
            p.unlink()
            return size
        except FileNotFoundError:
            return 0
