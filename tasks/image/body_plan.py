"""Tell when a drawing does not look like a biped, before a biped skeleton is silently fitted to it.

`not_a_biped` reads the prepared mask and the keypoint network's confidences and names what it saw:
legs (separate runs of the mask across the bottom of a wide body: three or more is an animal), arms
(separate runs across each side: two or more on both sides is several arm pairs), or a low mean
confidence. prepare then warns and says how to give the joints.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# Mean keypoint confidence below this: the network does not recognise a biped, 0..1.
LOW_MEAN_CONFIDENCE = 0.45
# A body at least this much wider than tall, ratio, with at least this many legs below, is an animal.
WIDE_BODY, MANY_LEGS = 1.15, 3
# At least this many arms on each side are several arm pairs.
MANY_ARMS = 2
# A run narrower than this share of the box side is a stray pixel, not a limb.
MIN_RUN = 0.02


def runs(line: np.ndarray, least: int) -> int:
    """Count the runs of True at least `least` long in a (N,) bool line."""
    import numpy as np

    d = np.diff(np.concatenate([[0], line.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(d == 1), np.flatnonzero(d == -1)
    return int(((ends - starts) >= least).sum())


def not_a_biped(mask: np.ndarray, confidence: np.ndarray | None) -> list[str]:
    """Name what makes an (R, R) bool prepared mask with (J,) keypoint confidences look unlike a biped
    (empty when it looks like one)."""
    import numpy as np

    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return []
    y0, y1, x0, x1 = ys.min(), ys.max() + 1, xs.min(), xs.max() + 1
    box = mask[y0:y1, x0:x1]
    h, w = box.shape
    seen = []
    legs = min(runs(box[int(f * h)], max(2, int(MIN_RUN * w))) for f in (0.88, 0.94))
    if w >= WIDE_BODY * h and legs >= MANY_LEGS:
        seen.append(f"{legs} legs below a body {w / h:.1f}x as wide as tall")
    mid = slice(int(0.15 * h), int(0.85 * h))
    arms = [min(runs(box[mid, int(f * w)], max(2, int(MIN_RUN * h))) for f in fs) for fs in ((0.06, 0.12), (0.88, 0.94))]
    if min(arms) >= MANY_ARMS:
        seen.append(f"{arms[0]} arms on the left, {arms[1]} on the right")
    if confidence is not None and float(np.mean(confidence)) < LOW_MEAN_CONFIDENCE:
        seen.append(f"mean keypoint confidence {float(np.mean(confidence)):.2f}")
    return seen
