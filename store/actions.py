"""Action cache (task key -> output manifest + metadata), per-key locks and run references.

Layout under the store root::

    actions/ab/<key>.json     one entry per finished task run, written last (after its objects)
    locks/<key>.lock          flock held while a key is being computed
    locks/store.lock          shared by every `make`, exclusive for `gc`
    refs/runs/<job>.json      the keys of a job's latest run: the "current results" gc keeps
    refs/pins/<name>.json     runs pinned by name
    locks/ref-<kind>-<name>.lock  held while a reference is read, merged and rewritten
    logs/<key>.log            a task's stdout and stderr
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import re
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from store.errors import CorruptObjectError, StoreError, shown
from store.objects import ObjectStore, canonical_json, check_entries, fsync_dir, is_digest, make_dirs

REF_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")  # always fullmatch: "$" would let a trailing newline in


def write_atomic(path: Path, data: bytes, tmp_dir: Path) -> None:
    """Write `data` to `path` through a fsynced temp file and a rename."""
    make_dirs(tmp_dir)
    make_dirs(path.parent)
    fd, name = tempfile.mkstemp(dir=tmp_dir, prefix="meta-")
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(name, path)
    fsync_dir(path.parent)


WAIT_NOTICE_S = 1.0  # a lock still busy after this long is announced through `on_wait`


@contextlib.contextmanager
def flock(path: Path, *, shared: bool = False, blocking: bool = True,
          on_wait: Callable[[], None] | None = None) -> Iterator[bool]:
    """Hold an advisory lock on `path` for the block; yields False if non-blocking and busy. A blocking
    wait still going after WAIT_NOTICE_S calls `on_wait` once (so a make behind a gc says why it waits)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
        except BlockingIOError:
            if not blocking:
                yield False
                return
            _wait(fd, mode, on_wait)
        yield True
    finally:
        os.close(fd)  # closing releases the lock, as does the death of the process


def _wait(fd: int, mode: int, on_wait: Callable[[], None] | None) -> None:
    """Block until `fd` is locked in `mode`, calling `on_wait` once if that takes over WAIT_NOTICE_S."""
    deadline = time.monotonic() + WAIT_NOTICE_S
    while on_wait is not None and time.monotonic() < deadline:
        time.sleep(0.05)
        try:
            fcntl.flock(fd, mode | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            pass
    if on_wait is not None:
        on_wait()
    fcntl.flock(fd, mode)


class ActionCache:
    """Map task keys to the manifests their runs produced, serving only intact results."""

    def __init__(self, root: Path, objects: ObjectStore):
        self.root = root
        self.objects = objects
        self.actions = root / "actions"
        self.locks = root / "locks"
        self.logs = root / "logs"
        self.refs = root / "refs"

    @staticmethod
    def _key(key: str) -> str:
        if not isinstance(key, str) or not is_digest(key):
            raise StoreError(f"{shown(key)} is not a task key")
        return key

    def entry_path(self, key: str) -> Path:
        return self.actions / key[:2] / f"{self._key(key)}.json"

    def log_path(self, key: str) -> Path:
        return self.logs / f"{self._key(key)}.log"

    def lock(self, key: str):
        """Lock `key` so one process computes it while others wait."""
        return flock(self.locks / f"{self._key(key)}.lock")

    def read(self, key: str) -> dict[str, Any] | None:
        """Return the raw entry for `key`, or None when absent or unreadable."""
        try:
            return json.loads(self.entry_path(key).read_bytes())
        except (OSError, ValueError):  # missing, unreadable (EIO, EACCES, a folder) or not JSON: no entry
            return None

    def get(self, key: str) -> dict[str, Any] | None:
        """Return the entry for `key` if every object it names is present and unmodified."""
        entry = self.read(key)
        if not self.valid(key, entry):
            return None
        out = entry["outputs"]  # type: ignore[index]
        if not self.objects.is_intact(out["manifest"], out["manifest_size"]):
            return None
        for meta in out["entries"].values():
            if not self.objects.is_intact(meta["digest"], meta["size"]):
                return None
        try:  # the entry must list exactly what its (content-checked) manifest object lists
            if self.objects.read_manifest(out["manifest"]) != out["entries"]:
                return None
        except CorruptObjectError:
            return None
        return entry

    @staticmethod
    def valid(key: str, entry: Any) -> bool:
        """True when `entry` is well-formed for `key`: every manifest entry a plain relative path with
        a digest-shaped object name (a tampered or shared store cannot make a worker write elsewhere)."""
        if not isinstance(entry, dict) or entry.get("key") != key:
            return False
        out = entry.get("outputs")
        if not isinstance(out, dict) or not isinstance(out.get("manifest"), str) or not is_digest(out["manifest"]):
            return False
        if not isinstance(out.get("manifest_size"), int):
            return False
        try:
            check_entries(out.get("entries"))
        except CorruptObjectError:
            return False
        return True

    def _set_aside(self, path: Path) -> None:
        """Move a folder found where a store file belongs into quarantine/ (a rename cannot replace it)."""
        if path.is_dir() and not path.is_symlink():
            self.objects.quarantine_dir.mkdir(parents=True, exist_ok=True)
            dest, n = self.objects.quarantine_dir / path.name, 0
            while os.path.lexists(dest):
                n += 1
                dest = self.objects.quarantine_dir / f"{path.name}.{n}"
            os.rename(path, dest)

    def put(self, key: str, entry: dict[str, Any]) -> None:
        """Record `entry` for `key`; call only after its objects are published."""
        self._set_aside(self.entry_path(key))
        write_atomic(self.entry_path(key), canonical_json(entry), self.objects.tmp)

    def drop(self, key: str) -> None:
        """Forget `key` (its objects stay until gc)."""
        self._set_aside(self.entry_path(key))
        with contextlib.suppress(FileNotFoundError):
            self.entry_path(key).unlink()

    def iter_keys(self) -> Iterator[str]:
        if not self.actions.exists():
            return
        for sub in sorted(self.actions.iterdir()):
            for p in sorted(sub.glob("*.json")):
                if is_digest(p.stem) and p.stem[:2] == sub.name:
                    yield p.stem

    # -- references -----------------------------------------------------------------------------
    @staticmethod
    def _ref_name(name: str) -> str:
        if not isinstance(name, str) or REF_NAME.fullmatch(name) is None:
            raise StoreError(f"run or pin name {shown(name)}: expected letters, digits, '_', '.' and '-' only")
        return name

    def ref_lock(self, kind: str, name: str):
        """Lock one reference for a read-modify-write (two makes of one job merge, never overwrite)."""
        return flock(self.locks / f"ref-{kind}-{self._ref_name(name)}.lock")

    def read_ref(self, kind: str, name: str) -> dict[str, Any] | None:
        """Return reference `name` of `kind`, or None when it is absent or damaged (see `check_ref`)."""
        try:
            return self.check_ref(kind, name)
        except (FileNotFoundError, CorruptObjectError):
            return None

    def check_ref(self, kind: str, name: str) -> dict[str, Any]:
        """Return reference `name` of `kind`; FileNotFoundError when absent, CorruptObjectError (saying
        why) when it is unreadable or not a run record: JSON of {"nodes": {node id: task key}}."""
        self._ref_name(name)
        path = self.refs / kind / f"{name}.json"
        try:
            with open(os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK), "rb") as f:
                doc = json.loads(f.read())
        except FileNotFoundError:
            raise
        except OSError as e:
            raise CorruptObjectError(f"unreadable ({e.strerror or e})") from None
        except ValueError:
            raise CorruptObjectError("not valid JSON") from None
        nodes = doc.get("nodes") if isinstance(doc, dict) else None
        if not isinstance(nodes, dict) or not all(isinstance(k, str) and is_digest(v) for k, v in nodes.items()):
            raise CorruptObjectError("not a run record (expected {\"nodes\": {node: task key}})")
        return doc

    def write_ref(self, kind: str, name: str, doc: dict[str, Any]) -> None:
        self._ref_name(name)
        self._set_aside(self.refs / kind / f"{name}.json")
        write_atomic(self.refs / kind / f"{name}.json", canonical_json(doc), self.objects.tmp)

    def iter_refs(self, damaged: list[str] | None = None) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """Yield (kind, name, document) for every run and pin reference; each damaged one is appended
        to `damaged` as "refs/KIND/NAME.json (why)" instead (gc refuses to run while there is any)."""
        for kind in ("runs", "pins"):
            d = self.refs / kind
            if d.is_dir():
                for p in sorted(d.glob("*.json")):
                    if REF_NAME.fullmatch(p.stem) is None:
                        continue
                    try:
                        yield kind, p.stem, self.check_ref(kind, p.stem)
                    except FileNotFoundError:
                        continue
                    except CorruptObjectError as e:
                        if damaged is not None:
                            damaged.append(f"refs/{kind}/{shown(p.name)} ({e})")
