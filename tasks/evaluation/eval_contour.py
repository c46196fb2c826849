"""Evaluate contour detection on synthetic characters with ground truth: learned model vs baseline."""

from __future__ import annotations

import json
from pathlib import Path

from spinup.task import Field, Params, TaskContext, task


class EvalContourParams(Params):
    """Settings of the evaluation."""

    threshold: float = Field(0.5, gt=0, lt=1, description="contour probability above which a pixel is contour, 0..1")


@task(
    params=EvalContourParams,
    inputs=("data", "weights"),
    outputs=("metrics.json",),
    libraries=("torch", "numpy", "opencv-contrib-python-headless"),
)
def eval_contour(ctx: TaskContext, params: EvalContourParams, data: Path, weights: Path) -> None:
    """Write pooled precision/recall/F1/IoU of both detectors over every sample in `data` (synth_bipeds outputs)."""
    from tasks.evaluation.contour_metrics import evaluate
    from tasks.synth.samples import synth_samples

    methods = evaluate(data, weights, params.threshold)
    doc = {"count": len(synth_samples(data)), "threshold": params.threshold, "methods": methods}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
