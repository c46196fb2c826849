"""Time goals that used to be test assertions (issue 13): the tests now check what happens, this times it.

    .venv/bin/python -m tests.bench.timing            # 3 repeats each, medians
    .venv/bin/python -m tests.bench.timing --quick    # 1 repeat

- retarget (the numpy solve) of each bundled motion at its native rate onto the synthetic 22-bone rig of
  tests/unit/test_retarget_solve.py: goal < 1 s per motion
- refusing a 30k x 30k PNG from its header (tests/unit/test_hostile_inputs.py): goal < 5 s
- refusing a BVH of 3 million frames (18 MB) on its frame count: goal < 10 s

Writes bench/results/timing.json (timing-quick.json with --quick) and prints a table. The machine is small and
shared: a missed goal is reported, not raised.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

from store.outfiles import write_file

REPO = Path(__file__).resolve().parents[2]
sys.path[:0] = [str(REPO), str(REPO / "tests" / "fixtures")]

HEAD = "HIERARCHY\nROOT hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zrotation\n"


def timed(fn, repeats: int) -> list[float]:
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return out


def refused(fn, match: str):
    """fn, wrapped: it must raise the InputError naming `match` (a refusal that did not happen is no timing)."""
    from spinup.errors import InputError

    def run():
        try:
            fn()
        except InputError as e:
            if match not in str(e):
                raise
            return
        raise AssertionError(f"expected an InputError about {match!r}")

    return run


def bench(repeats: int) -> dict:
    from hostile import png_bytes

    from tasks.common.raster import read_rgba
    from tasks.motion.bvh import parse_bvh
    from tasks.motion.read_motion import motion_arrays
    from tasks.motion.retarget_solve import retarget
    from tests.unit.test_retarget_solve import make_rig

    rows: dict[str, dict] = {}
    rig = make_rig(30)
    for path in sorted((REPO / "examples" / "motions").glob("*.bvh")):
        bvh = parse_bvh(path.read_bytes())
        motion = motion_arrays(bvh, 0, bvh.num_frames)
        ts = timed(lambda motion=motion, bvh=bvh: retarget(motion, rig, fps=1.0 / bvh.frame_time, facing="rest"),
                   repeats)
        rows[f"retarget {path.stem} ({bvh.num_frames} frames)"] = {"s": ts, "goal_s": 1.0}
    with tempfile.TemporaryDirectory(prefix="spinup-bench-timing-") as tmp:
        png = Path(tmp) / "bomb.png"
        png.write_bytes(png_bytes(30000, 30000))
        ts = timed(refused(lambda: read_rgba(png, "drawing"), "over the limit"), repeats)
        rows["refuse a 30k x 30k PNG"] = {"s": ts, "goal_s": 5.0}
    text = HEAD + "}\nMOTION\nFrames: 3000000\nFrame Time: 0.01\n" + "0 0 0\n" * 3_000_000
    ts = timed(refused(lambda: parse_bvh(text), "over the limit"), repeats)
    rows["refuse a 3M-frame BVH (18 MB)"] = {"s": ts, "goal_s": 10.0}
    for r in rows.values():
        r["median_s"] = round(statistics.median(r["s"]), 4)
        r["s"] = [round(x, 4) for x in r["s"]]
        r["meets_goal"] = r["median_s"] < r["goal_s"]
    return rows


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.timing", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one repeat of each")
    args = ap.parse_args(argv)
    rows = bench(1 if args.quick else 3)
    res = {"time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "quick": args.quick, "cpus": os.cpu_count(),
           "load_average": round(os.getloadavg()[0], 2), "rows": rows}
    dest = REPO / "bench" / "results" / ("timing-quick.json" if args.quick else "timing.json")
    dest.parent.mkdir(parents=True, exist_ok=True)
    write_file(dest, json.dumps(res, indent=1))
    print(f"{'measure':<44}{'median s':>10}{'goal s':>8}")
    for name, r in rows.items():
        print(f"{name:<44}{r['median_s']:>10.3f}{r['goal_s']:>8.1f}  {'MET' if r['meets_goal'] else 'MISSED'}")
    print(f"load average at the end {res['load_average']}; results: {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
