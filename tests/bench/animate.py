"""Rig, retarget and render benchmarks (issue 5) on the bundled characters, through the engine.

    .venv/bin/python -m tests.bench.animate            # char1-4: rig time, render s/frame, edge maps
    .venv/bin/python -m tests.bench.animate --quick    # char1 only, 12 frames

Builds the demo job's characters up to the keyframe in a temporary store, then times the rig
task per character (from the engine's report), the render task per frame at 512² (margin 1.0)
and at the default 640² canvas (margin 1.25), and compares the two edge maps with the drawn
contour lines at the rest keyframe (precision against the contour mask the contour stage found,
recall against its centre lines; see line_f1). Writes bench/results/animate.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

from store.outfiles import write_file

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO))


def line_f1(pred, band, centre, tol: int = 2, reach: int = 4) -> dict:
    """Precision (edge pixels within `tol` of the drawn ink band), recall (ink centre-line pixels within
    `reach` of an edge: a 1-px edge sits on the band's rim, half a stroke from its centre) and F1."""
    import cv2
    import numpy as np

    def grow(m, r):
        return cv2.dilate(m.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)).astype(bool)

    p = float((pred & grow(band, tol)).sum() / max(pred.sum(), 1))
    r = float((centre & grow(pred, reach)).sum() / max(centre.sum(), 1))
    return {"precision": p, "recall": r, "f1": 2 * p * r / max(p + r, 1e-9)}


def build(job: Path, store: Path, chars: list[str]) -> dict:
    """Make the characters through the keyframe stage; return {(task, target): seconds} of what ran."""
    import subprocess

    report = store / "report.json"
    cmd = [sys.executable, "-m", "spinup.cli", "make", str(job), *chars, "--until", "keyframe", "-j", "1",
           "--store", str(store), "--report", str(report), "--quiet-cached"]
    subprocess.run(cmd, check=True, cwd=REPO, capture_output=True)
    doc = json.loads(report.read_text())
    return {(t["task"], t["target"]): t.get("seconds", 0.0) for t in doc["tasks"]}


def render_timing(out: Path, char: Path, frames: int, margin: float) -> dict:
    """Render `frames` frames of the dab motion on one character; seconds per frame and set-up."""
    from spinup.task import TaskContext
    from tasks.motion.read_motion import ReadMotionParams, read_motion
    from tasks.motion.retarget import RetargetParams, retarget
    from tasks.render.render import RenderParams, render

    mo, anim, fr = out / "motion", out / "anim", out / f"frames-{margin}"
    for d in (mo, anim, fr):
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
    read_motion(TaskContext(out=mo), ReadMotionParams(), REPO / "examples" / "motions" / "dab.bvh")
    t = time.perf_counter()
    retarget(TaskContext(out=anim), RetargetParams(end_s=frames / 30), char / "rig", mo, char / "colorize")
    t_retarget = time.perf_counter() - t
    t = time.perf_counter()
    render(TaskContext(out=fr), RenderParams(margin=margin, max_frames=1), char / "colorize", char / "rig", anim)
    t_one = time.perf_counter() - t
    shutil.rmtree(fr)
    fr.mkdir()
    t = time.perf_counter()
    render(TaskContext(out=fr), RenderParams(margin=margin), char / "colorize", char / "rig", anim)
    t_all = time.perf_counter() - t
    n = json.loads((fr / "frames.json").read_text())["count"]
    per = (t_all - t_one) / max(n - 1, 1)  # the one-frame run is set-up plus one frame
    return {"frames": n, "size": json.loads((fr / "frames.json").read_text())["size"], "s_per_frame": per,
            "setup_s": t_one - per, "retarget_s": t_retarget}


def edge_scores(out: Path, char: Path) -> dict:
    """F1 of both edge maps at the rest keyframe against the drawn contour lines."""
    import cv2
    from skimage.morphology import skeletonize

    from spinup.task import TaskContext
    from tasks.common.frames import read_frame
    from tasks.render.keyframe import keyframe
    from tasks.render.render import ImageParams

    band = cv2.imread(str(char / "contour_mask" / "contour_mask.png"), cv2.IMREAD_GRAYSCALE) > 127
    centre = skeletonize(band)  # the edge maps are one pixel wide, the ink is not
    res = {}
    for method in ("depth_canny", "pos_sobel"):
        d = out / f"key-{method}"
        shutil.rmtree(d, ignore_errors=True)
        d.mkdir(parents=True)
        keyframe(TaskContext(out=d), ImageParams(edges=method), char / "prepare", char / "colorize", char / "rig")
        res[method] = line_f1(read_frame(d, 0).edge, band, centre)
    return res


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    chars = ["char1"] if args.quick else ["char1", "char2", "char3", "char4"]
    frames = 12 if args.quick else 48
    res: dict = {"characters": {}, "frames": frames}
    with tempfile.TemporaryDirectory(prefix="spinup-bench-anim-") as tmp:
        tmp = Path(tmp)
        secs = build(REPO / "workflows" / "demo.toml", tmp / "store", chars)
        subprocess_export(tmp, chars)
        for c in chars:
            char = tmp / "out" / c
            row = {"rig_s": secs.get(("rig", c)), "keyframe_s": secs.get(("keyframe", c)),
                   "mask_iou": json.loads((char / "keyframe" / "keyframe.json").read_text())["mask_iou"],
                   "rig_weights": json.loads((char / "rig" / "rig.json").read_text())["weights"],
                   "edges": edge_scores(tmp / "work" / c, char)}
            if c == chars[0]:
                row["render_512"] = render_timing(tmp / "work" / c, char, frames, 1.0)
                row["render_640"] = render_timing(tmp / "work" / c, char, frames, 1.25)
            res["characters"][c] = row
    dest = REPO / "bench" / "results"
    dest.mkdir(parents=True, exist_ok=True)
    write_file(dest / ("animate-quick.json" if args.quick else "animate.json"), json.dumps(res, indent=1))
    print(table(res))
    return 0


def subprocess_export(tmp: Path, chars: list[str]) -> None:
    import subprocess

    subprocess.run([sys.executable, "-m", "spinup.cli", "export", str(REPO / "workflows" / "demo.toml"),
                    str(tmp / "out"), *chars, "--store", str(tmp / "store")], check=True, cwd=REPO, capture_output=True)


def table(res: dict) -> str:
    lines = [f"{'char':<7}{'rig s':>7}{'key IoU':>9}{'canny F1':>10}{'sobel F1':>10}  weights"]
    for c, r in res["characters"].items():
        e = r["edges"]
        lines.append(f"{c:<7}{r['rig_s'] or 0:>7.1f}{r['mask_iou']:>9.4f}{e['depth_canny']['f1']:>10.3f}"
                     f"{e['pos_sobel']['f1']:>10.3f}  {r['rig_weights']}")
    first = next(iter(res["characters"].values()))
    for k in ("render_512", "render_640"):
        t = first[k]
        lines.append(f"render {t['size']}²: {t['s_per_frame']:.3f} s/frame over {t['frames']} frames "
                     f"(+{t['setup_s']:.1f} s set-up); retarget {t['retarget_s']:.1f} s")
    mean = statistics.mean
    canny = mean(r["edges"]["depth_canny"]["f1"] for r in res["characters"].values())
    sobel = mean(r["edges"]["pos_sobel"]["f1"] for r in res["characters"].values())
    lines.append(f"mean edge F1: canny {canny:.3f}, sobel {sobel:.3f}")
    return "\n".join(lines)


if __name__ == "__main__":
    raise SystemExit(main())
