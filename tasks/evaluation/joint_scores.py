"""Scores of 2D joint estimates against reference joints: PCK, mean and per-joint errors.

PCK@thr (percentage of correct keypoints) is the share of joints whose estimate lies within
`thr` × the character's height (pixels, same units as the joints) of the reference. The height is
the caller's choice; `character_height` gives the one we use: the mask's vertical extent.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def joint_errors(pred: np.ndarray, gt: np.ndarray) -> np.ndarray:
    """Euclidean distance of each of (J, 2) `pred` to (J, 2) `gt`; (J,) float, pixels."""
    import numpy as np

    pred, gt = np.asarray(pred, np.float64), np.asarray(gt, np.float64)
    if pred.shape != gt.shape or pred.ndim != 2 or pred.shape[1] != 2:
        raise ValueError(f"expected two (J, 2) arrays of the same shape, saw {pred.shape} and {gt.shape}")
    return np.hypot(*(pred - gt).T)


def pck(pred: np.ndarray, gt: np.ndarray, height: float, thr: float = 0.1) -> float:
    """Share of the (J, 2) `pred` joints within `thr` × `height` pixels of (J, 2) `gt`, 0..1."""
    if not height > 0:
        raise ValueError(f"expected a positive character height, saw {height}")
    return float((joint_errors(pred, gt) <= thr * height).mean())


def mean_error(pred: np.ndarray, gt: np.ndarray) -> float:
    """Mean joint distance of (J, 2) `pred` to (J, 2) `gt`, pixels."""
    return float(joint_errors(pred, gt).mean())


def character_height(mask: np.ndarray) -> float:
    """Vertical extent of the foreground of an (H, W) bool mask, pixels (rows spanned, both ends included)."""
    import numpy as np

    rows = np.flatnonzero(np.asarray(mask).any(1))
    if not len(rows):
        raise ValueError("character_height needs a mask with at least one foreground pixel")
    return float(rows[-1] - rows[0] + 1)


def summarise_joints(preds: list, gts: list, heights: list[float], names: tuple[str, ...] | None = None,
                     thr: float = 0.1) -> dict:
    """Pool the scores of several characters:
    {"count", "pck", "mean_px", "max_px", "per_joint": {name: {"pck", "mean_px"}}}.

    `preds` and `gts` are lists of (J, 2) arrays, `heights` the characters' heights (pixels); `names`
    labels the J joints (default: their indices). PCK and mean error pool every joint of every character."""
    import numpy as np

    if not (len(preds) == len(gts) == len(heights)) or not preds:
        raise ValueError("expected equally long, non-empty lists of predictions, references and heights")
    err = np.stack([joint_errors(p, g) for p, g in zip(preds, gts)])  # (N, J)
    ok = err <= thr * np.asarray(heights, np.float64)[:, None]
    names = names or tuple(str(i) for i in range(err.shape[1]))
    return {
        "count": int(err.shape[0]),
        "pck": round(float(ok.mean()), 4),
        "mean_px": round(float(err.mean()), 3),
        "max_px": round(float(err.max()), 3),
        "per_joint": {n: {"pck": round(float(ok[:, k].mean()), 4), "mean_px": round(float(err[:, k].mean()), 3)}
                      for k, n in enumerate(names)},
    }
