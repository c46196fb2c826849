"""Per-stage time table for one character in the paper's format (§4.1), from a `spinup make --report`.

    .venv/bin/spinup make workflows/demo.toml -j 2 --report bench/results/demo_report.json
    .venv/bin/python -m tests.bench.stages bench/results/demo_report.json [CHAR]

Reads the seconds the engine recorded for each task that ran (cache hits record none), groups them
like the paper's runtime paragraph and divides the per-clip stages by their frame counts (taken
from the store's exported frames.json when `--export DIR` is given, else from the job's retarget
settings).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

GROUPS = {
    "contour removal": ("prepare", "contour_mask", "inpaint"),
    "3D generation": ("coarse_shape", "cut", "thin", "colorize"),
    "rigging": ("rig",),
    "stylisation training": ("keyframe", "train_texture", "train_outline"),
}
PAPER = {"contour removal": "0.1 s", "3D generation": "2-3 min", "rigging": "1-2 min (online)",
         "stylisation training": "5-10 min", "render": "0.1 s", "stylisation inference": "0.2 s"}


def table(report: dict, char: str, export: Path | None) -> str:
    """Format the per-stage times of `char` from a report document."""
    secs: dict[str, float] = {}
    clips: list[tuple[str, str, float]] = []
    for t in report["tasks"]:
        if t["status"] != "ran":
            continue
        if t["target"] == char:
            secs[t["task"]] = secs.get(t["task"], 0.0) + t["seconds"]
        elif t["target"].startswith(char + "/") and t["task"] in ("retarget", "render", "stylize", "encode"):
            clips.append((t["task"], t["target"], t["seconds"]))
    lines = [f"| stage ({char}) | this machine (2 CPU cores) | paper (RTX 4090) |", "|---|---|---|"]
    for name, tasks in GROUPS.items():
        lines.append(f"| {name} | {sum(secs.get(k, 0.0) for k in tasks):.1f} s | {PAPER[name]} |")
    for task, label in (("render", "render"), ("stylize", "stylisation inference")):
        total, frames = 0.0, 0
        for kind, target, s in clips:
            if kind != task:
                continue
            n = _frames(export, target)
            if n:
                total, frames = total + s, frames + n
        if frames:
            lines.append(f"| {label}, per frame (640² canvas) | {total / frames:.2f} s | {PAPER[label]} |")
    retarget = [s for k, _, s in clips if k == "retarget"]
    if retarget:
        lines.append(f"| retarget, per motion (incl. GLB + FBX export) | {sum(retarget) / len(retarget):.1f} s | "
                     "(Rokoko add-on) |")
    return "\n".join(lines)


def _frames(export: Path | None, target: str) -> int:
    """Frame count of a clip target (CHAR/MOTION/CAMERA) from an exported render's frames.json."""
    if export is None:
        return 0
    f = export / target / "render" / "frames.json"
    return json.loads(f.read_text())["count"] if f.is_file() else 0


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path)
    ap.add_argument("char", nargs="?", default="char1")
    ap.add_argument("--export", type=Path, default=Path("out/demo"), help="exported job outputs (frame counts)")
    args = ap.parse_args(argv)
    print(table(json.loads(args.report.read_text()), args.char, args.export))
    return 0


if __name__ == "__main__":
    sys.exit(main())
