"""Cached regression checks: build the regression job through the engine, compare its metrics with the baseline.

    .venv/bin/python -m tests.regress.harness            # run, compare, report (exit 1 on a regression)
    .venv/bin/python -m tests.regress.harness --accept   # print old -> new, then rewrite the baseline

The job (workflows/regress.toml, workflow workflows/regress.py) is built with `spinup.runs.make`
into a persistent store ($SPINUP_TEST_STORE, else ~/.cache/spinup/test-store): keys are content
hashes, so an unchanged run is all cache hits, and a change to one stage re-runs that stage, its
dependents and their check tasks only. The metrics come from the outputs of the nodes named by the
workflow's `CHECKS`; the baseline (tests/regress/baseline.json) holds per metric its value,
tolerance, which way is better and the code version of the stage that produced it. A value worse
than its tolerance fails; a better one passes and is reported; a changed output digest of a stage
is reported as information.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[2]
JOB = ROOT / "workflows" / "regress.toml"
BASELINE = Path(__file__).resolve().parent / "baseline.json"
REPORT = ROOT / "out" / "regress" / "report.json"


def cache_dir() -> Path:
    """The user's spinup cache directory: $XDG_CACHE_HOME/spinup, else ~/.cache/spinup."""
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "spinup"


def default_store() -> Path:
    """$SPINUP_TEST_STORE, else the user's cache directory: ~/.cache/spinup/test-store."""
    if os.environ.get("SPINUP_TEST_STORE"):
        return Path(os.environ["SPINUP_TEST_STORE"]).expanduser()
    return cache_dir() / "test-store"


def scratch_tree(dest: Path) -> Path:
    """Copy the project's code, docs and examples (no environment, stores or outputs) to `dest`; return it."""
    import shutil

    shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(".venv", ".git", "out", ".spinup", "__pycache__",
                                                               ".ci-test-store", "bench"))
    return dest


@dataclass
class Row:
    """One metric of this run against the baseline."""

    id: str
    stage: str
    target: str
    metric: str
    better: str
    tolerance: float
    old: float | None
    new: float | None
    verdict: str  # ok | better | WORSE | FLOOR | new | missing
    floor: float | None = None  # the absolute limit a user would notice (worse than it fails, whatever the baseline)
    code: str | None = None
    code_changed: bool = False
    node: str | None = None  # the judged stage's node id
    check_node: str | None = None
    artifact: str | None = None  # the stage's outputs, exported for a failing check
    check_artifact: str | None = None  # the check's own outputs

    @property
    def failed(self) -> bool:
        return self.verdict in ("WORSE", "FLOOR", "missing")


@dataclass
class Result:
    rows: list[Row]
    digests: dict[str, str]
    digest_changes: list[tuple[str, str | None, str]]
    statuses: dict[str, str]  # node id -> ran | cached | failed | skipped
    failed_tasks: list[str]
    seconds: float
    store: str
    report: dict[str, Any] = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        return not self.failed_tasks and not any(r.failed for r in self.rows)


def _get(doc: Any, dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(doc, dict) or part not in doc:
            return None
        doc = doc[part]
    return doc


def _num(v: Any) -> float | None:
    if isinstance(v, bool):
        return float(v)
    if isinstance(v, (int, float)):
        return float(v)
    return None


def judge(old: float | None, new: float | None, better: str, tolerance: float, floor: float | None = None) -> str:
    """ok | better | WORSE | FLOOR | new | missing, for one metric; FLOOR: past its absolute `floor`."""
    if new is None:
        return "missing"
    if floor is not None and better != "equal" and (math.isnan(new) or (new < floor if better == "higher" else new > floor)):
        return "FLOOR"
    if old is None:
        return "new"
    if math.isnan(new) or math.isnan(old):
        return "ok" if math.isnan(new) and math.isnan(old) else ("WORSE" if math.isnan(new) else "better")
    d = new - old
    eps = 1e-12
    if better == "equal":
        return "WORSE" if abs(d) > tolerance + eps else "ok"
    sign = 1.0 if better == "higher" else -1.0
    if sign * d < -(tolerance + eps):
        return "WORSE"
    if sign * d > tolerance + eps:
        return "better"
    return "ok"


def build(job: Path, store_root: Path, jobs: int = 2, params: dict | None = None, options: dict | None = None,
          quiet: bool = False, targets: list[str] = ()):
    """Make every target of the job through the engine; return (loaded, outcomes, store, seconds)."""
    from spinup import runs
    from spinup.console import Console
    from spinup.executors import LocalExecutor
    from store import Store

    overrides: dict[str, Any] = {}
    loaded = runs.load(job, targets)
    if params:
        merged = {t: dict(v) for t, v in loaded.job.params.items()}
        for t, fields in params.items():
            merged.setdefault(t, {}).update(fields)
        overrides["params"] = merged
    if options:
        overrides["options"] = {**loaded.job.options, **options}
    if overrides:
        loaded = runs.load(job, targets, **overrides)
    store = Store(store_root)
    stream = open(os.devnull, "w") if quiet else sys.stdout
    console = Console(stream=stream, quiet_cached=True)
    executor = LocalExecutor(jobs)
    t0 = time.perf_counter()
    try:
        done = runs.make(loaded, store, executor, console, keep_going=True)
    finally:
        console.close()
        executor.close()
        if quiet:
            stream.close()
    return loaded, done, store, time.perf_counter() - t0


def outputs_digest(outcome) -> str:
    """One digest for a node's output files (their names and content digests)."""
    from store import hash_bytes

    files = {rel: m["digest"] for rel, m in outcome.outputs["entries"].items()}
    return hash_bytes(json.dumps(files, sort_keys=True).encode())


def collect(loaded, done, store) -> tuple[dict[str, dict[str, Any]], dict[str, str]]:
    """Return ({metric id: {value, stage, target, ...}}, {node id: outputs digest}) of a finished run."""
    import importlib

    from spinup.job import workflow_source
    from spinup.task import code_version, get_task

    checks = getattr(importlib.import_module(workflow_source(loaded.job.workflow)), "CHECKS", ())
    metrics: dict[str, dict[str, Any]] = {}
    docs: dict[tuple[str, str], Any] = {}
    for check in checks:
        for node in loaded.graph.nodes.values():
            if node.task != check.task or node.id not in done:
                continue
            stage_node = f"{node.target}:{check.stage}"
            mid = f"{check.stage}/{node.target}/{check.metric}"
            o = done[node.id]
            value = None
            if o.outputs:
                if (node.id, check.file) not in docs:
                    entry = o.outputs["entries"].get(check.file)
                    docs[(node.id, check.file)] = json.loads(store.objects.read_bytes(entry["digest"])) if entry else None
                value = _num(_get(docs[(node.id, check.file)], check.key))
            metrics[mid] = {"stage": check.stage, "target": node.target, "metric": check.metric,
                            "value": value, "better": check.better, "tolerance": check.tolerance,
                            "code": code_version(get_task(check.stage)), "node": node.id,
                            "stage_node": stage_node if stage_node in done else node.id}
    digests = {nid: outputs_digest(o) for nid, o in done.items() if o.outputs}
    return metrics, dict(sorted(digests.items()))


def compare(metrics: dict[str, dict[str, Any]], baseline: dict[str, Any], selected: set[str] | None = None
            ) -> list[Row]:
    """Judge every metric of this run (and every baseline metric this run no longer produced; with
    `selected`, only those whose check node is among the selected node ids)."""
    base = {k: v for k, v in baseline.get("metrics", {}).items()
            if selected is None or k in metrics or v.get("node") in selected}
    rows = []
    for mid in sorted(set(metrics) | set(base)):
        m, b = metrics.get(mid), base.get(mid)
        src = m or b
        tol = float(b["tolerance"]) if b and "tolerance" in b else float(src["tolerance"])
        better = (b or m)["better"]
        old = _num(b["value"]) if b else None
        new = m["value"] if m else None
        if b and b.get("value") is None:
            old = None
        floor = _num(b.get("floor")) if b else None
        verdict = judge(old, new, better, tol, floor)
        if b is None and new is None:
            verdict = "missing"
        rows.append(Row(mid, src["stage"], src["target"], src["metric"], better, tol, old, new, verdict, floor,
                        code=m["code"] if m else None, code_changed=bool(m and b and b.get("code") != m["code"]),
                        node=(m or {}).get("stage_node"), check_node=(m or b).get("node")))
    return rows


def _export(store, done, node_id: str, dest: Path) -> str:
    o = done.get(node_id)
    folder = dest / o.node.target / o.node.task if o else dest
    if o and o.outputs:  # under `dest`, through no symlink found there (the one outside writer)
        prefix = f"{o.node.target}/{o.node.task}"
        store.objects.materialize({f"{prefix}/{rel}": m for rel, m in o.outputs["entries"].items()}, dest, link=False)
    return str(folder)


def _fmt(v: float | None) -> str:
    if v is None:
        return "-"
    if math.isnan(v):
        return "nan"
    return f"{v:.4g}" if abs(v) < 1e4 else f"{v:.0f}"


def table(rows: list[Row], only_notable: bool = False) -> str:
    """The per-check table: stage, target, metric, old, new, verdict."""
    w = max([len(r.target) for r in rows] + [6])
    lines = [f"{'stage':<22}{'target':<{w + 2}}{'metric':<20}{'old':>10}{'new':>10}  {'better':<7}{'tol':>7}"
             f"{'floor':>8}  verdict"]
    for r in rows:
        if only_notable and r.verdict == "ok":
            continue
        note = " (stage code changed)" if r.code_changed else ""
        lines.append(f"{r.stage:<22}{r.target:<{w + 2}}{r.metric:<20}{_fmt(r.old):>10}{_fmt(r.new):>10}  "
                     f"{r.better:<7}{r.tolerance:>7.3g}{_fmt(r.floor) if r.floor is not None else '':>8}  "
                     f"{r.verdict}{note}")
    return "\n".join(lines)


def failure_line(r: Row) -> str:
    how = {"higher": "higher is better", "lower": "lower is better", "equal": "must stay equal"}[r.better]
    if r.verdict == "FLOOR":
        side = "below" if r.better == "higher" else "above"
        return (f"REGRESSION {r.stage} {r.target} {r.metric}: {_fmt(r.new)} is {side} its floor {_fmt(r.floor)} "
                f"({how}; baseline {_fmt(r.old)}); look at {r.artifact}")
    if r.verdict == "missing":
        return (f"REGRESSION {r.stage} {r.target} {r.metric}: {_fmt(r.old)} -> not produced "
                f"(its task failed or the check is gone); look at {r.artifact or 'the failed task log'}")
    also = f" (the check's output: {r.check_artifact})" if r.check_artifact else ""
    return (f"REGRESSION {r.stage} {r.target} {r.metric}: {_fmt(r.old)} -> {_fmt(r.new)} ({how}, tolerance "
            f"{r.tolerance:g}); look at {r.artifact}{also}")


def _atomic_write(path: Path, text: str) -> None:
    from store.outfiles import write_file

    path.parent.mkdir(parents=True, exist_ok=True)
    write_file(path, text)


def run(job: Path = JOB, store_root: Path | None = None, baseline_path: Path = BASELINE, report_path: Path = REPORT,
        jobs: int = 2, params: dict | None = None, options: dict | None = None, quiet: bool = False,
        targets: list[str] = ()) -> Result:
    """Build, collect, compare; write the JSON report and export the artifacts of failing checks."""
    store_root = Path(store_root or default_store())
    loaded, done, store, seconds = build(job, store_root, jobs, params, options, quiet, targets)
    metrics, digests = collect(loaded, done, store)
    baseline = json.loads(baseline_path.read_text()) if baseline_path.exists() else {}
    rows = compare(metrics, baseline, {n.id for n in loaded.nodes} if targets else None)
    artifacts = report_path.parent / "artifacts"
    for r in rows:
        if r.failed and r.node:
            r.artifact = _export(store, done, r.node, artifacts)
            if r.check_node and r.check_node != r.node and r.check_node in done:
                r.check_artifact = _export(store, done, r.check_node, artifacts)
    old_d = baseline.get("digests", {})
    changes = [(nid, old_d.get(nid), d) for nid, d in digests.items() if old_d and old_d.get(nid) != d]
    statuses = {nid: o.status for nid, o in done.items()}
    failed = [f"{o.node.task} ({o.node.target}): {o.error}; log: {o.log}" for o in done.values() if o.status == "failed"]
    res = Result(rows, digests, changes, statuses, failed, seconds, str(store_root))
    ran: dict[str, int] = {}
    for nid, s in statuses.items():
        if s == "ran":
            ran[nid.split(":")[1]] = ran.get(nid.split(":")[1], 0) + 1
    res.report = {
        "job": str(job), "targets": list(targets), "store": str(store_root), "baseline": str(baseline_path),
        "time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "wall_s": round(seconds, 3), "ok": res.ok,
        "counts": {s: sum(v == s for v in statuses.values()) for s in sorted(set(statuses.values()))},
        "ran": dict(sorted(ran.items())), "ran_nodes": sorted(n for n, s in statuses.items() if s == "ran"),
        "failed_tasks": failed,
        "checks": [{k: v for k, v in r.__dict__.items()} for r in rows],
        "digest_changes": [{"node": n, "old": a, "new": b} for n, a, b in changes],
    }
    _atomic_write(report_path, json.dumps(res.report, indent=1, allow_nan=True) + "\n")
    return res


def summary(res: Result, only_notable: bool = False) -> str:
    """The terminal report: the table (`only_notable`: without the ok rows), digest changes, what ran,
    failures, wall time."""
    out = [table(res.rows, only_notable)]
    c = res.report["counts"]
    out.append("")
    out.append(f"tasks: {c.get('ran', 0)} ran, {c.get('cached', 0)} from the cache"
               + (f", {c['failed']} failed" if c.get("failed") else "")
               + (f", {c['skipped']} skipped" if c.get("skipped") else "")
               + f"; wall {res.seconds:.1f} s; store {res.store}")
    if res.report["ran"]:
        out.append("ran: " + ", ".join(f"{t} x{n}" for t, n in res.report["ran"].items()))
    better = [r for r in res.rows if r.verdict == "better"]
    new = [r for r in res.rows if r.verdict == "new"]
    for r in better:
        out.append(f"improved {r.stage} {r.target} {r.metric}: {_fmt(r.old)} -> {_fmt(r.new)}")
    if new:
        out.append(f"{len(new)} metrics have no baseline yet (make regress-update records them)")
    if len(res.digest_changes) <= 8:
        for nid, a, b in res.digest_changes:
            out.append(f"digest changed (information): {nid} {str(a)[:12]} -> {b[:12]}")
    else:
        per: dict[str, int] = {}
        for nid, _, _ in res.digest_changes:
            per[nid.split(":")[1]] = per.get(nid.split(":")[1], 0) + 1
        out.append(f"digest changed (information) in {len(res.digest_changes)} nodes: "
                   + ", ".join(f"{t} x{n}" for t, n in sorted(per.items())) + " (each in report.json digest_changes)")
    for f in res.failed_tasks:
        out.append(f"TASK FAILED {f}")
    for r in res.rows:
        if r.failed:
            out.append(failure_line(r))
    n_bad = sum(r.failed for r in res.rows)
    out.append(f"regress: {len(res.rows)} checks, {n_bad} regressions, {len(better)} improved, "
               f"{len(res.failed_tasks)} failed tasks -> {'OK' if res.ok else 'FAIL'}")
    return "\n".join(out)


# What `accept` keeps of an old entry: the measured tolerance and its record (tests/regress/spread.py),
# and the hand-set floor. A new value from one run does not re-measure how far the metric may move.
_HAND_SET = ("tolerance", "resolution", "spread", "floor", "floor_why")


def accept(res: Result, baseline_path: Path = BASELINE) -> dict[str, Any]:
    """Rewrite the baseline from this run (keeping hand-edited tolerances); return the new document."""
    old = json.loads(baseline_path.read_text()) if baseline_path.exists() else {}
    om = old.get("metrics", {})
    partial = bool(res.report.get("targets"))  # a run of some targets keeps the others' entries
    judged = {r.id for r in res.rows}
    metrics = {k: v for k, v in om.items() if k not in judged} if partial else {}
    for r in res.rows:
        if r.new is None:
            continue
        kept = {k: v for k, v in om.get(r.id, {}).items() if k in _HAND_SET}
        kept.setdefault("tolerance", r.tolerance)
        metrics[r.id] = {"stage": r.stage, "target": r.target, "metric": r.metric, "value": r.new,
                         "better": r.better, "code": r.code, "node": r.check_node, **kept}
    doc = {"about": "tests/regress/harness.py baseline; rewrite with `make regress-update`",
           "job": os.path.relpath(res.report["job"], ROOT), "updated": time.strftime("%Y-%m-%d"),
           "metrics": dict(sorted(metrics.items())),
           **({"spread": old["spread"]} if "spread" in old else {}),
           "digests": dict(sorted({**(old.get("digests", {}) if partial else {}), **res.digests}.items()))}
    _atomic_write(baseline_path, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    return doc


def _kv(items: list[str]) -> dict[str, dict[str, Any]]:
    """Parse TASK.FIELD=VALUE (VALUE as TOML) into {task: {field: value}}."""
    import tomllib

    out: dict[str, dict[str, Any]] = {}
    for it in items:
        k, _, v = it.partition("=")
        task, _, fld = k.partition(".")
        out.setdefault(task, {})[fld] = tomllib.loads(f"v = {v}")["v"]
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regress.harness", description=__doc__.split("\n")[0])
    ap.add_argument("--accept", action="store_true", help="print old -> new, then rewrite the baseline")
    ap.add_argument("--store", type=Path, default=None, help="test store (default: $SPINUP_TEST_STORE or "
                    "~/.cache/spinup/test-store)")
    ap.add_argument("--job", type=Path, default=JOB)
    ap.add_argument("--baseline", type=Path, default=BASELINE)
    ap.add_argument("--report", type=Path, default=REPORT)
    ap.add_argument("--param", action="append", default=[], metavar="TASK.FIELD=VALUE",
                    help="override a task parameter of the job for this run (e.g. stylize.batch=4)")
    ap.add_argument("--option", action="append", default=[], metavar="NAME=VALUE",
                    help="override a workflow option (e.g. contour_weights=\"/tmp/w.pt\")")
    ap.add_argument("targets", nargs="*", help="only these targets of the job (CHAR, CHAR/MOTION, ...); "
                    "default: all")
    ap.add_argument("-j", "--jobs", type=int, default=int(os.environ.get("JOBS", "2")))
    args = ap.parse_args(argv)
    options = {k: v for k, v in ((o.partition("=")[0], o.partition("=")[2]) for o in args.option)}
    res = run(args.job, args.store, args.baseline, args.report, args.jobs, _kv(args.param) or None, options or None,
              targets=args.targets)
    print(summary(res, only_notable=args.accept))  # --accept prints the whole table below
    print(f"report: {args.report}")
    if args.accept:
        print("\nbaseline old -> new:")
        print(table([r for r in res.rows if r.new is not None]))
        if res.failed_tasks:
            print("not accepting: tasks failed")
            return 1
        accept(res, args.baseline)
        print(f"wrote {args.baseline}")
        return 0
    return 0 if res.ok else 1


if __name__ == "__main__":
    sys.exit(main())
