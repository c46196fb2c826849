"""Framing of a clip: where the orthographic camera looks and how large the canvas is.

The default framing (the drawing's centre, a canvas `margin` × the drawing's side) suits a
character dancing on the spot, but a walk, a jump forward or a cartwheel leaves it: the clip is cut
at the canvas border. `fit_framing` keeps the default wherever the whole clip fits it (so those
clips render exactly as before) and otherwise, at the same pixel scale (the style nets were trained
at the drawing's scale, so the character is never shrunk):

- **fit**: one fixed look-at point and a larger canvas holding every frame (the character is seen
  moving across the frame);
- **follow**: where that canvas would exceed `max_margin` × the side, and for every orbit that
  leaves the default (a turntable is for seeing the character from all sides, so the camera circles
  the character, not the middle of its path), the look-at point follows the character's horizontal
  centre, smoothed over about a second (a tracking camera), the height fixed, and the canvas holds
  each frame around its own centre.

Everything works on each frame's extents along the view's right and up axes and the world axes
(exact: an offset from a look-at point is linear in the points, so its extremes are the extents'). World frame of tasks.blender.bpy_scene: x right, y up, z to the
front camera, pixels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

BORDER_PX = 1.0  # pixels left clear at each canvas edge


@dataclass(frozen=True)
class Framing:
    """How a clip is framed: canvas side `size` (pixels), (F, 3) look-at point per frame, `mode`
    ("fixed", "fit" or "follow") and `cut`, the frames still touching the border (follow capped)."""

    size: int
    centres: np.ndarray
    mode: str
    cut: int


def fixed_framing(count: int, side: int, size0: int) -> Framing:
    """The old framing of `count` frames: the drawing's centre, a canvas of side `size0` (pixels)."""
    import numpy as np

    return Framing(size0, np.tile([side / 2, side / 2, 0.0], (count, 1)), "fixed", 0)


def view_axes(azimuth: float, elevation: float) -> np.ndarray:
    """Return the (3, 3) rows right, up, direction (towards the camera) of a view; degrees (the
    camera tasks.blender.bpy_render.place_camera sets up; a test holds the two together)."""
    import numpy as np

    a, e = math.radians(azimuth), math.radians(elevation)
    d = np.array([math.sin(a) * math.cos(e), math.sin(e), math.cos(a) * math.cos(e)])
    right = np.cross([0.0, 1.0, 0.0], d)
    right /= np.linalg.norm(right)
    return np.stack([right, np.cross(d, right), d])


def extents(verts: np.ndarray, axes: np.ndarray) -> np.ndarray:
    """Return the (2, 5) min (row 0) and max (row 1) of (V, 3) points along a (3, 3) view's right and
    up (columns 0-1) and along world x, y, z (columns 2-4)."""
    import numpy as np

    v = np.asarray(verts, np.float64)
    q = np.concatenate([v @ axes[:2].T, v], 1)
    return np.stack([q.min(0), q.max(0)])


def half_extents(ext: np.ndarray, axes: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """Return (F,) the largest |screen offset| of frame i's points from centres[i], given (F, 2, 5)
    extents, (F, 3, 3) view axes and (F, 3) look-at points (pixels)."""
    import numpy as np

    c = np.einsum("fkd,fd->fk", axes[:, :2], centres)
    return np.maximum(np.abs(ext[:, 1, :2] - c), np.abs(ext[:, 0, :2] - c)).max(1)


def _even16(x: float) -> int:
    return int(16 * math.ceil(x / 16))


def _smooth(x: np.ndarray, window: int) -> np.ndarray:
    """Moving average of (F, K) rows over 2·(window // 2) + 1 frames, ends padded with their values."""
    import numpy as np

    k = window // 2
    if k < 1:
        return x
    p = np.pad(x, ((k, k), (0, 0)), mode="edge")
    ker = np.full(2 * k + 1, 1.0 / (2 * k + 1))
    return np.stack([np.convolve(p[:, j], ker, "valid") for j in range(x.shape[1])], 1)


def fit_framing(ext: np.ndarray, axes: np.ndarray, side: int, size0: int, max_margin: float, pad: float,
                window: int) -> Framing:
    """Frame F frames given their (F, 2, 5) `extents` seen through (F, 3, 3) view axes.

    `size0` is the default canvas (pixels), `max_margin` the largest canvas over `side`, `pad` the
    room kept around the character (pixels), `window` the follow camera's smoothing (frames)."""
    import numpy as np

    n = len(ext)
    fixed = fixed_framing(n, side, size0)
    home = fixed.centres
    if (half_extents(ext, axes, home) <= size0 / 2 - BORDER_PX).all():
        return fixed
    box_lo, box_hi = ext[:, 0, 2:], ext[:, 1, 2:]
    cap = max(size0, _even16(max_margin * side))
    centres = home.copy()
    if np.abs(axes - axes[0]).max() <= 1e-9:  # one view: try one look-at point, the clip's screen middle
        mid = (ext[:, 0, :2].min(0) + ext[:, 1, :2].max(0)) / 2
        centres[:] = home[0] + (mid - axes[0, :2] @ home[0]) @ axes[0, :2]
        need = 2 * (half_extents(ext, axes, centres).max() + pad + BORDER_PX)
        if need <= cap:
            return Framing(max(size0, _even16(need)), centres, "fit", 0)
    follow = centres.copy()  # the height stays the fixed view's (or the drawing's)
    follow[:, [0, 2]] = _smooth(((box_lo + box_hi) / 2)[:, [0, 2]], window)
    half = half_extents(ext, axes, follow)
    size = min(cap, max(size0, _even16(2 * (half.max() + pad + BORDER_PX))))
    return Framing(size, follow, "follow", int((half > size / 2 - BORDER_PX).sum()))


def framing_shift(index: dict, side: int, size0: int) -> np.ndarray:
    """Return the (F, 2) pixel (column, row) shift of each frame of a front-view render (frames.json
    `index`) from the fixed framing: the drawing's centre, a canvas of side `size0`, pixels."""
    import numpy as np

    n, size = int(index["count"]), int(index["size"])
    cam = index.get("camera") or {}
    c = np.asarray(cam["centres"], np.float64)[:, :2] if "centres" in cam else np.full((n, 2), side / 2)
    grow = (size - size0) / 2
    return np.stack([side / 2 - c[:, 0] + grow, c[:, 1] - side / 2 + grow], axis=1)
