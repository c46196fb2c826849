"""Remember (inode, mtime_ns, ctime_ns, size) -> digest so unchanged large inputs are not re-hashed.

Content digests stay the truth: a file whose stat differs is hashed again, and a file modified
less than ``RACY_NS`` before it was recorded is never trusted (the "racy git" problem: a write in
the same clock tick as the recording would leave its stat unchanged). The ctime is part of the
signature, as in git: a same-size rewrite that restores the mtime (``cp -p``, ``rsync -t``) still
moves the ctime, which no user call can set back.

The cache lives inside a store and is only written once that store exists (has its FORMAT file):
a dry run against a folder that is not a store writes nothing there.

Opening is serialised by a file lock: SQLite answers "database is locked" at once, without waiting
out its busy timeout, when two processes switch a brand-new file to WAL or create its table at the
same moment (two `spinup make`s starting on a fresh store). The cache is only an optimisation, so a
database that stays busy or unreadable costs re-hashing, never a failed build.
"""

from __future__ import annotations

import os
import sqlite3
import time
from pathlib import Path

from store.actions import flock
from store.objects import hash_file

RACY_NS = 2_000_000_000


class StatCache:
    """A small SQLite table of file stats and their digests, safe for concurrent processes."""

    def __init__(self, db_path: Path):
        self.db_path = db_path
        self._conn: sqlite3.Connection | None = None
        self._rows: dict[str, tuple[int, int, int, int, str]] | None = None
        self._pending: list[tuple[str, int, int, int, int, str]] = []

    def _active(self) -> bool:
        return (self.db_path.parent / "FORMAT").exists()

    def _db(self) -> sqlite3.Connection:
        if self._conn is None:
            self.db_path.parent.mkdir(parents=True, exist_ok=True)
            with flock(self.db_path.with_name(self.db_path.name + ".lock")):
                conn = sqlite3.connect(self.db_path, timeout=30, isolation_level=None)
                try:
                    conn.execute("PRAGMA journal_mode=WAL")
                    conn.execute(
                        "CREATE TABLE IF NOT EXISTS stats2 (path TEXT PRIMARY KEY, ino INTEGER, mtime_ns INTEGER,"
                        " ctime_ns INTEGER, size INTEGER, digest TEXT)"
                    )
                except sqlite3.Error:
                    conn.close()
                    raise
            self._conn = conn
        return self._conn

    def _load(self) -> dict[str, tuple[int, int, int, int, str]]:
        if self._rows is None and not self._active():
            self._rows = {}  # no store yet (dry run, explain): hash, but create nothing
        if self._rows is None:
            try:
                rows = self._db().execute("SELECT path, ino, mtime_ns, ctime_ns, size, digest FROM stats2").fetchall()
            except sqlite3.Error:
                rows = []  # busy past the timeout or damaged: every file is hashed, as with no cache
            self._rows = {r[0]: (r[1], r[2], r[3], r[4], r[5]) for r in rows}
        return self._rows

    def digest(self, path: Path) -> tuple[str, int]:
        """Return (digest, size) of `path`, re-hashing only when its stat changed."""
        key = os.fspath(path)
        st = os.stat(key)
        sig = (st.st_ino, st.st_mtime_ns, st.st_ctime_ns, st.st_size)
        hit = self._load().get(key)
        if hit is not None and hit[:4] == sig:
            return hit[4], st.st_size
        digest, size = hash_file(path)
        if time.time_ns() - max(st.st_mtime_ns, st.st_ctime_ns) > RACY_NS and size == st.st_size:
            self._rows[key] = (*sig, digest)  # type: ignore[index]
            self._pending.append((key, *sig, digest))
        return digest, size

    def forget(self, path: Path) -> None:
        """Drop what is remembered of `path` (its next `digest` re-hashes it): a row found stale."""
        key = os.fspath(path)
        self._load().pop(key, None)
        self._pending = [p for p in self._pending if p[0] != key]
        if self._active():
            try:
                self._db().execute("DELETE FROM stats2 WHERE path = ?", (key,))
            except sqlite3.Error:
                pass  # the row stays on disk: the next run finds it stale again and drops it then

    def flush(self) -> None:
        """Write newly learned digests to disk."""
        if self._pending and self._active():
            try:
                self._db().executemany("INSERT OR REPLACE INTO stats2 VALUES (?, ?, ?, ?, ?, ?)", self._pending)
            except sqlite3.Error:
                return  # kept pending: a later flush tries again, and the digests in memory stay right
            self._pending.clear()
