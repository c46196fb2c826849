"""Measure how far each regression metric moves when nothing is broken, and set the tolerances from it.

    .venv/bin/python -m tests.regress.spread run           # build the job once per variant (resumable)
    .venv/bin/python -m tests.regress.spread table         # per-check spread and the tolerance it gives
    .venv/bin/python -m tests.regress.spread table --write # also write them into tests/regress/baseline.json

A variant is one way an honest machine may run the job: another training seed, another oneDNN code
path (`ONEDNN_MAX_CPU_ISA`, the kernels another CPU would run), or another torch thread count. Each
variant builds workflows/regress.toml through the harness into a store of its own code path and
thread count (seeds share it: only training and what follows re-run), and leaves its report in
`out/regress/spread/<variant>/report.json`. Training is bit-reproducible for one code path and one
thread count (tests/engine/test_reproducible.py), so the spread across variants is the whole of
what an unbroken build can show.

Tolerance of a check = max(3 x standard deviation, observed range, the check's own resolution in
workflows/regress.py CHECKS); its baseline value becomes the variants' mean.

Floors: `run` also builds the job once with both style nets untrained (one optimiser step each:
what a broken net shows, `out/regress/spread-untrained/report.json`). Each metric a user sees
(FLOOR_METRICS) gets an absolute floor halfway between the worst unbroken variant and the untrained
build, where the untrained one is worse by more than twice the check's resolution (so the floor
stands at least one resolution step past every unbroken value); a value past it fails whatever the
baseline says.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "regress" / "spread"
UNTRAINED = ROOT / "out" / "regress" / "spread-untrained"
RULE = "max(3 x std, range, check resolution) over the variants; value = their mean"
FLOOR_RULE = ("halfway between the worst unbroken variant and both style nets untrained (1 step each), where "
              "those are more than 2 x the check's resolution apart")
FLOOR_METRICS = ("rest_psnr", "rest_ssim", "texture_psnr", "flicker")


@dataclass(frozen=True)
class Variant:
    """One honest way to build the job: training seed, oneDNN ISA cap (None: the CPU's own), torch threads."""

    seed: int = 0
    isa: str | None = None
    threads: int = 1

    @property
    def name(self) -> str:
        return f"{(self.isa or 'default').lower()}-t{self.threads}-s{self.seed}"

    @property
    def store_name(self) -> str:
        return f"{(self.isa or 'default').lower()}-t{self.threads}"


def variants(seeds: list[int], isas: list[str], threads: list[int]) -> list[Variant]:
    """Seeds on the CPU's own kernels, each ISA cap and each thread count at seed 0; no repeats."""
    out = [Variant(seed=s) for s in seeds]
    out += [Variant(isa=i) for i in isas]
    out += [Variant(threads=t) for t in threads]
    return list(dict.fromkeys(out))


def default_stores() -> Path:
    """$SPINUP_SPREAD_STORES, else ~/.cache/spinup/spread (one store per code path and thread count)."""
    from tests.regress.harness import cache_dir

    if os.environ.get("SPINUP_SPREAD_STORES"):
        return Path(os.environ["SPINUP_SPREAD_STORES"]).expanduser()
    return cache_dir() / "spread"


def run_variant(v: Variant, stores: Path, out: Path, untrained: bool = False) -> float:
    """Build the regression job for one variant; return its wall seconds (its report: out/<name>/report.json;
    `untrained`: both style nets one step, into `out` itself)."""
    folder = out if untrained else out / v.name
    folder.mkdir(parents=True, exist_ok=True)
    env = {**os.environ, "SPINUP_THREADS": str(v.threads)}
    env.pop("ONEDNN_MAX_CPU_ISA", None)
    if v.isa:
        env["ONEDNN_MAX_CPU_ISA"] = v.isa
    # one worker per core at one thread, else one worker with every thread it asks for
    jobs = max(1, (os.cpu_count() or 1) // v.threads)
    cmd = [sys.executable, "-m", "tests.regress.harness", "-j", str(jobs), "--store", str(stores / v.store_name),
           "--report", str(folder / "report.json"),
           "--param", f"train_texture.seed={v.seed}", "--param", f"train_outline.seed={v.seed}"]
    if untrained:
        cmd += ["--param", "train_texture.steps=1", "--param", "train_outline.steps=1"]
    t0 = time.perf_counter()
    from store.outfiles import write_file

    p = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, check=False)
    write_file(folder / "log.txt", p.stdout)
    seconds = time.perf_counter() - t0
    write_file(folder / "variant.json", json.dumps({**v.__dict__, "name": v.name, "wall_s": round(seconds, 1),
                                                    "command": " ".join(cmd)}, indent=1) + "\n")
    return seconds


def load(out: Path) -> dict[str, dict[str, float | None]]:
    """Return {variant name: {metric id: value}} of every finished variant under `out`."""
    return {rep.parent.name: values(rep) for rep in sorted(out.glob("*/report.json"))}


def values(report: Path) -> dict[str, float | None]:
    """Return {metric id: value} of one harness report; SystemExit when tasks failed in that build."""
    doc = json.loads(report.read_text())
    if doc.get("failed_tasks"):
        raise SystemExit(f"{report}: tasks failed in this build; rerun it (`run --again {report.parent.name}`)")
    return {c["id"]: c["new"] for c in doc["checks"]}


def spread(values: list[float], resolution: float) -> dict[str, float]:
    """Summarise one metric's values across variants: n, mean, std, min, max, range and the tolerance."""
    mean = statistics.fmean(values)
    std = statistics.stdev(values) if len(values) > 1 else 0.0
    lo, hi = min(values), max(values)
    if lo == hi:
        mean = lo  # exactly the one value, not a float sum's rounding of it
    tol = max(3 * std, hi - lo, resolution)
    return {"n": len(values), "mean": mean, "std": std, "min": lo, "max": hi, "range": hi - lo, "tolerance": tol}


def floor(r: dict, broken: float | None) -> float | None:
    """The absolute floor of one spread row: halfway from its worst variant to the untrained value, or None
    (not a metric users see, no untrained value, or the untrained build not worse by > 2 resolutions)."""
    if broken is None or r["id"].rsplit("/", 1)[1] not in FLOOR_METRICS or r["better"] == "equal":
        return None
    worst = r["min"] if r["better"] == "higher" else r["max"]
    sign = 1.0 if r["better"] == "higher" else -1.0
    gap = sign * (worst - broken)  # how much worse the untrained build is
    return round(worst - sign * gap / 2, 4) if gap > 2 * r["resolution"] else None


def table(got: dict[str, dict[str, float | None]], baseline: dict, untrained: dict | None = None) -> list[dict]:
    """One row per baseline metric: its spread across the variants, the tolerance and the floor it gives."""
    rows = []
    for mid, b in sorted(baseline["metrics"].items()):
        by = {name: vals.get(mid) for name, vals in got.items()}
        vals = [v for v in by.values() if v is not None]
        if len(vals) != len(by):
            raise SystemExit(f"{mid}: produced by {len(vals)} of {len(by)} variants; every variant must produce it")
        res = b.get("resolution", _resolution(b))
        row = {"id": mid, "better": b["better"], "resolution": res, "by": by, **spread(vals, res)}
        broken = (untrained or {}).get(mid)
        row["untrained"], row["floor"] = broken, floor(row, broken)
        rows.append(row)
    return rows


def _resolution(b: dict) -> float:
    """The check's own declared tolerance (workflows/regress.py CHECKS): the floor of its tolerance."""
    from workflows.regress import CHECKS

    for c in CHECKS:
        if c.stage == b["stage"] and c.metric == b["metric"]:
            return c.tolerance
    return float(b["tolerance"])


def write(rows: list[dict], baseline_path: Path, command: str) -> None:
    """Set each metric's value and tolerance from its spread, recording the spread and the command."""
    from tests.regress.harness import _atomic_write

    doc = json.loads(baseline_path.read_text())
    for r in rows:
        m = doc["metrics"][r["id"]]
        m["value"] = r["mean"]
        m["tolerance"] = r["tolerance"]
        m["resolution"] = r["resolution"]
        m["spread"] = {k: r[k] for k in ("n", "mean", "std", "min", "max", "range")} | {"by": r["by"]}
        m.pop("floor", None)
        m.pop("floor_why", None)
        if r["floor"] is not None:
            m["floor"] = r["floor"]
            m["floor_why"] = f"{FLOOR_RULE}: worst {r['min'] if r['better'] == 'higher' else r['max']:.4g}, " \
                             f"untrained {r['untrained']:.4g}"
    doc["spread"] = {"rule": RULE, "floor_rule": FLOOR_RULE, "command": command, "variants": sorted(rows[0]["by"]) if rows else [],
                     "measured": time.strftime("%Y-%m-%d")}
    _atomic_write(baseline_path, json.dumps(doc, indent=1, sort_keys=True) + "\n")


def _fmt(v: float) -> str:
    return f"{v:.4g}"


def _opt(v: float | None) -> str:
    return "-" if v is None else _fmt(v)


def print_table(rows: list[dict], only_varying: bool) -> None:
    names = sorted(rows[0]["by"]) if rows else []
    print(f"variants ({len(names)}): " + ", ".join(names))
    print(f"{'check':<46}{'mean':>9}{'std':>9}{'min':>9}{'max':>9}{'range':>9}{'res':>7}{'tol':>9}"
          f"{'untrained':>10}{'floor':>9}")
    for r in rows:
        if only_varying and r["range"] == 0:
            continue
        print(f"{r['id']:<46}{_fmt(r['mean']):>9}{_fmt(r['std']):>9}{_fmt(r['min']):>9}{_fmt(r['max']):>9}"
              f"{_fmt(r['range']):>9}{_fmt(r['resolution']):>7}{_fmt(r['tolerance']):>9}"
              f"{_opt(r['untrained']):>10}{_opt(r['floor']):>9}")
    still = sum(r["range"] == 0 for r in rows)
    print(f"{len(rows)} checks; {len(rows) - still} vary across the variants, {still} are the same in every one")


def _ints(s: str) -> list[int]:
    if ":" in s:
        a, b = s.split(":")
        return list(range(int(a), int(b)))
    return [int(x) for x in s.split(",") if x]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regress.spread", description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run", help="build the job once per variant (a variant with a report is skipped)")
    r.add_argument("--seeds", default="0:8", help="training seeds on the CPU's own kernels (A:B or a,b,c)")
    r.add_argument("--isa", default="AVX2,AVX,SSE41", help="ONEDNN_MAX_CPU_ISA caps to run at seed 0")
    r.add_argument("--threads", default="2", help="torch thread counts to run at seed 0 (besides 1)")
    r.add_argument("--again", nargs="*", default=[], metavar="VARIANT", help="rerun these variants")
    t = sub.add_parser("table", help="print the per-check spread and tolerance")
    t.add_argument("--write", action="store_true", help="write values, tolerances and spreads into the baseline")
    t.add_argument("--all", action="store_true", help="also list the checks that never vary")
    for p in (r, t):
        p.add_argument("--out", type=Path, default=OUT, help="where the variants' reports are")
    r.add_argument("--stores", type=Path, default=None, help="stores' folder (default $SPINUP_SPREAD_STORES or "
                   "~/.cache/spinup/spread)")
    t.add_argument("--baseline", type=Path, default=ROOT / "tests" / "regress" / "baseline.json")
    args = ap.parse_args(argv)
    if args.cmd == "run":
        todo = variants(_ints(args.seeds), [i for i in args.isa.split(",") if i], _ints(args.threads))
        for v in todo:
            if (args.out / v.name / "report.json").exists() and v.name not in args.again:
                print(f"{v.name}: done before")
                continue
            print(f"{v.name}: {run_variant(v, args.stores or default_stores(), args.out):.0f} s", flush=True)
        if not (UNTRAINED / "report.json").exists() or "untrained" in args.again:
            secs = run_variant(Variant(), args.stores or default_stores(), UNTRAINED, untrained=True)
            print(f"untrained: {secs:.0f} s")
        return 0
    got = load(args.out)
    if not got:
        raise SystemExit(f"no variant reports under {args.out}; run `python -m tests.regress.spread run` first")
    rep = UNTRAINED / "report.json"
    untrained = values(rep) if rep.exists() else None
    rows = table(got, json.loads(args.baseline.read_text()), untrained)
    print_table(rows, only_varying=not args.all)
    if args.write:
        write(rows, args.baseline, "python -m tests.regress.spread run && python -m tests.regress.spread table --write")
        print(f"wrote {args.baseline}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
