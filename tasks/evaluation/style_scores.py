"""Scores of the stylisation stage: masked PSNR/SSIM against the drawing and temporal flicker.

Array-in/array-out functions used by `spinup eval style` (workflows/evaluate.py); no task of their own.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from tasks.common.scores import masked_scores

if TYPE_CHECKING:
    import numpy as np


def _rgb(path: Path) -> np.ndarray:
    from tasks.common.raster import read_rgba

    return read_rgba(path, "style score input")[0]


DARK_EDGE_LEVEL = 30  # the "F + plain dark edges" baseline's line colour, 8-bit levels


def dark_edges(color: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """The baseline F + plain dark edges: (S, S, 3) uint8 `color` with the (S, S) bool `edge` grown to
    2 px drawn in DARK_EDGE_LEVEL; returns (S, S, 3) uint8."""
    import cv2
    import numpy as np

    lines = cv2.dilate(edge.astype(np.uint8), np.ones((2, 2), np.uint8)).astype(bool)
    return np.where(lines[..., None], np.uint8(DARK_EDGE_LEVEL), color)


FALSE_INK_DIST = 3.0    # farther than this from every G_edge (a stroke's width and a pixel), pixels per 256
FALSE_INK_DROP = 40.0   # ... and this much darker than the flat render F, 8-bit luminance levels


def false_ink(img: np.ndarray, flat: np.ndarray, edge: np.ndarray, mask: np.ndarray) -> float:
    """Share of the (S, S) bool `mask` where (S, S, 3) uint8 `img` is FALSE_INK_DROP levels darker than the
    flat render `flat` though farther than FALSE_INK_DIST (scaled by S / 256) from any (S, S) bool `edge`
    pixel: dark paint where no outline can be, as a fraction of the character's area."""

    from tasks.style.outline_stroke import edge_distance, luminance

    if not mask.any():
        return 0.0
    far = mask & (edge_distance(edge) > FALSE_INK_DIST * mask.shape[0] / 256)
    dark = (luminance(flat) - luminance(img)) >= FALSE_INK_DROP
    return round(float((far & dark).sum() / mask.sum()), 5)


def rest_scores(prepared: Path, inpainted: Path, keyframe: Path, stylized: Path) -> dict[str, dict[str, float]]:
    """Score the unstylised keyframe F, F with plain dark edges, the texture stage O' and the stylised O
    against the drawing."""
    from tasks.common.frames import read_frame
    from tasks.common.raster import read_prepared

    drawing, mask = read_prepared(prepared)
    f = read_frame(keyframe, 0)
    inked = dark_edges(f.color, f.edge)
    return {"plain": masked_scores(f.color, drawing, mask),
            "dark_edges": masked_scores(inked, drawing, mask),
            "texture": masked_scores(_rgb(Path(stylized) / "frames" / "0000_texture.png"), drawing, mask),
            "stylized": masked_scores(_rgb(Path(stylized) / "frames" / "0000_stylized.png"), drawing, mask),
            "texture_vs_inpainted": masked_scores(_rgb(Path(stylized) / "frames" / "0000_texture.png"),
                                                     _rgb(Path(inpainted) / "inpainted.png"), mask)}


def surface_matches(prev, cur, side: float, tol: float = 0.5) -> tuple[np.ndarray, np.ndarray]:
    """Match the mask pixels of frame `cur` to those of frame `prev` (tasks.common.frames.Frame) that
    show the same surface point: nearest rest-pose position in 3D within `tol` pixels of a `side`-pixel
    drawing. Returns (K,) bool `ok` over cur's K mask pixels and (K,) indices into prev's."""
    import numpy as np
    from scipy.spatial import cKDTree

    from tasks.common.frames import rest_points

    a, b = rest_points(prev)[prev.mask] * side, rest_points(cur)[cur.mask] * side
    if not len(a) or not len(b):
        return np.zeros(len(b), bool), np.zeros(len(b), np.int64)
    d, j = cKDTree(a).query(b, distance_upper_bound=tol)
    ok = np.isfinite(d)
    return ok, np.where(ok, j, 0)


def flicker(frames: Path, stylized: Path, tol: float = 0.5) -> dict[str, float]:
    """Mean colour change (8-bit levels) of matched surface points between consecutive frames.

    A pixel of frame t+1 is matched to the pixel of frame t whose rest-pose surface point is nearest
    in 3D, if within `tol` pixels (G_pos alone is 2D: it would match the front with the back as the
    character turns); the same matches score the unstylised F (the render's own change)."""
    import numpy as np

    from tasks.common.frames import read_frame, read_index

    idx = read_index(frames)
    n, side = idx["count"], float(idx.get("drawing_side", idx["size"]))
    plain, styl = [], []
    prev = None
    for i in range(n):
        f = read_frame(frames, i)
        o = _rgb(Path(stylized) / "frames" / f"{i:04d}_stylized.png")
        cur = (f, f.color[f.mask].astype(np.float64), o[f.mask].astype(np.float64))
        if prev is not None:
            ok, j = surface_matches(prev[0], f, side, tol)
            if ok.any():
                plain.append(np.abs(cur[1][ok] - prev[1][j[ok]]).mean())
                styl.append(np.abs(cur[2][ok] - prev[2][j[ok]]).mean())
        prev = cur
    return {"plain": float(np.mean(plain)) if plain else float("nan"),
            "stylized": float(np.mean(styl)) if styl else float("nan"), "pairs": len(plain)}
