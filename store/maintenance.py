"""Store upkeep: verify (re-hash everything), gc (drop what no reference keeps), du (size by task)."""

from __future__ import annotations

import fcntl
import os
import re
import shutil
import time
from collections import defaultdict
from dataclasses import dataclass, field

from store import Store
from store.errors import StoreError, shown
from store.objects import is_digest

# What ObjectStore/worker create in tmp/ (always fullmatch: "$" would let a trailing newline in).
TMP_NAME = re.compile(r"(obj-|meta-).*|run-[0-9a-f]{12}-[0-9a-f]{8}", re.S)


@dataclass
class VerifyReport:
    """What `verify` found: corrupt objects, broken entries (both quarantined or dropped), damaged run
    records (reported, left in place: gc refuses to run until they are rewritten or removed)."""

    objects_checked: int = 0
    entries_checked: int = 0
    corrupt_objects: list[str] = field(default_factory=list)
    broken_entries: list[str] = field(default_factory=list)
    damaged_refs: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.corrupt_objects and not self.broken_entries and not self.damaged_refs


def verify(store: Store, on_wait=None) -> VerifyReport:
    """Re-hash every object; quarantine mismatches and drop entries that reference them.

    Holds the store lock exclusively, as gc does: it never races a make or a gc (`on_wait()` is
    called once if the lock is still busy after a second)."""
    with store.session_lock(exclusive=True, on_wait=on_wait):
        return _verify(store)


def _verify(store: Store) -> VerifyReport:
    rep = VerifyReport()
    bad: set[str] = set()
    for digest in list(store.objects.iter_digests(any_kind=True)):
        rep.objects_checked += 1
        # anything but a readable regular file with the right digest (a symlink, a folder, EIO, EACCES)
        if not store.objects.verify(digest):
            store.objects.quarantine(digest)
            rep.corrupt_objects.append(digest)
            bad.add(digest)
    for key in list(store.actions.iter_keys()):
        rep.entries_checked += 1
        entry = store.actions.read(key)
        if entry is None or not store.actions.valid(key, entry):
            rep.broken_entries.append(f"{key} (unreadable or malformed entry)")
            store.actions.drop(key)
            continue
        out = entry["outputs"]
        digests = [out["manifest"], *(m["digest"] for m in out["entries"].values())]
        missing = [d for d in digests if not store.objects.path(d).is_file()]
        if missing:
            reason = "corrupt" if set(missing) & bad else "missing"
            rep.broken_entries.append(f"{key} ({shown(entry.get('task'))} {shown(entry.get('target'))}: "
                                      f"{reason} object {missing[0]})")
            store.actions.drop(key)
    list(store.actions.iter_refs(rep.damaged_refs))
    return rep


@dataclass
class GcReport:
    """What `gc` removed (or would remove, on a dry run)."""

    entries: list[str] = field(default_factory=list)
    damaged: list[str] = field(default_factory=list)  # entries of `entries` dropped as unreadable or malformed
    objects: list[str] = field(default_factory=list)
    logs: list[str] = field(default_factory=list)
    locks: list[str] = field(default_factory=list)
    bytes: int = 0


def _live_keys(store: Store) -> set[str]:
    """Return the task keys every run record and pin keeps; refuse (naming it) a damaged record, whose
    results would otherwise all look unreferenced."""
    keys: set[str] = set()
    damaged: list[str] = []
    for _kind, _name, doc in store.actions.iter_refs(damaged):
        keys.update(doc["nodes"].values())
    if damaged:
        raise StoreError(f"run record {damaged[0]} is damaged" + (f" (and {len(damaged) - 1} more)" if damaged[1:] else "")
                         + "; gc deletes nothing while a run record cannot be read: run `spinup make` of its job "
                         "to rewrite it, or delete the file to let its results go")
    return keys


def gc(store: Store, *, dry_run: bool = False, tmp_age_s: float = 3600.0) -> GcReport:
    """Remove entries no run or pin references, then objects and logs nothing live references.

    Only what the store itself wrote is ever deleted: object files named by a digest in their shard,
    logs and locks named by a task key, and temp files with the store's own prefixes; anything else
    found in the folder is left alone. Call with the store lock held exclusively (`spinup store gc`)."""
    if not store.exists():
        raise StoreError(f"no store at {shown(str(store.root))} (no FORMAT file): gc deletes nothing there")
    rep = GcReport()
    live = _live_keys(store)
    keep: set[str] = set()
    for key in list(store.actions.iter_keys()):
        entry = store.actions.read(key)
        if key in live and entry is not None and store.actions.valid(key, entry):
            out = entry["outputs"]
            keep.add(out["manifest"])
            keep.update(m["digest"] for m in out["entries"].values())
            for d in entry.get("inputs", {}).values():
                keep.update(d if isinstance(d, list) else [d] if d else [])
            continue
        rep.entries.append(key)
        if not store.actions.valid(key, entry):
            rep.damaged.append(key)
        if not dry_run:
            store.actions.drop(key)
    for digest in list(store.objects.iter_digests()):
        if digest not in keep:
            rep.objects.append(digest)
            rep.bytes += store.objects.path(digest).lstat().st_size
            if not dry_run:
                store.objects.remove(digest)
    if store.actions.logs.exists():
        for log in sorted(store.actions.logs.glob("*.log")):
            if is_digest(log.stem) and log.is_file() and not log.is_symlink() and log.stem not in live:
                rep.logs.append(log.name)
                rep.bytes += log.stat().st_size
                if not dry_run:
                    log.unlink()
    if not dry_run and store.objects.tmp.exists():
        cutoff = time.time() - tmp_age_s
        for p in store.objects.tmp.iterdir():
            if TMP_NAME.fullmatch(p.name) and not p.is_symlink() and p.lstat().st_mtime < cutoff:
                shutil.rmtree(p) if p.is_dir() else p.unlink()
    if store.actions.locks.exists():
        for lock in sorted(store.actions.locks.glob("*.lock")):
            if is_digest(lock.stem) and lock.is_file() and not lock.is_symlink() and _unused(lock):
                rep.locks.append(lock.name)
                if not dry_run:
                    lock.unlink()
    return rep


def _unused(lock) -> bool:
    """True when nobody holds the key lock `lock` (under gc's exclusive store lock, no make runs)."""
    fd = os.open(lock, os.O_RDWR)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return False
        return True
    finally:
        os.close(fd)


def du(store: Store, damaged: list[str] | None = None) -> list[tuple[str, int, int, int]]:
    """Return rows (task, entries, bytes, unique bytes) of object sizes per task, largest first; the
    key of each unreadable or malformed entry is appended to `damaged` (`store verify` drops them)."""
    sizes: dict[str, int] = {}
    owners: dict[str, set[str]] = defaultdict(set)
    count: dict[str, int] = defaultdict(int)
    total: dict[str, int] = defaultdict(int)
    for key in store.actions.iter_keys():
        entry = store.actions.read(key)
        if entry is None or not store.actions.valid(key, entry):
            if damaged is not None:
                damaged.append(key)
            continue
        task = str(entry.get("task", "?"))
        count[task] += 1
        for m in entry["outputs"]["entries"].values():
            sizes[m["digest"]] = m["size"]
            owners[m["digest"]].add(task)
            total[task] += m["size"]
    unique: dict[str, int] = defaultdict(int)
    for digest, tasks in owners.items():
        if len(tasks) == 1:
            unique[next(iter(tasks))] += sizes[digest]
    rows = [(t, count[t], total[t], unique[t]) for t in count]
    referenced = set(sizes)
    orphan = sum(store.objects.path(d).lstat().st_size for d in store.objects.iter_digests() if d not in referenced)
    if orphan:
        rows.append(("(unreferenced: inputs, manifests, leftovers)", 0, orphan, orphan))
    return sorted(rows, key=lambda r: -r[2])
