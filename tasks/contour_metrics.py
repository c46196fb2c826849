"""Score predicted contour masks against labels: precision, recall, F1 and IoU of bool masks.

Also an evaluation command over synth_bipeds outputs, comparing the learned model and the
classical baseline on the same drawings:

    python -m tasks.contour_metrics DATA [--weights weights.pt] [--threshold 0.5] [--json out.json]

DATA is one synth_bipeds output (holding index.json) or a directory of such outputs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import TYPE_CHECKING, Iterable

if TYPE_CHECKING:
    import numpy as np


def confusion(pred: np.ndarray, truth: np.ndarray) -> tuple[int, int, int]:
    """Count true positives, false positives and false negatives of (H, W) bool `pred` against `truth`."""
    import numpy as np

    pred, truth = np.asarray(pred, bool), np.asarray(truth, bool)
    if pred.shape != truth.shape:
        raise ValueError(f"prediction is {pred.shape} but the label is {truth.shape}")
    tp = int(np.count_nonzero(pred & truth))
    return tp, int(np.count_nonzero(pred)) - tp, int(np.count_nonzero(truth)) - tp


def scores(tp: int, fp: int, fn: int) -> dict[str, float]:
    """Precision, recall, F1 and IoU from counts; an empty prediction of an empty label scores 1 on all four."""
    def ratio(num: int, den: int) -> float:
        return num / den if den else 1.0  # nothing to find and nothing claimed: perfect, not undefined

    return {
        "precision": ratio(tp, tp + fp),
        "recall": ratio(tp, tp + fn),
        "f1": ratio(2 * tp, 2 * tp + fp + fn),
        "iou": ratio(tp, tp + fp + fn),
    }


def mask_scores(pred: np.ndarray, truth: np.ndarray) -> dict[str, float]:
    """Precision, recall, F1 and IoU of (H, W) bool `pred` against (H, W) bool `truth`."""
    return scores(*confusion(pred, truth))


def summarise(counts: Iterable[tuple[int, int, int]]) -> dict[str, float]:
    """Pool per-image (tp, fp, fn) into set-level scores, plus the mean per-image F1 and IoU as mean_f1, mean_iou."""
    counts = list(counts)
    pooled = scores(*(sum(c[i] for c in counts) for i in range(3)))
    per = [scores(*c) for c in counts]
    n = max(len(per), 1)
    pooled["mean_f1"] = sum(p["f1"] for p in per) / n
    pooled["mean_iou"] = sum(p["iou"] for p in per) / n
    pooled["images"] = len(counts)
    return pooled


def synth_samples(data: Path) -> list[Path]:
    """List the sample directories of a synth_bipeds output, or of every such output directly under `data`."""
    data = Path(data)
    chunks = [data] if (data / "index.json").is_file() else sorted(
        (d for d in data.iterdir() if (d / "index.json").is_file()), key=lambda d: (len(d.name), d.name))
    out = []
    for chunk in chunks:
        for seed in json.loads((chunk / "index.json").read_text())["seeds"]:
            out.append(chunk / f"{int(seed):06d}")
    return out


def read_sample(sample: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a synth sample's drawing (H, W, 3) uint8, mask (H, W) bool and contour label (H, W) bool."""
    from tasks.raster import read_gray, read_rgba

    rgb, _ = read_rgba(sample / "drawing.png", f"{sample}/drawing.png")
    return rgb, read_gray(sample / "mask.png", "mask") > 127, read_gray(sample / "contour.png", "contour") > 127


def evaluate(data: Path, weights: Path | None, threshold: float = 0.5) -> dict[str, dict[str, float]]:
    """Score the baseline (and the model in `weights`) on every sample under `data`; {method: scores}."""
    from tasks.contour_mask_baseline import contour_mask as baseline

    model = None
    if weights is not None:
        from tasks.contour_mask import load_model, predict

        model = load_model(weights)
    counts: dict[str, list] = {"baseline": [], "ffc": []}
    seconds = []
    for sample in synth_samples(data):
        rgb, mask, truth = read_sample(sample)
        counts["baseline"].append(confusion(baseline(rgb, mask), truth))
        if model is not None:
            t = time.perf_counter()
            prob = predict(model, rgb, mask)
            seconds.append(time.perf_counter() - t)
            counts["ffc"].append(confusion((prob >= threshold) & mask, truth))
    out = {k: summarise(v) for k, v in counts.items() if v}
    if seconds:
        out["ffc"]["seconds_per_image"] = sorted(seconds)[len(seconds) // 2]
    return out


def main(argv: list[str] | None = None) -> int:
    """Print the evaluation of the baseline and an optional model as JSON."""
    ap = argparse.ArgumentParser(prog="python -m tasks.contour_metrics", description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="a synth_bipeds output or a directory of them")
    ap.add_argument("--weights", type=Path, help="a weights.pt written by train_contour")
    ap.add_argument("--threshold", type=float, default=0.5, help="contour probability threshold")
    ap.add_argument("--json", type=Path, help="also write the result to this file")
    args = ap.parse_args(argv)
    result = evaluate(args.data, args.weights, args.threshold)
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if args.json:
        args.json.write_text(text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
