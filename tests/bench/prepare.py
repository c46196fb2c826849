"""Time `prepare` (seg_method "auto", estimated joints) on 2000-px phone photos of faint drawings.

    .venv/bin/python -m tests.bench.prepare [--count 6] [--resolution 2000] [--json PATH]

The photos are synth_photos' "faint" kind (seeds 400000 on, the held-out seeds of `spinup eval
prepare`), made in a temporary folder first. Each photo is prepared twice in one process and the
second run is timed (the first loads torch and the networks, which a worker does once): wall and
CPU seconds per photo, median and max, and which segmentation method auto kept.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print one line per photo and a summary."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--count", type=int, default=6)
    ap.add_argument("--resolution", type=int, default=2000)
    ap.add_argument("--json", type=Path)
    args = ap.parse_args(argv)
    from spinup.task import TaskContext
    from tasks.image.prepare import PrepareParams, prepare
    from tasks.synth.synth_photos import SynthPhotosParams, photo_one

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        p = SynthPhotosParams(resolution=args.resolution, kinds=("faint",))
        for seed in range(400000, 400000 + args.count):
            photo_one(root / f"{seed}", seed, p)
            for run in range(2):
                out = root / f"out-{seed}-{run}"
                out.mkdir()
                wall, cpu = time.perf_counter(), time.process_time()
                try:
                    prepare(TaskContext(out=out), PrepareParams(), drawing=root / f"{seed}" / "photo.png")
                    method = json.loads((out / "joints.json").read_text())["segmentation"]["method"]
                except Exception as e:  # noqa: BLE001  (a refused photo is a result here, not a failure)
                    method = f"refused: {type(e).__name__}"
                wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
            rows.append({"seed": seed, "wall_s": round(wall, 3), "cpu_s": round(cpu, 3), "method": method})
            print(f"seed {seed}: {wall:.2f} s wall, {cpu:.2f} s CPU, kept {method}", flush=True)
    walls = [r["wall_s"] for r in rows]
    summary = {"photos": len(rows), "resolution": args.resolution, "wall_median_s": statistics.median(walls),
               "wall_max_s": max(walls), "cpu_median_s": statistics.median(r["cpu_s"] for r in rows), "rows": rows}
    print(f"prepare on {len(rows)} photos of {args.resolution} px: median {summary['wall_median_s']:.2f} s, "
          f"max {summary['wall_max_s']:.2f} s wall; median {summary['cpu_median_s']:.2f} s CPU")
    if args.json:
        from store.outfiles import write_file

        write_file(args.json, (json.dumps(summary, indent=1) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
