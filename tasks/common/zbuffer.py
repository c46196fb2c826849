"""Rasterise a triangle mesh through an orthographic camera with a z-buffer: the clips' renderer.

Screen points are (u, v, d): u = column and v = row with pixel centres at integers (the one sample
per pixel Blender's Workbench takes with anti-aliasing off), d = distance from the camera plane
(smaller = nearer). Vertex attributes are interpolated linearly (exact for an orthographic camera).
A render of char1's 150 k faces at 640² takes ~0.02 s here against ~1 s for the Workbench call with
its two view layers (docs/speed.md). The two loops below are compiled by numba on first use (numba
loads in ~0.5 s, so not at import) and cached on disk.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from tasks.common.jit import compiled

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class RawFrame:
    """One render: (S, S, 3) float32 colour in [0, 1], (S, S) bool mask, (S, S, 2) float32 pos,
    (S, S) float32 distance from the camera plane (inf on the background), (S, S) float32 rest-pose
    z of the surface point (the pos attribute's third channel; 0 on the background)."""

    color: np.ndarray
    mask: np.ndarray
    pos: np.ndarray
    distance: np.ndarray
    rest_z: np.ndarray


def _zbuffer(u, v, d, faces, size, near, far, fid, dist, b0, b1):
    """Draw every face into fid / dist / b0 / b1 (see tasks.common.zbuffer.rasterize), nearest wins."""
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        x0, y0, x1, y1, x2, y2 = u[i0], v[i0], u[i1], v[i1], u[i2], v[i2]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if area == 0.0:
            continue
        xa = max(int(math.ceil(min(x0, x1, x2))), 0)
        xb = min(int(math.floor(max(x0, x1, x2))), size - 1)
        ya = max(int(math.ceil(min(y0, y1, y2))), 0)
        yb = min(int(math.floor(max(y0, y1, y2))), size - 1)
        # Unnormalised edge functions, signed by the winding: a shared edge's value in its two faces is
        # exactly opposite, so a pixel centre near it lands in exactly one of them (no cracks).
        sgn = 1.0 if area > 0.0 else -1.0
        inv = sgn / area
        for py in range(ya, yb + 1):
            for px in range(xa, xb + 1):
                e0 = ((x1 - px) * (y2 - py) - (x2 - px) * (y1 - py)) * sgn
                e1 = ((x2 - px) * (y0 - py) - (x0 - px) * (y2 - py)) * sgn
                e2 = ((x0 - px) * (y1 - py) - (x1 - px) * (y0 - py)) * sgn
                if e0 < 0.0 or e1 < 0.0 or e2 < 0.0:
                    continue
                w0 = e0 * inv
                w1 = e1 * inv
                w2 = 1.0 - w0 - w1
                z = w0 * d[i0] + w1 * d[i1] + w2 * d[i2]
                if near <= z <= far and z < dist[py, px]:
                    dist[py, px] = z
                    fid[py, px] = f
                    b0[py, px] = w0
                    b1[py, px] = w1


def _gather(fid, b0, b1, faces, attrs, out):
    """Write the barycentric blend of the covering face's (V, K) vertex attributes into out (S, S, K)."""
    for py in range(fid.shape[0]):
        for px in range(fid.shape[1]):
            f = fid[py, px]
            if f < 0:
                continue
            w0, w1 = b0[py, px], b1[py, px]
            w2 = 1.0 - w0 - w1
            i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
            for k in range(attrs.shape[1]):
                out[py, px, k] = w0 * attrs[i0, k] + w1 * attrs[i1, k] + w2 * attrs[i2, k]


def project(verts: np.ndarray, axes: np.ndarray, centre: np.ndarray, size: int, dist: float) -> np.ndarray:
    """Project (V, 3) world points through the orthographic camera at `centre` + dist · direction
    framing `size` pixels (axes: (3, 3) rows right, up, direction); returns (V, 3) screen (u, v, d)."""
    import numpy as np

    q = np.asarray(verts, np.float64) - np.asarray(centre, np.float64)
    half = size / 2.0 - 0.5
    return np.column_stack([half + q @ axes[0], half - q @ axes[1], dist - q @ axes[2]])


def rasterize(screen: np.ndarray, faces: np.ndarray, size: int, near: float = 0.0, far: float = float("inf")
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-buffer (V, 3) screen points of (M, 3) faces into a size × size image.

    A pixel is covered when its centre lies inside or on a triangle at a distance in [near, far].
    Returns face index (S, S) int32 (-1 = empty), distance (S, S) float64 (inf = empty) and the
    barycentric weights of the face's first two corners (S, S, 2) float64."""
    import numpy as np

    zbuffer = compiled(_zbuffer)
    s = np.ascontiguousarray(screen, np.float64)
    fid = np.full((size, size), -1, np.int32)
    dist = np.full((size, size), np.inf)
    b0, b1 = np.zeros((size, size)), np.zeros((size, size))
    zbuffer(s[:, 0].copy(), s[:, 1].copy(), s[:, 2].copy(), np.ascontiguousarray(faces, np.int64), int(size),
            float(near), float(far), fid, dist, b0, b1)
    return fid, dist, np.stack([b0, b1], -1)


def interpolate(fid: np.ndarray, bary: np.ndarray, faces: np.ndarray, attrs: np.ndarray) -> np.ndarray:
    """Interpolate (V, K) vertex attributes at each covered pixel of a rasterize() result; (S, S, K) float32, 0 elsewhere."""
    import numpy as np

    gather = compiled(_gather)
    out = np.zeros(fid.shape + (attrs.shape[1],), np.float32)
    gather(fid, np.ascontiguousarray(bary[..., 0]), np.ascontiguousarray(bary[..., 1]),
           np.ascontiguousarray(faces, np.int64), np.ascontiguousarray(attrs, np.float64), out)
    return out


def render_mesh(verts: np.ndarray, faces: np.ndarray, colors: np.ndarray, rest: np.ndarray, axes: np.ndarray,
                centre: np.ndarray, size: int) -> tuple[RawFrame, float]:
    """Render (V, 3) posed world vertices of (M, 3) faces with (V, 3) colours in [0, 1] and (V, 3)
    rest-pose attributes (x / R, y / R, z / R + 1/2) through the camera tasks.blender.bpy_render.place_camera
    sets up (distance 2 · size, clipping 0.1–4 · size); return the frame and the camera distance."""
    import numpy as np

    dist = 2.0 * size
    fid, d, bary = rasterize(project(verts, axes, centre, size, dist), faces, size, 0.1 * size, 4.0 * size)
    vals = interpolate(fid, bary, faces, np.concatenate([colors, rest], 1))
    mask = fid >= 0
    return RawFrame(np.clip(vals[..., :3], 0, 1), mask, vals[..., 3:5], np.where(mask, d, np.inf).astype(np.float32),
                    vals[..., 5].copy()), dist
