"""The content-addressed artifact store: objects, manifests, action cache, references.

``Store(root)`` is the one entry point; ``store.objects`` holds bytes by digest, ``store.actions``
maps task keys to output manifests, ``store.stats`` avoids re-hashing unchanged inputs.
"""

from __future__ import annotations

import os
from pathlib import Path

from store.actions import ActionCache, flock
from store.objects import ObjectStore, hash_bytes, hash_file
from store.statcache import StatCache

__all__ = ["Store", "default_root", "hash_bytes", "hash_file"]
FORMAT = "spinup-store 1\n"


def write_marker(marker: Path) -> None:
    """Create the FORMAT file complete or not at all (a hard link of a written temp file), so two
    makes racing on one empty folder both succeed and neither reads a half-written marker."""
    tmp = marker.with_name(f".FORMAT.{os.getpid()}")
    tmp.write_text(FORMAT)
    try:
        os.link(tmp, marker)
    except FileExistsError:
        pass
    finally:
        tmp.unlink()


def _is_empty(folder: Path) -> bool:
    """True when `folder` holds nothing but another process's marker being written."""
    return all(p.name.startswith(".FORMAT.") for p in folder.iterdir())


def default_root() -> Path:
    """Return the store directory: ``$SPINUP_STORE`` or ``.spinup/`` in the working directory."""
    return Path(os.environ.get("SPINUP_STORE") or ".spinup").absolute()


class Store:
    """One artifact store directory."""

    def __init__(self, root: Path | str | None = None):
        self.root = Path(root).absolute() if root is not None else default_root()
        self.objects = ObjectStore(self.root)
        self.actions = ActionCache(self.root, self.objects)
        self.stats = StatCache(self.root / "statcache.sqlite")

    def init(self) -> Store:
        """Create the store's directories (idempotent). A store is only ever created in a missing or
        empty folder: an existing folder with anything in it and no FORMAT marker is refused, so
        ``--store ~`` can never make gc delete a user's files."""
        from store.errors import StoreError

        marker = self.root / "FORMAT"
        try:
            if not marker.exists():
                if self.root.exists() and not self.root.is_dir():
                    raise StoreError(f"{self.root} is not a folder; --store needs a new or empty folder")
                if self.root.is_dir() and not _is_empty(self.root) and not marker.exists():
                    raise StoreError(f"{self.root} is not empty and is not a spinup store (no FORMAT file); "
                                     "choose a new or empty folder for the store")
                self.root.mkdir(parents=True, exist_ok=True)
                write_marker(marker)
        except OSError as e:
            raise StoreError(f"cannot create the store at {self.root}: {e.strerror}") from None
        if marker.read_text() != FORMAT:
            raise StoreError(f"{self.root} is not a spinup store of this version (FORMAT file: {marker.read_text()!r})")
        return self

    def exists(self) -> bool:
        return (self.root / "FORMAT").exists()

    def session_lock(self, exclusive: bool = False, on_wait=None):
        """Shared lock held by every make; gc and verify take it exclusively so they never race a build.
        `on_wait()` is called once when the lock is still busy after a second."""
        return flock(self.root / "locks" / "store.lock", shared=not exclusive, on_wait=on_wait)
