"""Find the sheet of paper in a photo and flatten its light, so faint strokes can be thresholded.

Pure array functions used by tasks.image.segment:

- `find_sheet`: where the table shows beyond the sheet's edge. A phone photo often shows the table on
  one or two sides; the sheet's edge is then a long dark-to-light step that the adaptive threshold
  reads as ink, and the flood from the border finds the whole sheet enclosed by it. The table is
  the darker part of the photo's paper level (a closing removes the strokes), joined to the border,
  split from the paper by Otsu's threshold and kept only when the paper left is convex (a dark
  character touching the border leaves a concave sheet) and the edge is sharp (a cast shadow
  reaching the border is as dark but blurred over several percent of the photo).
- `flatten`: divide the darkest channel by a large-scale estimate of the paper under it (the usual
  document shadow removal), so shadows and light gradients leave the paper at 0 darkness.
- `faint_ink`: hysteresis threshold of that darkness relative to the paper's own noise: confident
  stroke pixels (HIGH_SIGMAS) grow along connected fainter ones (LOW_SIGMAS).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# The sheet is looked for at this long side, pixels.
SHEET_SIZE = 256
# Strokes narrower than this share of the long side vanish from the paper level (closing disc radius).
PAPER_CLOSE = 0.02
# A table is at least this many 8-bit levels darker than the paper ...
TABLE_CONTRAST = 25.0
# ... covers at least this share of the photo (a dark corner smaller than that is a vignette) ...
TABLE_MIN_SHARE = 0.01
# ... and its edge rises over at most this share of the long side (a shadow's over 6 % or more).
TABLE_EDGE_WIDTH = 0.025
# The sheet fills at least this share of its convex hull (a sheet is convex; paper around a dark
# character touching the border is not).
SHEET_SOLIDITY = 0.95
# Ink is looked for this share of the long side (and 3 px) inside the sheet's edge.
SHEET_MARGIN = 0.008
# Paper level for flattening: closing disc radius and then blur, shares of the long side.
FLAT_CLOSE = 0.012
# Hysteresis of faint_ink: seeds this many noise sigmas dark, grown through this many, and never
# below the absolute floors (darkness 0..1, a share of the paper's level).
HIGH_SIGMAS, LOW_SIGMAS = 7.0, 3.5
HIGH_FLOOR, LOW_FLOOR = 0.06, 0.025


def _disc(radius: float):
    import cv2

    r = max(int(round(radius)), 1)
    return cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))


def find_sheet(rgb: np.ndarray) -> np.ndarray:
    """Return the (H, W) bool sheet of an (H, W, 3) uint8 photo: all True when no table shows."""
    import cv2
    import numpy as np

    H, W = rgb.shape[:2]
    k = min(1.0, SHEET_SIZE / max(H, W))
    small = rgb if k == 1.0 else cv2.resize(rgb, (round(W * k), round(H * k)), interpolation=cv2.INTER_AREA)
    h, w = small.shape[:2]
    level = cv2.morphologyEx(small.min(axis=2), cv2.MORPH_CLOSE, _disc(PAPER_CLOSE * max(h, w)))
    level = cv2.GaussianBlur(level, (0, 0), 1.0)
    t, _ = cv2.threshold(level, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    low = level < t
    n, lab, stats, _ = cv2.connectedComponentsWithStats(low.astype(np.uint8), connectivity=8)
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    table = np.isin(lab, border[border > 0])
    paper = ~table
    if table.mean() < TABLE_MIN_SHARE or paper.mean() < 0.3:
        return np.ones((H, W), bool)
    # A sheet is a convex quadrilateral in the photo: what is left of a character's dark body is not.
    cs, _ = cv2.findContours(paper.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
    big = max(cs, key=cv2.contourArea)
    if cv2.contourArea(big) < SHEET_SOLIDITY * cv2.contourArea(cv2.convexHull(big)):
        return np.ones((H, W), bool)
    lv = level.astype(np.float32)
    contrast = float(np.median(lv[paper]) - np.median(lv[table]))
    if contrast < TABLE_CONTRAST:
        return np.ones((H, W), bool)
    gy, gx = np.gradient(lv)
    edge = (cv2.dilate(table.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & paper
    edge &= ~np.pad(np.zeros((h - 4, w - 4), bool), 2, constant_values=True)  # the photo's own border is no edge
    if edge.sum() < 8:
        return np.ones((H, W), bool)
    steep = np.hypot(gx, gy)
    # Edge width: the contrast over the steepest rise near the edge (2.5 sigma for a blurred step).
    near = cv2.dilate(steep, np.ones((5, 5), np.uint8))[edge]
    width = contrast / max(float(np.median(near)), 1e-6)
    if width > TABLE_EDGE_WIDTH * max(h, w):
        return np.ones((H, W), bool)
    sheet = cv2.resize(paper.astype(np.uint8), (W, H), interpolation=cv2.INTER_NEAREST) > 0
    n, lab, stats, _ = cv2.connectedComponentsWithStats(sheet.astype(np.uint8), connectivity=4)
    return lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA])) if n > 2 else sheet


def inner_sheet(sheet: np.ndarray) -> np.ndarray:
    """Shrink an (H, W) bool sheet by SHEET_MARGIN (its edge and the shadow along it are no ink); a
    sheet that is the whole photo stays whole."""
    import cv2

    if sheet.all():
        return sheet
    return cv2.erode(sheet.astype("uint8"), _disc(max(3.0, SHEET_MARGIN * max(sheet.shape)))) > 0


def flatten(dark: np.ndarray, sheet: np.ndarray) -> np.ndarray:
    """Darkness 0..1 of each pixel against the paper under it: 1 - dark / paper level; (H, W) float32.

    `dark`: (H, W) uint8 darkest channel; `sheet`: (H, W) bool where the paper is (the table outside
    it is filled with the paper's median level first, so its dark does not leak into the estimate)."""
    import cv2
    import numpy as np

    d = dark.astype(np.float32)
    if not sheet.all():
        d = np.where(sheet, d, np.float32(np.median(d[sheet])))
    r = FLAT_CLOSE * max(dark.shape)
    level = cv2.morphologyEx(d, cv2.MORPH_CLOSE, _disc(r))
    level = cv2.GaussianBlur(level, (0, 0), r / 2)
    return np.clip(1.0 - d / np.maximum(level, 1.0), 0.0, 1.0)


def faint_ink(darkness: np.ndarray, sheet: np.ndarray) -> np.ndarray:
    """Mark the strokes of (H, W) float32 `darkness` (as `flatten` gives) on the (H, W) bool sheet by
    hysteresis relative to the paper's noise; (H, W) bool."""
    import cv2
    import numpy as np
    from skimage.filters import apply_hysteresis_threshold

    vals = darkness[sheet]
    med = float(np.median(vals))
    # The paper's noise from what a 5x5 median takes away: ruled lines and strokes barely move it.
    fine = darkness - cv2.medianBlur(np.rint(darkness * 255).astype(np.uint8), 5).astype(np.float32) / 255
    sigma = 1.4826 * float(np.median(np.abs(fine[sheet])))
    low = max(med + LOW_SIGMAS * sigma, LOW_FLOOR)
    high = max(med + HIGH_SIGMAS * sigma, HIGH_FLOOR)
    return apply_hysteresis_threshold(np.where(sheet, darkness, 0.0), low, high)
