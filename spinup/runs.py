"""What the CLI commands do: make, explain, status, export — over one job and one store."""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spinup.errors import CorruptObjectError, JobError, StoreError, shown
from spinup.graph import Graph, Node
from spinup.job import Job, load_job, workflow
from spinup.scheduler import Outcome, Planner, Scheduler
from store import Store, hash_bytes


@dataclass
class Loaded:
    """A validated job, its graph, and the nodes selected by the command line."""

    job: Job
    graph: Graph
    nodes: list[Node]
    variant: str = ""  # non-empty when top-level keys were overridden (evaluation runs)

    @property
    def job_id(self) -> str:
        """The name of this job's run record. A variant (say `spinup eval motion --sheet`, which
        renders front-only at 2 fps) has its own record, so it never replaces the job's results."""
        base = f"{self.job.path}|{self.job.workflow}"
        return hash_bytes((base + (f"|{self.variant}" if self.variant else "")).encode())[:16]


def load(job_path: Path | str, targets: Sequence[str] = (), until: str | None = None,
         **overrides: Any) -> Loaded:
    """Parse the job (with top-level keys replaced by `overrides`), build its graph, select targets."""
    from store.objects import canonical_json

    job = load_job(job_path)
    variant = ""
    if overrides:
        job = job.model_copy(update=overrides)
        variant = hash_bytes(canonical_json(job.model_dump(mode="json")))[:16]
    graph = workflow(job).build(job)
    return Loaded(job, graph, graph.select(targets, until), variant)


def _record(store: Store, loaded: Loaded, done: dict[str, Outcome], pin: str | None) -> None:
    """Update the job's run reference (the results gc keeps), and the pin if asked.

    The read-merge-write happens under the reference's lock, so two makes of one job with different
    targets each add their entries and neither loses the other's."""
    with store.actions.ref_lock("runs", loaded.job_id):
        old = store.actions.read_ref("runs", loaded.job_id) or {}
        nodes = {k: v for k, v in old.get("nodes", {}).items() if k in loaded.graph.nodes}
        nodes.update({nid: o.key for nid, o in done.items() if o.status in ("ran", "cached") and o.key})
        doc = {"job": str(loaded.job.path), "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "nodes": nodes}
        if loaded.variant:
            doc["variant"] = loaded.variant
        store.actions.write_ref("runs", loaded.job_id, doc)
    if pin:
        store.actions.write_ref("pins", pin, doc)


def make(loaded: Loaded, store: Store, executor, on_event: Callable[[dict[str, Any]], None], *,
         keep_going: bool = False, pin: str | None = None) -> dict[str, Outcome]:
    """Build the selected nodes; return their outcomes."""
    if pin:
        store.actions._ref_name(pin)  # a bad --pin fails before anything runs
    store.init()
    waiting = {"event": "notice", "message": f"waiting for the store lock on {shown(str(store.root))}: another "
               "spinup (store gc or verify) holds it"}
    with store.session_lock(on_wait=lambda: on_event(waiting)):
        done = Scheduler(store, executor, on_event, keep_going=keep_going).run(loaded.nodes)
        _record(store, loaded, done, pin)
    return done


def dry_run(loaded: Loaded, store: Store) -> dict[str, Outcome]:
    """Return what make would do: cached nodes, and pending ones (submitting nothing)."""
    return Planner(store).probe(loaded.nodes)


def report(done: dict[str, Outcome]) -> dict[str, Any]:
    """Return the --report document: one row per task, and the output files of finished ones."""
    tasks = [{"task": o.node.task, "target": o.node.target, "key": o.key or "", "status": o.status,
              "seconds": round(o.seconds, 4)} for o in done.values()]
    outputs = {nid: {"key": o.key, "manifest": o.outputs["manifest"],
                     "files": {rel: m["digest"] for rel, m in o.outputs["entries"].items()}}
               for nid, o in done.items() if o.outputs}
    return {"tasks": tasks, "outputs": outputs}


def _diff(node: Node, now: Outcome, old: dict[str, Any] | None, done: dict[str, Outcome]) -> str:
    """Say in one phrase why `node` would run."""
    if now.key is None:
        ups = [u for u in node.upstream() if done[u.id].status != "cached"]
        return f"waits on {ups[0].task} ({ups[0].target}), which would run" if ups else "inputs pending"
    if old is None:
        return "new: never built with this job"
    if old.get("key") == now.key:
        return "its stored result is missing or corrupt: will rebuild"
    reasons = []
    for fname in sorted(set(now.params) | set(old.get("params", {}))):
        a, b = old.get("params", {}).get(fname), now.params.get(fname)
        if a != b:
            reasons.append(f"param {fname} changed {a!r} -> {b!r}")
    for name in sorted(set(now.inputs) | set(old.get("inputs", {}))):
        a, b = old.get("inputs", {}).get(name), now.inputs.get(name)
        if a != b:
            reasons.append(f"input {name} changed {str(a)[:8]} -> {str(b)[:8]}")
    from spinup.task import code_units, code_version, get_task, library_versions

    tdef = get_task(node.task)
    version = code_version(tdef)
    if old.get("code_version") != version:
        reasons.append(code_change(old.get("code_version"), old.get("code_units"), version, code_units(tdef)))
    reasons.extend(library_change(old.get("libs") or {}, library_versions(tdef)))
    return "; ".join(reasons) or "key schema changed"


def library_change(was: dict[str, str], now: dict[str, str]) -> list[str]:
    """Say which library versions in the key differ ("library numpy changed 1.26.4 -> 2.0.0")."""
    out = [f"library {lib} changed {was[lib]} -> {now[lib]}" for lib in sorted(set(was) & set(now))
           if was[lib] != now[lib]]
    if set(now) - set(was):
        out.append("libraries added to the key: " + ", ".join(f"{k} {now[k]}" for k in sorted(set(now) - set(was))))
    if set(was) - set(now):
        out.append("libraries no longer in the key: " + ", ".join(sorted(set(was) - set(now))))
    return out


def code_change(old_version: str | None, old_units: dict[str, str] | None, version: str, units: dict[str, str],
                most: int = 6) -> str:
    """Say which definitions changed between two code versions ("code: tasks/x.py:f changed; ...")."""
    if (old_version or "").startswith("v:") or version.startswith("v:"):
        return f"code: version {old_version} -> {version}"
    if not old_units:
        return "code changed (the stored result predates per-definition digests: cannot name the definition)"
    gone = {k: d for k, d in old_units.items() if k not in units}
    new = {k: d for k, d in units.items() if k not in old_units}
    moved: dict[str, str] = {}  # a definition by the same name and digest, now in another module
    for k, d in new.items():
        name = k.split(":")[-1]
        src = next((g for g, e in gone.items() if e == d and g.split(":")[-1] == name and not name.startswith("<")
                    and g not in moved.values()), None)
        if src is not None:
            moved[k] = src
    lines = [f"{k} changed" for k in sorted(set(units) & set(old_units)) if units[k] != old_units[k]]
    lines += [f"{src} moved to {k}" for k, src in sorted(moved.items())]
    lines += [f"{k} added" for k in sorted(new) if k not in moved]
    lines += [f"{k} removed" for k in sorted(gone) if k not in moved.values()]
    if not lines:
        return "code changed (no definition differs by name: the Python version or the fingerprint changed)"
    more = f"; and {len(lines) - most} more" if len(lines) > most else ""
    return "code: " + "; ".join(lines[:most]) + more


def explain(loaded: Loaded, store: Store) -> list[tuple[Node, str, str]]:
    """Return (node, state, reason) for each selected node: why it would or would not run."""
    done = dry_run(loaded, store)
    ref = store.actions.read_ref("runs", loaded.job_id) if store.exists() else None
    prev = (ref or {}).get("nodes", {})
    rows = []
    for node in loaded.nodes:
        o = done[node.id]
        if o.status == "cached":
            rows.append((node, "cached", f"up to date (key {(o.key or '')[:8]})"))
            continue
        old = store.actions.read(prev[node.id]) if node.id in prev else None
        rows.append((node, "would run", _diff(node, o, old, done)))
    return rows


def export(loaded: Loaded, store: Store, dest: Path) -> tuple[list[Path], list[Node]]:
    """Copy finished outputs to ``dest/<target>/<task>/`` and the workflow's exports to their readable
    paths; return (files written, nodes not built).

    Each file is written atomically (a temp file renamed over the old one), never through a
    symlink found under `dest` and never outside it."""
    if not store.exists():
        raise StoreError(f"no store at {store.root}; run spinup make first")
    exports = workflow(loaded.job).exports
    planned = readable_paths(loaded.graph, exports)  # every clash is refused before anything is written
    done = Planner(store).probe(loaded.nodes)
    written: list[Path] = []
    missing: list[Node] = []
    dest = Path(dest)
    for node in loaded.nodes:
        o = done[node.id]
        if o.status != "cached":
            missing.append(node)
            continue
        prefix = f"{node.target}/{node.task}"
        entries = (o.outputs or {}).get("entries", {})  # a cached outcome always has its outputs
        try:
            store.objects.materialize({f"{prefix}/{rel}": m for rel, m in entries.items()}, dest,
                                      link=False)
        except CorruptObjectError:  # quarantined by materialize: not built any more, the next make rebuilds it
            missing.append(node)
            continue
        written.extend(dest / prefix / rel for rel in entries)
        written.extend(_readable_copies(planned.get(node.id, {}), dest / prefix, dest))
    return written, missing


def readable_path(pattern: str, target: str) -> str:
    """Fill an exports pattern from a target as written: {target} is the target ("char1/jumping_jacks/
    front"), {parent} all of it but the last part, {leaf} the last part."""
    parent, _, leaf = target.rpartition("/")
    return "/".join(part for part in pattern.format(target=target, parent=parent, leaf=leaf).split("/") if part)


def readable_paths(graph: Graph, exports: Mapping[str, Mapping[str, str]]) -> dict[str, dict[str, str]]:
    """Return {node id: {output file: readable path}} for every node of the graph, or raise JobError when
    two would share a path, one path is a folder of another, or a path lies in the tree of a target.

    Names hold no "/" (spinup.job.NAME), so a pattern that keeps every part of the target as a folder
    (or a fixed suffix of the last part) never clashes; this check makes that a guarantee for any pattern."""
    out: dict[str, dict[str, str]] = {}
    owner: dict[str, str] = {}
    for node in graph.nodes.values():
        for rel, pattern in exports.get(node.task, {}).items():
            path = readable_path(pattern, node.target)
            if path in owner:
                raise JobError(f"spinup export would write {owner[path]} and {node.id}:{rel} both to {path}")
            owner[path] = f"{node.id}:{rel}"
            out.setdefault(node.id, {})[rel] = path
    tops = {n.target.split("/")[0] for n in graph.nodes.values()}
    for path, who in owner.items():
        parts = path.split("/")
        if parts[0] in tops:
            raise JobError(f"spinup export writes {who} to {path}, inside the outputs of target {parts[0]!r}; "
                           "rename that target")
        folder = next(("/".join(parts[:i]) for i in range(1, len(parts)) if "/".join(parts[:i]) in owner), None)
        if folder is not None:
            raise JobError(f"spinup export would write {owner[folder]} to {folder}, a folder of {path} ({who})")
    return out


def _readable_copies(paths: dict[str, str], folder: Path, dest: Path) -> list[Path]:
    """Copy a node's exported files ({file: readable path}, from `readable_paths`) to their readable paths."""
    from store.objects import write_inside

    out = []
    for rel, path in paths.items():
        if (folder / rel).is_file() and not (folder / rel).is_symlink():
            out.append(write_inside(dest, path, folder / rel, link=False))
    return out
