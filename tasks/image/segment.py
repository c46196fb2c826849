"""Segment a character drawn on paper from its photo, without a learned model.

The classical recipe of AnimatedDrawings' preprocessing: adaptive threshold of the ink, close and
dilate the strokes, flood the paper from the image border, keep one connected component. Two
changes, both measured on examples/characters (IoU against the given masks): ink is the darkest
of the three channels rather than luminance, so yellow and orange crayon count as ink (char3:
0.972 -> 0.996); and the component kept is the one whose convex hull is largest, with a penalty for
touching the border, so that a stick figure beats a filled box or a table edge in a photo.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# Components touching the image border are paper edges, fingers, table: score them this much lower.
BORDER_PENALTY = 0.25
# Only the largest components by area are candidates (specks of paper texture are many).
CANDIDATES = 24


def ink_map(rgb: np.ndarray, block: int, offset: float) -> np.ndarray:
    """Mark pixels darker than their neighbourhood mean by `offset` levels in any channel; (H, W) bool."""
    import cv2

    dark = rgb.min(axis=2)  # coloured ink is dark in at least one channel, paper in none
    block = block | 1  # OpenCV needs an odd window
    th = cv2.adaptiveThreshold(dark, 255, cv2.ADAPTIVE_THRESH_MEAN_C, cv2.THRESH_BINARY_INV, block, offset)
    return th > 0


def fill_from_border(strokes: np.ndarray) -> np.ndarray:
    """Return everything not reached by flooding the non-stroke pixels from the border; (H, W) bool."""
    import cv2
    import numpy as np

    free = (~strokes).astype(np.uint8)
    _, lab = cv2.connectedComponents(free, connectivity=4)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    edge = edge[edge > 0]
    return ~np.isin(lab, edge)


def pick_component(fg: np.ndarray) -> np.ndarray:
    """Keep the component of (H, W) bool `fg` with the largest convex hull (border-touching penalised)."""
    import cv2
    import numpy as np

    n, lab, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(fg)
    h, w = fg.shape
    order = 1 + np.argsort(-stats[1:, cv2.CC_STAT_AREA], kind="stable")[:CANDIDATES]
    best, best_score = order[0], -1.0
    for i in order:
        x, y, bw, bh, _ = stats[i]
        pts = np.argwhere(lab[y : y + bh, x : x + bw] == i)[:, ::-1].astype(np.int32)
        score = cv2.contourArea(cv2.convexHull(pts)) + 1.0
        if x == 0 or y == 0 or x + bw == w or y + bh == h:
            score *= BORDER_PENALTY
        if score > best_score:
            best, best_score = i, score
    return lab == best


def segment_drawing(
    rgb: np.ndarray, work_size: int = 1000, block: int = 51, offset: float = 8.0, close: int = 2, dilate: int = 2
) -> np.ndarray:
    """Segment the character in an (H, W, 3) uint8 RGB photo; returns an (H, W) bool mask.

    `work_size`: long side the photo is shrunk to before thresholding, pixels (never enlarged);
    `block`: adaptive-threshold window, pixels at the working size; `offset`: how much darker
    than the window mean ink is, 8-bit levels; `close`, `dilate`: iterations of a 3x3 closing and
    dilation that join broken strokes and cover their anti-aliased edge.
    """
    import cv2
    import numpy as np

    from tasks.common.raster import resize_mask

    h0, w0 = rgb.shape[:2]
    s = min(1.0, work_size / max(h0, w0))
    small = rgb if s == 1.0 else cv2.resize(rgb, (round(w0 * s), round(h0 * s)), interpolation=cv2.INTER_AREA)
    ink = ink_map(small, block, offset).astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    if close:
        ink = cv2.morphologyEx(ink, cv2.MORPH_CLOSE, kernel, iterations=close)
    if dilate:
        ink = cv2.dilate(ink, kernel, iterations=dilate)
    mask = pick_component(fill_from_border(ink > 0))
    return resize_mask(mask, (h0, w0))
