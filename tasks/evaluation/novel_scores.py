"""Scores of a stylised novel view against a synthetic ground-truth view: alignment, PSNR/SSIM, stroke F1.

Array-in/array-out helpers of `score_style_novel` (tasks.evaluation.eval_style_novel). Both cameras
are orthographic, so a render and a target view differ by a similarity without rotation (each
synthetic view is windowed alone): it is fitted from the two silhouettes' areas and centroids.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

STROKE_WINDOW = 9     # median window of the local colour a stroke is darker than, pixels at 256
STROKE_DROP = 40.0    # how much darker (luminance, 8-bit levels) a stroke pixel is than its local median
STROKE_RATIO = 0.8    # ... and at most this share of that local median's luminance, ratio


@dataclass(frozen=True)
class Similarity:
    """dst = scale * (src - src_centre) + dst_centre, (x, y) pixels with centres at integers."""

    scale: float
    src_centre: tuple[float, float]
    dst_centre: tuple[float, float]

    def matrix(self) -> np.ndarray:
        """The (2, 3) float64 affine matrix cv2.warpAffine takes."""
        import numpy as np

        s, (sx, sy), (dx, dy) = self.scale, self.src_centre, self.dst_centre
        return np.array([[s, 0.0, dx - s * sx], [0.0, s, dy - s * sy]])


def fit_similarity(src: np.ndarray, dst: np.ndarray) -> Similarity:
    """The scale + translation taking (H1, W1) bool mask `src` onto (H2, W2) bool mask `dst`: scale from
    their boxes (height + width), translation between their centroids. Boxes, not areas: a surface
    eroded by half a pixel costs a thin limb a tenth of its area but the box one pixel."""
    import numpy as np

    if not src.any() or not dst.any():
        raise ValueError("fit_similarity: an empty mask has no centroid")
    ys, xs = np.nonzero(src)
    yd, xd = np.nonzero(dst)
    extent = lambda y, x: float(np.ptp(y) + np.ptp(x) + 2)  # noqa: E731 (box height + width, pixels)
    scale = extent(yd, xd) / extent(ys, xs)
    return Similarity(scale, (float(xs.mean()), float(ys.mean())), (float(xd.mean()), float(yd.mean())))


def warp(img: np.ndarray, sim: Similarity, shape: tuple[int, int], fill: int = 255) -> np.ndarray:
    """Resample (H, W[, 3]) uint8 or bool `img` by `sim` onto a `shape` (H2, W2) canvas; bools nearest,
    colours bilinear (area-averaged when shrinking by more than 1.5), `fill` outside."""
    import cv2
    import numpy as np

    m = sim.matrix()
    if img.dtype == bool:
        out = cv2.warpAffine(img.astype(np.uint8), m, shape[::-1], flags=cv2.INTER_NEAREST, borderValue=0)
        return out > 0
    src = img
    if sim.scale < 1 / 1.5:  # pre-shrink by area so thin strokes are not aliased away
        k = sim.scale * 1.5
        src = cv2.resize(img, None, fx=k, fy=k, interpolation=cv2.INTER_AREA)
        m = m @ np.diag([1 / k, 1 / k, 1.0])
    border = (fill,) * 3 if img.ndim == 3 else fill
    return cv2.warpAffine(src, m, shape[::-1], flags=cv2.INTER_LINEAR, borderValue=border)


def stroke_pixels(rgb: np.ndarray, region: np.ndarray, window: int = STROKE_WINDOW) -> np.ndarray:
    """Dark stroke pixels of an (H, W, 3) uint8 image inside (H, W) bool `region`: luminance (BT.601)
    at least STROKE_DROP levels and at most STROKE_RATIO x below its `window`-pixel median; (H, W) bool."""
    from tasks.style.outline_stroke import dark_pixels

    return dark_pixels(rgb, region, window, STROKE_DROP, STROKE_RATIO)


def stroke_f1(pred: np.ndarray, truth: np.ndarray, tol: float = 2.0) -> dict[str, float]:
    """Precision, recall and F1 of (H, W) bool stroke pixels `pred` against `truth`, a pixel matching when
    the other side has a pixel within `tol` pixels (Euclidean); two empty maps score 1."""
    import numpy as np
    from scipy import ndimage as ndi

    def near(m: np.ndarray) -> np.ndarray:
        return ndi.distance_transform_edt(~m) <= tol if m.any() else np.zeros_like(m)

    n_pred, n_truth = int(pred.sum()), int(truth.sum())
    precision = float((pred & near(truth)).sum() / n_pred) if n_pred else float(n_truth == 0)
    recall = float((truth & near(pred)).sum() / n_truth) if n_truth else float(n_pred == 0)
    f1 = 2 * precision * recall / (precision + recall) if precision + recall else 0.0
    return {"precision": round(precision, 4), "recall": round(recall, 4), "f1": round(f1, 4)}


def view_scores(pred: np.ndarray, target: np.ndarray, target_mask: np.ndarray, target_strokes: np.ndarray,
                tol: float = 2.0, window: int = STROKE_WINDOW) -> dict[str, float]:
    """Masked PSNR/SSIM/L1 of (H, W, 3) uint8 `pred` vs `target` inside (H, W) bool `target_mask`, and
    the stroke F1 of pred's dark pixels (within the mask grown by `tol`) vs (H, W) bool `target_strokes`."""
    import cv2
    import numpy as np

    from tasks.common.scores import masked_scores

    r = int(np.ceil(tol))
    near = cv2.dilate(target_mask.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)).astype(bool)
    out = masked_scores(pred, target, target_mask)
    if out["l1"] == 0:  # masked_scores caps the PSNR of identical images; here identical means infinite
        out["psnr"] = float("inf")
    out.update({f"stroke_{k}": v for k, v in stroke_f1(stroke_pixels(pred, near, window), target_strokes, tol).items()})
    return out
