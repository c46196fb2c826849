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
import re
import shutil
import tempfile
from pathlib import Path
from typing import Iterator, Mapping

import xxhash

from store.errors import CorruptObjectError, StoreError

CHUNK = 8 << 20
SEALED_MTIME_NS = 1_000_000_000  # 1970-01-01T00:00:01Z: no ordinary write produces it
Manifest = dict[str, dict[str, int | str]]  # relpath -> {"digest": hex, "size": bytes}
DIGEST_RE = re.compile(r"^[0-9a-f]{32}$")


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
    return bool(DIGEST_RE.match(name))


def check_relpath(rel: object) -> str:
    """Return `rel` if it is a safe relative POSIX path inside a folder, else raise CorruptObjectError."""
    if (not isinstance(rel, str) or not rel or "\0" in rel or "\\" in rel or rel.startswith("/")
            or any(part in ("", ".", "..") for part in rel.split("/"))):
        raise CorruptObjectError(f"manifest entry {rel!r} is not a plain relative path")
    return rel


def check_entries(entries: object) -> Manifest:
    """Validate every entry of a manifest (path, digest, size); raise CorruptObjectError otherwise."""
    if not isinstance(entries, dict):
        raise CorruptObjectError("manifest entries are not a mapping")
    for rel, meta in entries.items():
        check_relpath(rel)
        if (not isinstance(meta, dict) or not isinstance(meta.get("digest"), str) or not is_digest(meta["digest"])
                or not isinstance(meta.get("size"), int) or isinstance(meta.get("size"), bool) or meta["size"] < 0):
            raise CorruptObjectError(f"manifest entry {rel!r} has no valid digest and size")
    return entries  # type: ignore[return-value]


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


def _open_dir_nofollow(root: Path, parts: list[str], create: bool) -> int:
    """Open root/parts... as a directory fd without following any symlink below `root`."""
    fd = os.open(root, os.O_RDONLY | os.O_DIRECTORY)
    try:
        for part in parts:
            if create:
                try:
                    os.mkdir(part, 0o777, dir_fd=fd)
                except FileExistsError:
                    pass
            try:
                nfd = os.open(part, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
            except OSError as e:
                raise StoreError(f"{root}: refusing to write through {part!r}, which is a symlink or not a "
                                 f"folder ({e.strerror})") from None
            os.close(fd)
            fd = nfd
        return fd
    except BaseException:
        os.close(fd)
        raise


def write_inside(root: Path, rel: str, src: Path, *, link: bool) -> Path:
    """Place a hard link to (or an atomic copy of) `src` at root/rel, never outside `root` and never
    through a symlink found under it; an existing file (or symlink) at root/rel is replaced."""
    check_relpath(rel)
    root.mkdir(parents=True, exist_ok=True)
    *dirs, name = rel.split("/")
    dfd = _open_dir_nofollow(root, dirs, create=True)
    try:
        tmp = f".{name}.spinup-{os.getpid()}-{os.urandom(4).hex()}"
        if link:
            os.link(src, tmp, dst_dir_fd=dfd)
        else:
            out = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666, dir_fd=dfd)
            try:
                with open(src, "rb") as fin, os.fdopen(out, "wb", closefd=False) as fout:
                    shutil.copyfileobj(fin, fout, CHUNK)
                    fout.flush()
                    os.fsync(out)
            except BaseException:
                os.close(out)
                os.unlink(tmp, dir_fd=dfd)
                raise
            os.close(out)
        os.replace(tmp, name, src_dir_fd=dfd, dst_dir_fd=dfd)
    finally:
        os.close(dfd)
    return root / rel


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

    def _seal(self, tmp_path: Path, digest: str, source_mode: int | None = None) -> Path:
        """Move a complete temp file into place as object `digest` (atomic, durable)."""
        dest = self.path(digest)
        if self.is_intact(digest, tmp_path.stat().st_size):
            tmp_path.unlink()
            return dest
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
                raise CorruptObjectError(f"object {digest} ({rel}) is missing or corrupt")
            write_inside(dest, rel, self.path(digest), link=link)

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
            if len(sub.name) != 2 or not sub.is_dir() or sub.is_symlink():
                continue  # only shards and objects the store wrote: nothing else is ever touched
            for p in sorted(sub.iterdir()):
                if is_digest(p.name) and p.name[:2] == sub.name and p.is_file() and not p.is_symlink():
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
