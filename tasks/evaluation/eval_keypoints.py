"""Evaluate joint estimation: the keypoint network vs the skeleton heuristic, on held-out synthetic
characters (per kind) and on real drawings with hand-placed joints (per character).

Both methods see the same prepared 512² drawing and its exact mask. Scores (tasks.evaluation.joint_scores):
PCK@0.1 and PCK@0.05 of the character's height (the mask's vertical extent) and the mean joint
error in pixels at 512.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from spinup.task import Field, Params, TaskContext, task
from tasks.common.joints import JOINT_NAMES


class EvalKeypointsParams(Params):
    """Settings of the evaluation."""

    flip: bool = Field(True, description="average the network's maps with those of the mirrored drawing, flag")
    low_confidence: float = Field(0.3, ge=0, le=1, description="confidence below which a joint counts as low, 0..1")
    real_names: tuple[str, ...] = Field((), description="labels of the real drawings in input order (default: "
                                        "their indices), names")


def predict_cases(cases: list[dict[str, Any]], weights: Path, flip: bool) -> None:
    """Add each method's (16, 2) joints ("net", "auto", "skeleton": what prepare's joints_model writes,
    joints snapped onto the mask) and the network's (16,) "confidence" to every case, in place."""
    from tasks.image import keypoint_net as kn
    from tasks.image.joint_estimate import estimate_joints, snap_inside

    for c in cases:
        xy, conf = kn.predict_joints(c["drawing"], c["mask"], weights, flip)
        c["net"], c["skeleton"], c["confidence"] = snap_inside(c["mask"], xy), estimate_joints(c["mask"]), conf
        c["auto_net"] = bool(conf.mean() >= kn.AUTO_MIN_CONFIDENCE)  # as keypoint_net.estimate(..., "auto")
        c["auto"] = c["net"] if c["auto_net"] else c["skeleton"]


def score_methods(cases: list[dict[str, Any]], low: float) -> dict[str, dict]:
    """Pooled scores of each method over predicted `cases` (predict_cases): {method: summary}."""
    import numpy as np

    from tasks.evaluation.joint_scores import summarise_joints

    gts, hs = [c["joints"] for c in cases], [c["height"] for c in cases]
    out = {}
    for m in ("net", "auto", "skeleton"):
        p = [c[m] for c in cases]
        s = summarise_joints(p, gts, hs, JOINT_NAMES)
        s["pck05"] = summarise_joints(p, gts, hs, JOINT_NAMES, thr=0.05)["pck"]
        out[m] = s
    out["auto"]["net_share"] = round(float(np.mean([c["auto_net"] for c in cases])), 4)
    conf = np.stack([c["confidence"] for c in cases])
    err = np.stack([np.hypot(*(c["net"] - c["joints"]).T) for c in cases])
    wrong = err > 0.1 * np.asarray(hs)[:, None]
    out["net"]["confidence_mean"] = round(float(conf.mean()), 4)
    out["net"]["low_confidence_share"] = round(float((conf < low).mean()), 4)
    out["net"]["wrong_among_low"] = round(float(wrong[conf < low].mean()), 4) if (conf < low).any() else None
    out["net"]["wrong_among_high"] = round(float(wrong[conf >= low].mean()), 4) if (conf >= low).any() else None
    return out


def synthetic_cases(data: Path) -> list[dict[str, Any]]:
    """Every sample under `data` prepared as at inference, with its kind."""
    from tasks.synth.samples import synth_samples
    from tasks.training.train_keypoints import prepared_sample, read_keypoint_sample

    out = []
    for s in synth_samples(data):
        rgb, mask, joints, kind = read_keypoint_sample(s)
        out.append({**prepared_sample(rgb, mask, joints), "kind": kind, "name": s.name})
    return out


def real_case(prepared: Path) -> dict[str, Any]:
    """A prepare output with given joints (drawing.png, mask.png, joints.json) as an evaluation case."""
    import numpy as np

    from tasks.common.raster import read_gray, read_rgba
    from tasks.evaluation.joint_scores import character_height

    doc = json.loads((prepared / "joints.json").read_text())
    mask = read_gray(prepared / "mask.png", "mask") > 127
    return {"drawing": read_rgba(prepared / "drawing.png", "drawing")[0], "mask": mask,
            "joints": np.array([doc["joints"][n] for n in JOINT_NAMES], np.float64),
            "height": character_height(mask)}


@task(params=EvalKeypointsParams, inputs=("data", "weights"), optional=("real",), outputs=("metrics.json",),
      libraries=("torch", "numpy", "opencv-contrib-python-headless", "scikit-image"))
def eval_keypoints(ctx: TaskContext, params: EvalKeypointsParams, data: Path, weights: Path,
                   real: Path | None = None) -> None:
    """Write metrics.json: each method on the held-out samples under `data` (all and per kind) and on
    each real drawing under `real` (prepare outputs with given joints, in real/0, real/1, ...)."""
    cases = synthetic_cases(Path(data))
    predict_cases(cases, weights, params.flip)
    low = params.low_confidence
    doc: dict[str, Any] = {"count": len(cases), "flip": params.flip, "low_confidence": low,
                           "synthetic": score_methods(cases, low), "kinds": {}}
    for kind in sorted({c["kind"] for c in cases}):
        sub = [c for c in cases if c["kind"] == kind]
        doc["kinds"][kind] = {"count": len(sub), **score_methods(sub, low)}
    if real is not None:
        dirs = sorted((d for d in Path(real).iterdir() if (d / "joints.json").is_file()), key=lambda d: int(d.name))
        names = params.real_names if len(params.real_names) == len(dirs) else [d.name for d in dirs]
        rc = [real_case(d) for d in dirs]
        predict_cases(rc, weights, params.flip)
        doc["real"] = {"all": score_methods(rc, low),
                       "characters": {n: score_methods([c], low) for n, c in zip(names, rc)}}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
