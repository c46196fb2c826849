"""Immutable objects named by the xxh3-128 of their bytes, and directory manifests over them.

Layout under the store root::

    objects/ab/ab12...ef      one file per distinct content (read-only, mtime = SEALED_MTIME_NS)
    tmp/                      temp files; renamed into objects/ only once complete and fsynced
    quarantine/               objects that failed verification, kept for inspection

Publishing sets every object's mtime to a sentinel, so any later in-place write (which the
kernel stamps with the current time) is visible to a plain ``stat`` without re-hashing.
"""

from __future__ import annotations

import errno
import json
import os
import re
import stat
import tempfile
from collections.abc import Iterator, Mapping
from pathlib import Path

import xxhash

from store.errors import CorruptObjectError, StoreError, shown
from store.outfiles import check_relpath, write_inside  # noqa: F401  (re-exported: the store's own writer)

CHUNK = 8 << 20
SEALED_MTIME_NS = 1_000_000_000  # 1970-01-01T00:00:01Z: no ordinary write produces it
Manifest = dict[str, dict[str, int | str]]  # relpath -> {"digest": hex, "size": bytes}
DIGEST_RE = re.compile(r"[0-9a-f]{32}")  # always fullmatch: "$" would let a trailing newline in


def current_umask() -> int:
    """Return this process's umask (read from /proc where possible: setting it is process-wide)."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except OSError:
        pass
    old = os.umask(0o022)
    os.umask(old)
    return old


def object_mode(source_mode: int | None = None) -> int:
    """Return the permission bits of a sealed object: read-only, as the umask allows (the owner can
    always read), and never readable by anyone who could not read the source file."""
    mode = (0o444 & ~current_umask()) | 0o400
    if source_mode is not None:
        mode &= source_mode | 0o400
    return mode


def is_digest(name: str) -> bool:
    """True when `name` has the shape of an object name (32 lower-case hex digits)."""
    return isinstance(name, str) and DIGEST_RE.fullmatch(name) is not None


def check_entries(entries: object) -> Manifest:
    """Validate every entry of a manifest (path, digest, size); raise CorruptObjectError otherwise."""
    if not isinstance(entries, dict):
        raise CorruptObjectError("manifest entries are not a mapping")
    for rel, meta in entries.items():
        check_relpath(rel)
        if (not isinstance(meta, dict) or not isinstance(meta.get("digest"), str) or not is_digest(meta["digest"])
                or not isinstance(meta.get("size"), int) or isinstance(meta.get("size"), bool) or meta["size"] < 0):
            raise CorruptObjectError(f"manifest entry {rel!r} has no valid digest and size")
    return entries


def hash_bytes(data: bytes) -> str:
    """Return the xxh3-128 hex digest of `data`."""
    return xxhash.xxh3_128_hexdigest(data)


def hash_file(path: Path, *, follow: bool = True) -> tuple[str, int]:
    """Return (xxh3-128 hex digest, size in bytes) of the file at `path`, streamed; with `follow`
    False, anything but a regular file (a symlink, a folder, a FIFO) raises OSError unread."""
    h = xxhash.xxh3_128()
    size = 0
    flags = os.O_RDONLY | (0 if follow else os.O_NOFOLLOW | os.O_NONBLOCK)
    with open(os.open(path, flags), "rb", buffering=0) as f:
        if not follow and not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise IsADirectoryError(errno.EISDIR, "not a regular file", str(path))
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


def make_dirs(path: Path) -> None:
    """Create `path` and its missing parents, fsyncing each new directory's entry in its parent."""
    missing = []
    p = path
    while not p.exists():
        missing.append(p)
        p = p.parent
    for d in reversed(missing):
        try:
            d.mkdir()
        except FileExistsError:
            continue
        fsync_dir(d.parent)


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
            st = os.lstat(self.path(digest))
        except OSError:
            return False
        return stat.S_ISREG(st.st_mode) and st.st_size == size and st.st_mtime_ns == SEALED_MTIME_NS

    def verify(self, digest: str) -> bool:
        """Re-hash object `digest`; True when it is a regular file (not a symlink, not a folder) whose
        bytes still match its name. An unreadable object (EIO, EACCES) is corrupt, not an error."""
        try:
            return hash_file(self.path(digest), follow=False)[0] == digest
        except OSError:
            return False

    def _seal(self, tmp_path: Path, digest: str, source_mode: int | None = None) -> Path:
        """Move a complete temp file into place as object `digest` (atomic, durable)."""
        dest = self.path(digest)
        if self.is_intact(digest, tmp_path.stat().st_size):
            tmp_path.unlink()
            return dest
        if os.path.lexists(dest) and not (dest.is_file() and not dest.is_symlink()):
            self.quarantine(digest)  # a folder or symlink in its place: out of the way, or replace() fails for good
        make_dirs(dest.parent)
        os.chmod(tmp_path, object_mode(source_mode))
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
            source_mode = os.fstat(fin.fileno()).st_mode & 0o777
            while chunk := fin.read(CHUNK):
                h.update(chunk)
                fout.write(chunk)
                size += len(chunk)
            fout.flush()
            os.fsync(fout.fileno())
        digest = h.hexdigest()
        self._seal(tmp, digest, source_mode)
        return digest, size

    def read_bytes(self, digest: str) -> bytes:
        """Return the bytes of object `digest`, checking them against the name."""
        try:
            with open(os.open(self.path(digest), os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK), "rb") as f:
                if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
                    raise IsADirectoryError(errno.EISDIR, "not a regular file")
                data = f.read()
        except FileNotFoundError:
            raise CorruptObjectError(f"object {digest} is missing from the store") from None
        except OSError as e:
            self.quarantine(digest)
            raise CorruptObjectError(f"object {digest} is unreadable ({e.strerror or e}): moved to quarantine; "
                                     "run make again to rebuild it") from None
        if hash_bytes(data) != digest:
            raise CorruptObjectError(f"object {digest} is corrupt: its bytes hash to {hash_bytes(data)}")
        return data

    def put_manifest(self, entries: Manifest) -> str:
        """Store a directory manifest; return its digest."""
        return self.put_bytes(canonical_json({"kind": "dir", "entries": entries}))

    def read_manifest(self, digest: str) -> Manifest:
        """Return the entries of manifest `digest` (checked)."""
        try:
            doc = json.loads(self.read_bytes(digest))
        except ValueError:
            raise CorruptObjectError(f"object {digest} is not a directory manifest") from None
        if not isinstance(doc, dict) or doc.get("kind") != "dir":
            raise CorruptObjectError(f"object {digest} is not a directory manifest")
        return check_entries(doc.get("entries"))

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
        """Lay out a manifest's files under `dest` (hard links, or copies), re-hashing each object first.

        Every entry is validated first (a relative path with no ``..``, a digest-shaped name), and no
        file is ever written outside `dest` or through a symlink found under it."""
        check_entries(dict(entries))
        for rel, meta in entries.items():
            digest = str(meta["digest"])
            if not self.verify(digest):
                self.quarantine(digest)
                raise CorruptObjectError(f"object {digest} ({shown(rel)}) is missing, unreadable or corrupt: moved to "
                                         "quarantine; run make again to rebuild it")
            write_inside(dest, rel, self.path(digest), link=link)

    def quarantine(self, digest: str) -> Path | None:
        """Move object `digest` out of service into ``quarantine/``; return its new path."""
        src = self.path(digest)
        if not os.path.lexists(src):
            return None
        self.quarantine_dir.mkdir(parents=True, exist_ok=True)
        dest, n = self.quarantine_dir / digest, 0
        while os.path.lexists(dest):  # an earlier copy (or a folder) of the same name: keep both
            n += 1
            dest = self.quarantine_dir / f"{digest}.{n}"
        os.rename(src, dest)
        return dest

    def iter_digests(self, *, any_kind: bool = False) -> Iterator[str]:
        """Yield the digest of every object present (with `any_kind`, also of whatever else sits in an
        object's place: a symlink, a folder, a FIFO, which `store verify` quarantines)."""
        if not self.objects.exists():
            return
        for sub in sorted(self.objects.iterdir()):
            if len(sub.name) != 2 or not sub.is_dir() or sub.is_symlink():
                continue  # only shards and objects the store wrote: nothing else is ever touched
            for p in sorted(sub.iterdir()):
                if is_digest(p.name) and p.name[:2] == sub.name and (any_kind or (p.is_file() and not p.is_symlink())):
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
