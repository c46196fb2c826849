"""Action cache (task key -> output manifest + metadata), per-key locks and run references.

Layout under the store root::

    actions/ab/<key>.json     one entry per finished task run, written last (after its objects)
    locks/<key>.lock          flock held while a key is being computed
    locks/store.lock          shared by every `make`, exclusive for `gc`
    refs/runs/<job>.json      the keys of a job's latest run: the "current results" gc keeps
    refs/pins/<name>.json     runs pinned by name
    logs/<key>.log            a task's stdout and stderr
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

from store.objects import ObjectStore, canonical_json, fsync_dir


def write_atomic(path: Path, data: bytes, tmp_dir: Path) -> None:
    """Write `data` to `path` through a fsynced temp file and a rename."""
    tmp_dir.mkdir(parents=True, exist_ok=True)
    path.parent.mkdir(parents=True, exist_ok=True)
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

    def entry_path(self, key: str) -> Path:
        return self.actions / key[:2] / f"{key}.json"

    def log_path(self, key: str) -> Path:
        return self.logs / f"{key}.log"

    def lock(self, key: str):
        """Lock `key` so one process computes it while others wait."""
        return flock(self.locks / f"{key}.lock")

    def read(self, key: str) -> dict[str, Any] | None:
        """Return the raw entry for `key`, or None when absent or unreadable."""
        try:
            return json.loads(self.entry_path(key).read_bytes())
        except (FileNotFoundError, ValueError):
            return None

    def get(self, key: str) -> dict[str, Any] | None:
        """Return the entry for `key` if every object it names is present and unmodified."""
        entry = self.read(key)
        if entry is None or entry.get("key") != key:
            return None
        out = entry["outputs"]
        if not self.objects.is_intact(out["manifest"], out["manifest_size"]):
            return None
        for meta in out["entries"].values():
            if not self.objects.is_intact(meta["digest"], meta["size"]):
                return None
        return entry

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
                yield p.stem

    # -- references -----------------------------------------------------------------------------
    def read_ref(self, kind: str, name: str) -> dict[str, Any] | None:
        try:
            return json.loads((self.refs / kind / f"{name}.json").read_bytes())
        except (FileNotFoundError, ValueError):
            return None

    def write_ref(self, kind: str, name: str, doc: dict[str, Any]) -> None:
        write_atomic(self.refs / kind / f"{name}.json", canonical_json(doc), self.objects.tmp)

    def iter_refs(self) -> Iterator[tuple[str, str, dict[str, Any]]]:
        """Yield (kind, name, document) for every run and pin reference."""
        for kind in ("runs", "pins"):
            d = self.refs / kind
            if d.exists():
                for p in sorted(d.glob("*.json")):
                    doc = self.read_ref(kind, p.stem)
                    if doc is not None:
                        yield kind, p.stem, doc
