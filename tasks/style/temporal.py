"""Temporal stabilisation of stylised frames: blend each frame with the previous one along the surface.

The U-Nets see each frame alone, so texture strokes shimmer as the character moves. A pixel of frame
t is matched to the pixel of frame t-1 showing the same surface point (nearest rest-pose position in
3D, within `tol` pixels: G_pos alone is 2D and would match the front with the back) and takes
`weight` of that pixel's stabilised colour: an exponential moving average that follows the surface,
not the screen. Strokes near G_edge depend on the view (silhouette and occlusion contours slide over
the surface as it turns), so within `edge_band` pixels of an edge the network's own output is kept,
and only pixels twice that far from the previous frame's edges lend (a stroke overhangs its edge: an
arm's outline lies over the chest, and once the arm moves, the chest must not keep it). A pixel
lends only if its view saw the surface about as finely as the current one (its footprint, the
rest-pose area under one pixel, is at most `FOOTPRINT_RATIO` times the borrower's): a surface seen
at a grazing angle has gaps between its pixels, and borrowing across them would print dotted trails
of old strokes. For the same reason a borrowing pixel's share is scaled by how many of its 5x5
neighbours also found a match: scattered matches blend faintly, whole regions fully.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tasks.common.jit import compiled

if TYPE_CHECKING:
    import numpy as np


FOOTPRINT_RATIO = 1.5
BOX_PAD = 4  # pixels kept around the mask: more than the 5x5 blur and the gradient reach


@dataclass
class SurfaceMemory:
    """What the next frame blends with: rest-pose positions (K, 3) in pixels of the mask pixels that may
    lend their colour, their colours (K, 3) float32 and footprints (K,) in rest-pose pixels squared."""

    pos: np.ndarray
    color: np.ndarray
    footprint: np.ndarray


def footprints(points: np.ndarray, where: np.ndarray) -> np.ndarray:
    """Return the (K,) rest-pose area one pixel covers, pixels squared, at the K true pixels of (R, R)
    `where`, of (R, R, 3) `points`."""
    import numpy as np

    gy, gx = np.gradient(points, axis=(0, 1))
    return np.linalg.norm(np.cross(gx[where], gy[where]), axis=-1)


def edge_distance(edge: np.ndarray) -> np.ndarray:
    """Return the (R, R) float32 distance of each pixel to the nearest true pixel of `edge`, pixels."""
    import cv2
    import numpy as np

    return cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 3)


def lendable(mask: np.ndarray, edge: np.ndarray, band: int) -> np.ndarray:
    """Return the (R, R) bool pixels of `mask` farther than `band` pixels from every `edge` pixel."""
    return mask.copy() if band <= 0 else mask & (edge_distance(edge) > band)


def stabilise(o: np.ndarray, points: np.ndarray, mask: np.ndarray, edge: np.ndarray,
              memory: SurfaceMemory | None, weight: float, tol: float = 1.0,
              edge_band: int = 3) -> tuple[np.ndarray, SurfaceMemory]:
    """Blend stylised frame `o` (R, R, 3) uint8 with `memory` where surface points match.

    `points` (R, R, 3) rest-pose surface positions in pixels (tasks.common.frames.rest_points times the
    drawing's side), `mask`/`edge` (R, R) bool. Returns the stabilised (R, R, 3) uint8 frame and the
    memory for the next frame."""
    import numpy as np

    rows, cols = np.flatnonzero((mask | edge).any(1)), np.flatnonzero((mask | edge).any(0))
    if not len(rows):
        return o.copy(), SurfaceMemory(np.zeros((0, 3)), np.zeros((0, 3), np.float32), np.zeros(0))
    # Everything below is local (5x5 at most) and every edge lies inside the box: the same result, fewer pixels.
    y0, x0 = max(rows[0] - BOX_PAD, 0), max(cols[0] - BOX_PAD, 0)
    box = slice(y0, rows[-1] + 1 + BOX_PAD), slice(x0, cols[-1] + 1 + BOX_PAD)
    sub, nxt = _stabilise(o[box], points[box], mask[box], edge[box], memory, weight, tol, edge_band)
    out = o.copy()
    out[box] = sub
    return out, nxt


def _stabilise(o: np.ndarray, points: np.ndarray, mask: np.ndarray, edge: np.ndarray,
               memory: SurfaceMemory | None, weight: float, tol: float, edge_band: int
               ) -> tuple[np.ndarray, SurfaceMemory]:
    """stabilise() on a box holding every mask and edge pixel."""
    import cv2
    import numpy as np

    free = edge_distance(edge) if edge_band > 0 else np.full(mask.shape, np.inf, np.float32)
    here = mask & (free > edge_band)
    pts, fp = points[here], footprints(points, here)
    out = o.astype(np.float32)
    vals = out[here]
    if memory is not None and weight > 0 and len(memory.pos) and len(pts):
        j = nearest_within(memory.pos, pts, tol)
        ok = j >= 0
        ok[ok] = memory.footprint[j[ok]] <= FOOTPRINT_RATIO * np.maximum(fp[ok], 1e-6)
        found = np.zeros(mask.shape, np.float32)
        found[here] = ok
        share = (weight * cv2.blur(found, (5, 5)))[here][ok, None]
        vals[ok] = (1.0 - share) * vals[ok] + share * memory.color[j[ok]]
        out[here] = vals
    lend = free[here] > 2 * edge_band
    nxt = SurfaceMemory(pts[lend], vals[lend], fp[lend])
    return np.clip(np.rint(out), 0, 255).astype(np.uint8), nxt


def nearest_within(points: np.ndarray, queries: np.ndarray, tol: float) -> np.ndarray:
    """Index into (K, 3) `points` of the nearest one to each of (Q, 3) `queries` closer than `tol`, else -1;
    (Q,) int64. Equal distances go to the lower index.

    A grid of `tol`-sized cells over x, y (every point closer than `tol` lies in the query's cell or one of
    its 8 neighbours), points sorted by cell: one pass over each query's 3x3 cells, 2.2-2.4x faster than
    building and querying scipy's cKDTree over the ~100 k surface points of a 640² frame."""
    import numpy as np

    points = np.ascontiguousarray(points, np.float64)
    queries = np.ascontiguousarray(queries, np.float64)
    out = np.full(len(queries), -1, np.int64)
    if not len(points) or not len(queries):
        return out
    lo = points[:, :2].min(0)
    cells = np.floor((points[:, :2] - lo) / tol).astype(np.int64)
    nx, ny = int(cells[:, 0].max()) + 1, int(cells[:, 1].max()) + 1
    key = cells[:, 1] * nx + cells[:, 0]
    order = np.argsort(key, kind="stable")
    start = np.searchsorted(key[order], np.arange(nx * ny + 1))
    compiled(_nearest)(points[order], queries, float(tol), lo[0], lo[1], nx, ny, order, start, out)
    return out


def _nearest(points, queries, tol, x0, y0, nx, ny, order, start, out):
    """Fill out[q] with the index of the nearest point within `tol` of query q (see nearest_within);
    `points` sorted by cell, `order` their indices."""
    tol2 = tol * tol
    for q in range(queries.shape[0]):
        qx, qy, qz = queries[q, 0], queries[q, 1], queries[q, 2]
        cx, cy = int(math.floor((qx - x0) / tol)), int(math.floor((qy - y0) / tol))
        best, arg = tol2, -1
        for gy in range(max(cy - 1, 0), min(cy + 2, ny)):
            for gx in range(max(cx - 1, 0), min(cx + 2, nx)):
                c = gy * nx + gx
                for k in range(start[c], start[c + 1]):
                    d = (points[k, 0] - qx) ** 2 + (points[k, 1] - qy) ** 2 + (points[k, 2] - qz) ** 2
                    if d < best or (d == best and arg >= 0 and order[k] < arg):
                        best, arg = d, order[k]
        out[q] = arg
