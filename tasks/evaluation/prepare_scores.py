"""Score a segmentation against ground truth: the paper on the mask's rim (mask IoU: tasks.common.scores.iou).

Used by `spinup eval prepare` (tasks.evaluation.eval_prepare; joints: tasks.evaluation.joint_scores). On synthetic photos the paper is
known exactly (everything outside the true mask); on real photos a pixel is paper when it is less
than PAPER_CONTRAST levels darker (darkest channel) than the paper measured just outside the mask.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# A real photo's pixel is paper when it is less than this much darker than the paper nearby, levels.
PAPER_CONTRAST = 15.0
# The rim whose paper share is reported: this many pixels inside the mask's edge.
RING = 2


def ring(mask: np.ndarray, width: int = RING) -> np.ndarray:
    """The outer `width` pixels of an (H, W) bool mask; (H, W) bool."""
    import cv2
    import numpy as np

    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=width,
                      borderType=cv2.BORDER_CONSTANT, borderValue=0)
    return mask & ~inner.astype(bool)


def paper_pixels(rgb: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Mark the paper of a real (H, W, 3) photo: pixels barely darker than the paper just outside the
    (H, W) bool `reference` mask (a local mean over clearly outside pixels); (H, W) bool."""
    import cv2
    import numpy as np

    from tasks.image.ink import local_mean

    dark = rgb.min(axis=2).astype(np.float32)
    outside = (~cv2.dilate(reference.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=4).astype(bool))
    level = local_mean(dark, outside, max(4.0, 0.01 * max(dark.shape)))[0]
    return (level - dark) < PAPER_CONTRAST


def paper_ring_share(mask: np.ndarray, paper: np.ndarray) -> float:
    """Share of the (H, W) bool mask's outer ring that is (H, W) bool paper (0 for an empty mask)."""
    r = ring(mask)
    return float(paper[r].mean()) if r.any() else 0.0
