"""The one writer of files outside the store: atomic, and never through a symlink.

Export, the report page, evaluation sheets and tables, `--report` JSON and the regression tools'
artifacts all write through `write_inside` (a file under a folder) or `write_file` (one path).
Each file is written as a fresh temp file (``O_EXCL | O_NOFOLLOW``, so a planted name cannot
redirect it), fsynced, then renamed over the destination: a symlink in the destination's place is
replaced, never followed, and a reader never sees a half-written file.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from store.errors import StoreError, shown

CHUNK = 8 << 20


def check_relpath(rel: object) -> str:
    """Return `rel` if it is a safe relative POSIX path inside a folder, else raise CorruptObjectError."""
    from store.errors import CorruptObjectError

    if (not isinstance(rel, str) or not rel or "\0" in rel or "\\" in rel or rel.startswith("/")
            or any(part in ("", ".", "..") for part in rel.split("/"))):
        raise CorruptObjectError(f"manifest entry {shown(rel)} is not a plain relative path")
    return rel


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
                raise StoreError(f"{shown(str(root))}: refusing to write through {shown(part)}, which is a symlink "
                                 f"or not a folder ({e.strerror})") from None
            os.close(fd)
            fd = nfd
        return fd
    except BaseException:
        os.close(fd)
        raise


def write_inside(root: Path, rel: str, src: Path | None = None, *, link: bool = False,
                 data: bytes | str | None = None) -> Path:
    """Place `data`, or a hard link to (or an atomic copy of) `src`, at root/rel: never outside `root`
    and never through a symlink found under it; an existing file (or symlink) at root/rel is replaced."""
    check_relpath(rel)
    if (src is None) == (data is None):
        raise TypeError("write_inside needs exactly one of src and data")
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    *dirs, name = rel.split("/")
    dfd = _open_dir_nofollow(root, dirs, create=True)
    try:
        tmp = f".{name[:200]}.spinup-{os.getpid()}-{os.urandom(4).hex()}"
        if link:
            os.link(src, tmp, dst_dir_fd=dfd)  # type: ignore[arg-type]
        else:
            out = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o666, dir_fd=dfd)
            try:
                with os.fdopen(out, "wb", closefd=False) as fout:
                    if data is not None:
                        fout.write(data.encode("utf-8") if isinstance(data, str) else data)
                    else:
                        with open(src, "rb") as fin:  # type: ignore[arg-type]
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


def write_file(path: Path | str, data: bytes | str) -> Path:
    """Write `data` (bytes, or text as UTF-8) to `path` atomically, replacing (never following) a symlink there."""
    path = Path(path)
    if path.name in ("", ".", ".."):
        raise StoreError(f"{shown(str(path))}: expected a file name")
    return write_inside(path.parent, path.name, data=data)


def copy_file(src: Path | str, path: Path | str) -> Path:
    """Copy the file `src` to `path` atomically, replacing (never following) a symlink there."""
    path = Path(path)
    return write_inside(path.parent, path.name, Path(src), link=False)

