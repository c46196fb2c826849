"""The measures standing in for the paper's user study (§4.3): style preservation and motion consistency.

Style preservation, at the rest pose, where every method's frame is aligned with the drawing:
masked PSNR/SSIM against the drawing inside its mask (tasks.common.scores; outside the mask the
frame is given the drawing's pixels, so SSIM's windows see no background), and stroke F1: the
drawing's ink pixels (darker than the Otsu level of its grey values inside the mask; one level per
character, used for every method) against the method's, a pixel counting as matched within
`tol` pixels. Over a clip: ink ratio, the mean share of the character's pixels that are ink,
divided by the drawing's share (1 = as much stroke as the drawing).

Motion consistency: the shipped keypoint model (never trained on any method's frames) reads the 16
joints off each front frame (the character cut out by its alpha, cropped as prepare crops a
drawing); PCK@0.1 and mean error, both against the motion's joints projected by the front camera,
as fractions of the drawing's height.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def ink_level(drawing: np.ndarray, mask: np.ndarray) -> float:
    """Otsu threshold of the (R, R, 3) drawing's grey levels inside its (R, R) bool mask, 8-bit levels."""
    import cv2
    import numpy as np

    grey = cv2.cvtColor(drawing, cv2.COLOR_RGB2GRAY)[mask]
    level, _ = cv2.threshold(grey.reshape(-1, 1).astype(np.uint8), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return float(level)


def ink(rgb: np.ndarray, region: np.ndarray, level: float) -> np.ndarray:
    """(H, W) bool: pixels of (H, W, 3) uint8 `rgb` inside `region` darker than `level`."""
    import cv2

    return (cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY) < level) & region


def rest_scores(img: np.ndarray, drawing: np.ndarray, mask: np.ndarray, level: float, tol: float) -> dict:
    """PSNR, SSIM, L1 (tasks.common.scores.masked_scores) and stroke F1 of a rest-pose (R, R, 3) frame vs the drawing."""
    import cv2
    import numpy as np

    from tasks.common.scores import masked_scores
    from tasks.evaluation.novel_scores import stroke_f1

    # Outside the mask every method shows its own background: give SSIM's windows the drawing's there,
    # so only what differs inside the character counts.
    out = masked_scores(np.where(mask[..., None], img, drawing), drawing, mask)
    band = cv2.dilate(mask.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)  # outlines may sit just outside
    out["stroke_f1"] = stroke_f1(ink(img, band, level), ink(drawing, band, level), tol)["f1"]
    return out


def ink_share(rgb: np.ndarray, alpha: np.ndarray, level: float) -> float:
    """Share of the character's pixels ((H, W) bool `alpha`) that are ink in (H, W, 3) `rgb`; NaN if empty."""
    return float(ink(rgb, alpha, level).sum() / alpha.sum()) if alpha.any() else float("nan")


def read_pose(rgb: np.ndarray, alpha: np.ndarray, weights) -> np.ndarray:
    """Estimate the 16 joints (tasks.common.joints order) of the character in an (S, S, 3) frame with
    (S, S) bool alpha, cropping it the way prepare crops a drawing; (16, 2) frame pixels."""
    import numpy as np

    from tasks.common.raster import cut_square, mask_box, resize_color, resize_mask, square_crop
    from tasks.image.keypoint_net import predict_joints

    crop = square_crop(mask_box(alpha), 0.05, 512)
    img = cut_square(np.where(alpha[..., None], rgb, 255).astype(np.uint8), crop, 255)
    m = cut_square(alpha, crop, False)
    xy, _ = predict_joints(resize_color(img, 512), resize_mask(m, (512, 512)), weights)
    return crop.invert(xy)


def pose_scores(preds: list, targets: list, names: list[str], height: float) -> dict:
    """PCK@0.1 and mean error (fractions of `height`) of (16, 2) estimates against (K, 2) projected joints `names`."""
    import numpy as np

    from tasks.common.joints import JOINT_NAMES

    cols = [JOINT_NAMES.index(n) for n in names]
    err = np.stack([np.linalg.norm(p[cols] - t, axis=1) for p, t in zip(preds, targets)]) / height  # (T, K)
    return {"pck": round(float((err <= 0.1).mean()), 4), "mean_err": round(float(err.mean()), 4),
            "frames": len(preds)}
