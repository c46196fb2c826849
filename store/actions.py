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
from pathlib import Path
from typing import Any, Iterator

from store.errors import CorruptObjectError, StoreError
from store.objects import ObjectStore, canonical_json, check_entries, fsync_dir, is_digest, make_dirs

REF_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")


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


@contextlib.contextmanager
def flock(path: Path, *, shared: bool = False, blocking: bool = True) -> Iterator[bool]:
    """Hold an advisory lock on `path` for the block; yields False if non-blocking and busy."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        mode = fcntl.LOCK_SH if shared else fcntl.LOCK_EX
        try:
            fcntl.flock(fd, mode | (0 if blocking else fcntl.LOCK_NB))
        except BlockingIOError:
            yield False
            return
        yield True
    finally:
        os.close(fd)  # closing releases the lock, as does the death of the process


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
            raise StoreError(f"{key!r} is not a task key")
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
        except (FileNotFoundError, ValueError):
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

    def put(self, key: str, entry: dict[str, Any]) -> None:
        """Record `entry` for `key`; call only after its objects are published."""
        write_atomic(self.entry_path(key), canonical_json(entry), self.objects.tmp)

    def drop(self, key: str) -> None:
        """Forget `key` (its objects stay until gc)."""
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
        if not isinstance(name, str) or not REF_NAME.match(name):
            raise StoreError(f"run or pin name {name!r}: expected letters, digits, '_', '.' and '-' only")
        return name

    def ref_lock(self, kind: str, name: str):
        """Lock one reference for a read-modify-write (two makes of one job merge, never overwrite)."""
        return flock(self.locks / f"ref-{kind}-{self._ref_name(name)}.lock")

    def read_ref(self, kind: str, name: str) -> dict[str, Any] | None:
        self._ref_name(name)
        try:
            return json.loads((self.refs / kind / f"{name}.json").read_bytes())
        except (FileNotFoundError, ValueError):
            return None

    def write_ref(self, kind: str, name: str, doc: dict[str, Any]) -> None:
        self._ref_name(name)
        write_atomic(self.refs / kind / f"{name}.json", canonical_json(doc), self.objects.tmp)

    def iter_refs(self) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """Yield (kind, name, document) for every run and pin reference."""
        for kind in ("runs", "pins"):
            d = self.refs / kind
            if d.exists():
                for p in sorted(d.glob("*.json")):
                    if not REF_NAME.match(p.stem):
                        continue
                    doc = self.read_ref(kind, p.stem)
                    if isinstance(doc, dict):
                        yield kind, p.stem, doc
