"""Compare results with references: P/R/F1/IoU of bool masks, masked PSNR/SSIM/L1 of colour images.

The one implementation of each score, shared by the stages that validate while they train and by
the evaluation tasks, so a training log and `spinup eval` report the same number.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from typing import TYPE_CHECKING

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


def iou(a: np.ndarray, b: np.ndarray) -> float:
    """Intersection over union of two (H, W) bool masks (1 for two empty ones)."""
    import numpy as np

    union = int(np.count_nonzero(a | b))
    return float(np.count_nonzero(a & b) / union) if union else 1.0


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


def masked_scores(pred: np.ndarray, target: np.ndarray, region: np.ndarray) -> dict[str, float]:
    """PSNR (dB), SSIM and L1 (levels) of (H, W, 3) uint8 `pred` vs `target` inside the (H, W) bool `region`.

    SSIM uses the Gaussian window (sigma 1.5) of Wang et al. 2004 over the whole image and is then
    averaged inside `region`; an empty region scores NaN."""
    import numpy as np
    from skimage.metrics import structural_similarity

    if not region.any():
        return {"psnr": float("nan"), "ssim": float("nan"), "l1": float("nan")}
    a, b = pred.astype(np.float64), target.astype(np.float64)
    mse = float(((a - b) ** 2)[region].mean())
    _, smap = structural_similarity(a, b, channel_axis=2, data_range=255.0, full=True, gaussian_weights=True)
    return {"psnr": round(10 * math.log10(255.0 ** 2 / max(mse, 1e-10)), 3),
            "ssim": round(float(smap.mean(axis=2)[region].mean()), 4),
            "l1": round(float(np.abs(a - b)[region].mean()), 3)}
