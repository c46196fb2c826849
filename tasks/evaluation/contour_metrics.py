"""Score predicted contour masks against labels: precision, recall, F1 and IoU of bool masks.

Also an evaluation command over synth_bipeds outputs, comparing the learned model and the
classical baseline on the same drawings:

    python -m tasks.evaluation.contour_metrics DATA [--weights weights.pt] [--threshold 0.5] [--json out.json]

DATA is one synth_bipeds output (holding index.json) or a directory of such outputs.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from tasks.common.scores import confusion, summarise
from tasks.synth.samples import read_sample, synth_samples


def evaluate(data: Path, weights: Path | None, threshold: float = 0.5) -> dict[str, dict[str, float]]:
    """Score the baseline (and the model in `weights`) on every sample under `data`; {method: scores}."""
    from tasks.image.contour_mask_baseline import contour_mask as baseline

    model = None
    if weights is not None:
        from tasks.image.contour_mask import load_model, predict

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
    ap = argparse.ArgumentParser(prog="python -m tasks.evaluation.contour_metrics", description=__doc__.splitlines()[0])
    ap.add_argument("data", type=Path, help="a synth_bipeds output or a directory of them")
    ap.add_argument("--weights", type=Path, help="a weights.pt written by train_contour")
    ap.add_argument("--threshold", type=float, default=0.5, help="contour probability threshold")
    ap.add_argument("--json", type=Path, help="also write the result to this file")
    args = ap.parse_args(argv)
    result = evaluate(args.data, args.weights, args.threshold)
    text = json.dumps(result, indent=2, sort_keys=True)
    print(text)
    if args.json:
        from store.outfiles import write_file

        write_file(args.json, text + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
