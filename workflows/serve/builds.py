"""Builds the server starts: `spinup make` of the project's job through the engine, in a thread, its
task events kept for the page's event stream (a tab that connects late replays them from the start).
"""

from __future__ import annotations

import itertools
import threading
import time
from dataclasses import dataclass, field
from typing import Any

from spinup.errors import SpinupError, shown
from workflows.serve.project import Project

_ids = itertools.count(1)
KEEP_DONE = 100  # finished builds whose events a tab may still replay


@dataclass
class Build:
    """One make: its events so far, and when it is done, what ran and what was cached."""

    id: str
    kind: str  # "prepare" or "animate"
    character: str
    events: list[dict[str, Any]] = field(default_factory=list)
    done: bool = False
    changed: threading.Event = field(default_factory=threading.Event)

    def emit(self, ev: dict[str, Any]) -> None:
        self.events.append(ev)
        self.changed.set()


# Tasks whose files the page shows as soon as they finish (the rest are exported when the build ends).
SHOWN_EARLY = ("prepare", "retarget", "encode")


def _copy_out(project: Project, store, ev: dict[str, Any]) -> dict[str, Any] | None:
    """Copy a finished task's files where `spinup export` puts them; return its outputs, or None."""
    entry = store.actions.get(ev["key"]) if ev.get("key") else None
    if not entry:
        return None
    entries = entry["outputs"]["entries"]
    prefix = f"{ev['target']}/{ev['task']}"
    store.objects.materialize({f"{prefix}/{rel}": m for rel, m in entries.items()}, project.out, link=False)
    return entries


def _clip(ev: dict[str, Any], entries: dict[str, Any]) -> dict[str, Any]:
    """Return the page's clip event for a finished encode (its files already under DIR/out)."""
    prefix = f"{ev['target']}/{ev['task']}"
    char, motion = ev["target"].split("/")[:2]
    files = {ext: f"{prefix}/animation.{ext}" for ext in ("gif", "mp4") if f"animation.{ext}" in entries}
    return {"event": "clip", "target": ev["target"], "files": files,
            "glb": f"{char}/{motion}/retarget/animated.glb", "fbx": f"{char}/{motion}/retarget/animated.fbx"}


def run(project: Project, build: Build, loaded, jobs: int) -> None:
    """Make the job's selected nodes, then export the job (and its report) into DIR/out."""
    from spinup import runs
    from spinup.executors import make_executor
    from spinup.report import write_report
    from store import Store

    t0 = time.perf_counter()
    try:
        store = Store(project.store_path)

        def on_event(ev: dict[str, Any]) -> None:
            ev = {k: v for k, v in ev.items() if k in ("event", "task", "target", "key", "seconds", "error", "done",
                                                        "total", "label", "message")}
            build.emit(ev)
            if ev["event"] in ("ran", "cached") and ev.get("task") in SHOWN_EARLY:
                entries = _copy_out(project, store, ev)
                if entries is not None and ev["task"] == "encode":
                    build.emit(_clip(ev, entries))

        executor = make_executor("local", jobs, None, None)
        try:
            done = runs.make(loaded, store, executor, on_event)
        finally:
            executor.close()
        runs.export(loaded, store, project.out)
        if build.kind == "animate":
            write_report(loaded, store, project.out / "report")
        status = {o.node.id: o.status for o in done.values()}
        ran = sorted({f"{o.node.task} ({o.node.target})" for o in done.values() if o.status == "ran"})
        failed = [o for o in done.values() if o.status == "failed"]
        build.emit({"event": "done", "seconds": round(time.perf_counter() - t0, 2), "ran": ran,
                    "cached": sum(s == "cached" for s in status.values()), "total": len(status),
                    "error": shown(str(failed[0].error), 400) if failed else None})
    except SpinupError as e:
        build.emit({"event": "done", "seconds": round(time.perf_counter() - t0, 2), "ran": [], "cached": 0,
                    "total": 0, "error": shown(str(e), 400)})
    except Exception as e:  # noqa: BLE001 - a bug must end the build on the page, not hang it
        build.emit({"event": "done", "seconds": round(time.perf_counter() - t0, 2), "ran": [], "cached": 0,
                    "total": 0, "error": f"internal error {type(e).__name__}: {shown(str(e), 300)}"})
    finally:
        build.done = True
        build.changed.set()


def start(project: Project, builds: dict[str, Build], kind: str, character: str, targets: list[str],
          until: str | None = None, jobs: int = 2) -> Build:
    """Load the job as it is now (JobError if it does not load), start its make in a thread; return the Build."""
    from spinup import runs

    with project.lock:  # the job this request wrote, read before another request rewrites it
        loaded = runs.load(project.job_path, targets, until)
    build = Build(f"b{next(_ids)}", kind, character)
    for old in [b for b in builds.values() if b.done][:-KEEP_DONE]:  # a long session must not grow without end
        del builds[old.id]
    builds[build.id] = build
    threading.Thread(target=run, args=(project, build, loaded, jobs), daemon=True,
                     name=f"spinup-{build.id}").start()
    return build
