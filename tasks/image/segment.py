"""Segment a character drawn on paper from its photo, without a learned model.

Two methods share the steps of AnimatedDrawings' preprocessing (adaptive threshold of the ink,
flood the paper from the image border, keep one connected component), where ink is the darkest of
the three channels (yellow crayon counts) and the component kept is the one whose convex hull is
largest, with a penalty for touching the border (a stick figure beats a table edge):

- "flood": the recipe as it was (close and dilate the strokes twice). Its edge lies about two
  pixels out on the paper, and an outline with pen-lift gaps lets the flood in.
- "ink" (the default, issue 11): remove ruled or squared paper lines, draw pen-lift gaps shut
  from stroke ends (tasks.image.ink.bridge_gaps), keep paper-coloured holes of a coloured drawing
  out, and snap the edge to where the outline stroke covers half a pixel.

`segment` also counts how many characters the sheet holds, for prepare's warning.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# Components touching the image border are paper edges, fingers, table: score them this much lower.
BORDER_PENALTY = 0.25
# Only the largest components by area are candidates (specks of paper texture are many).
CANDIDATES = 24
# Another component is counted as a second character when it has this share of the kept one's area.
CHARACTER_SHARE = 0.15
# An enclosed region has the paper's colour when no channel differs from the paper's by this, levels.
PAPER_DELTA = 22.0
# A pixel is coloured (a fill, crayon) when a channel differs from the paper's by more than this, levels;
# the paper's colour is interpolated over this share of the photo's long side.
COLOUR_DELTA = 30.0
COLOUR_SIGMA = 0.05
# Gaps up to this share of the bridged gap width are also closed by morphological closing (ends that
# overlap without meeting); wider would join an arm raised beside the head to it.
CLOSE_SHARE = 0.25
# A drawing is "coloured" (its paper-coloured enclosed regions are holes) above this share of colour.
COLOURED_DRAWING = 0.6
# Paper holes smaller than this share of the foreground stay in (eye whites, teeth, buttons).
HOLE_MIN_SHARE = 0.01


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


def pick_component(fg: np.ndarray) -> tuple[np.ndarray, int]:
    """Keep the component of (H, W) bool `fg` with the largest convex hull (border-touching penalised);
    returns it and how many components look like characters (at least CHARACTER_SHARE of its area,
    off the border)."""
    import cv2
    import numpy as np

    n, lab, stats, _ = cv2.connectedComponentsWithStats(fg.astype(np.uint8), connectivity=8)
    if n <= 1:
        return np.zeros_like(fg), 0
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
    x, y, bw, bh, area = (stats[1:, k] for k in range(5))
    inner = (x > 0) & (y > 0) & (x + bw < w) & (y + bh < h)  # the border's components are paper edges, table
    count = int(((area >= CHARACTER_SHARE * stats[best, cv2.CC_STAT_AREA]) & (inner | (np.arange(1, n) == best))).sum())
    return lab == best, count



@dataclass(frozen=True)
class Segmentation:
    """A segmented photo: the (H, W) bool mask of the character kept, and how many were seen."""

    mask: np.ndarray
    characters: int


def paper_holes(rgb: np.ndarray, fg: np.ndarray, ink: np.ndarray, min_share: float) -> np.ndarray:
    """Find enclosed regions of (H, W) bool `fg` that show the paper in a coloured drawing; (H, W) bool.

    The paper's colour under each pixel is interpolated from the pixels outside `fg`. A region
    enclosed by ink is a hole (paper between an arm and the body) when it has the paper's colour,
    covers at least `min_share` of the foreground, and most of the drawing's enclosed area is
    coloured; in an outline-only drawing every enclosed region is the character.
    """
    import cv2
    import numpy as np

    from tasks.image.ink import local_mean

    papery = colour_distance(rgb, local_mean(rgb, ~fg, 0.08 * max(fg.shape))[0]) < PAPER_DELTA
    inside = fg & ~ink
    n, lab, stats, _ = cv2.connectedComponentsWithStats(inside.astype(np.uint8), connectivity=4)
    if n <= 1:
        return np.zeros_like(fg)
    share = np.bincount(lab.ravel(), weights=papery.ravel(), minlength=n) / np.maximum(stats[:, cv2.CC_STAT_AREA], 1)
    area = stats[:, cv2.CC_STAT_AREA].astype(float)
    coloured = float((area[1:] * (share[1:] < 0.5)).sum() / max(area[1:].sum(), 1))
    if coloured < COLOURED_DRAWING:
        return np.zeros_like(fg)
    hole = np.zeros(n, bool)
    hole[1:] = (share[1:] > 0.8) & (area[1:] >= min_share * fg.sum())
    return hole[lab]


def colour_distance(rgb: np.ndarray, paper: np.ndarray) -> np.ndarray:
    """The largest channel difference between an (H, W, 3) photo and (H, W, 3) paper colours; (H, W)."""
    import numpy as np

    return np.abs(rgb.astype(np.float32) - paper).max(axis=2)


def coloured(rgb: np.ndarray, ink: np.ndarray, sigma: float, sheet: np.ndarray | None = None) -> np.ndarray:
    """Mark the pixels off the (H, W) bool ink of an (H, W, 3) photo whose colour is not the paper's
    (fills, crayon), specks dropped; (H, W) bool.

    The paper is what the border's flood reaches around the (H, W) bool ink, on the (H, W) bool
    `sheet` only (None: everywhere; a table beside it is no paper); estimated twice, the second time
    without the pixels the first estimate called coloured (a fill the flood leaked into).
    """
    from tasks.image.ink import drop_specks, local_mean

    paper = ~fill_from_border(ink)
    if sheet is not None:
        paper &= sheet
    for _ in range(2):
        col = colour_distance(rgb, local_mean(rgb, paper, sigma)[0]) > COLOUR_DELTA
        if sheet is not None:
            col &= sheet
        paper = paper & ~col
    return drop_specks(col & ~ink, max(8, round(2e-4 * ink.size)))


def closed_fill(ink: np.ndarray, radius: float) -> np.ndarray:
    """Fill what (H, W) bool `ink` encloses once its gaps up to 2 x `radius` pixels are closed (dilate,
    flood from the border, erode back); (H, W) bool. Catches the gaps bridging from stroke ends
    misses (a circle head whose ends overlap without touching)."""
    import cv2
    import numpy as np

    r = int(round(radius))
    if r < 1:
        return np.zeros_like(ink)
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    closed = cv2.dilate(ink.astype(np.uint8), disc) > 0
    inside = fill_from_border(closed) & ~closed
    # What closing encloses against the photo's edge (strips of ruled paper) is not a drawing's inside.
    n, lab = cv2.connectedComponents(inside.astype(np.uint8), connectivity=4)
    grown = cv2.dilate(inside.astype(np.uint8), disc) > 0
    n2, lab2 = cv2.connectedComponents(grown.astype(np.uint8), connectivity=8)
    edge = np.unique(np.concatenate([lab2[0], lab2[-1], lab2[:, 0], lab2[:, -1]]))
    return grown & ~np.isin(lab2, edge[edge > 0])


def largest(mask: np.ndarray) -> np.ndarray:
    """Keep the largest 8-connected component of an (H, W) bool mask (crumbs of a snapped edge go)."""
    import cv2
    import numpy as np

    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    return mask if n <= 2 else lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))


def shrink(rgb: np.ndarray, work_size: int) -> np.ndarray:
    """Shrink an (H, W, 3) photo so that its long side is at most `work_size` pixels."""
    import cv2

    h0, w0 = rgb.shape[:2]
    s = min(1.0, work_size / max(h0, w0))
    return rgb if s == 1.0 else cv2.resize(rgb, (round(w0 * s), round(h0 * s)), interpolation=cv2.INTER_AREA)


def segment_flood(rgb: np.ndarray, work_size: int = 1000, block: int = 51, offset: float = 8.0, close: int = 2,
                  dilate: int = 2) -> Segmentation:
    """Segment with the recipe before issue 11: close and dilate the ink, flood, keep one component."""
    import cv2
    import numpy as np

    from tasks.common.raster import resize_mask

    ink = ink_map(shrink(rgb, work_size), block, offset).astype(np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    if close:
        ink = cv2.morphologyEx(ink, cv2.MORPH_CLOSE, kernel, iterations=close)
    if dilate:
        ink = cv2.dilate(ink, kernel, iterations=dilate)
    mask, count = pick_component(fill_from_border(ink > 0))
    return Segmentation(resize_mask(mask, rgb.shape[:2]), count)


def segment(rgb: np.ndarray, work_size: int = 1000, block: int = 51, offset: float = 8.0, close: int = 1,
            gap: float = 0.03, holes: bool = False, faint: bool = False) -> Segmentation:
    """Segment the character in an (H, W, 3) uint8 RGB photo of a drawing on paper.

    `work_size`: long side the photo is shrunk to first, pixels (never enlarged); `block`: adaptive
    threshold window, pixels at the working size; `offset`: how much darker than the window's mean
    ink is, 8-bit levels; `close`: 3x3 closing iterations joining broken strokes; `gap`: the widest
    pen-lift gap closed, fraction of the character's longer side; `holes`: keep paper holes of a
    coloured drawing out of the mask; `faint`: find the ink by flattening the light and a hysteresis
    threshold against the paper's noise (tasks.image.sheet) instead of the adaptive threshold.
    Either way ink is looked for on the sheet only, when a table shows beside it.
    """
    import cv2
    import numpy as np

    from tasks.common.raster import mask_box, resize_mask
    from tasks.image.ink import bridge_gaps, ruled_lines, snap_edge
    from tasks.image.sheet import faint_ink, find_sheet, flatten, inner_sheet

    small = shrink(rgb, work_size)
    sheet = find_sheet(small)
    inner = inner_sheet(sheet)
    ink = faint_ink(flatten(small.min(axis=2), sheet), inner) if faint else ink_map(small, block, offset)
    ink &= inner
    ruled = ruled_lines(ink, None if sheet.all() else inner, fill=faint)
    ink &= ~ruled
    if close:
        ink = cv2.morphologyEx(ink.astype(np.uint8), cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8),
                               iterations=close) > 0
    col = coloured(small, ink, COLOUR_SIGMA * max(ink.shape), None if sheet.all() else inner)
    if faint and ruled.any():  # a coloured ruling is no fill either (in a filled drawing, though, this cuts fills)
        col &= cv2.dilate(ruled.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=2) == 0
    ink |= col
    fg = fill_from_border(ink)
    first = pick_component(fg)[0]
    if first.any():
        x0, y0, x1, y1 = mask_box(first)
        reach = gap * max(x1 - x0, y1 - y0)
        ink |= bridge_gaps(ink, reach)
        fg = fill_from_border(ink) | closed_fill(ink, CLOSE_SHARE * reach)
    if holes:
        fg &= ~paper_holes(small, fg, ink, HOLE_MIN_SHARE)
    mask, count = pick_component(fg)
    if mask.any():
        mask = largest(snap_edge(small.min(axis=2), mask) & ~(fg & ~mask))  # never grows into a neighbour
    return Segmentation(resize_mask(mask, rgb.shape[:2]), count)


def segment_drawing(rgb: np.ndarray, method: str = "ink", **settings) -> np.ndarray:
    """Segment the character in an (H, W, 3) uint8 RGB photo with `method` ("ink" or "flood"); (H, W) bool."""
    return (segment if method == "ink" else segment_flood)(rgb, **settings).mask
