"""Project and rasterise meshes on the CPU with the orthographic front camera (world frame of tasks.common.mesh_io).

Screen coordinates are (u, v, depth): u = column, v = row, both with pixel centres at integers,
depth larger = nearer the camera.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tasks.common.mesh_io import world_to_pixel

if TYPE_CHECKING:
    import numpy as np


def rasterize(p: np.ndarray, faces: np.ndarray, width: int, height: int
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Z-buffer (N, 3) screen points (u, v, depth) of (M, 3) faces into a width x height image.

    A pixel is covered when its centre lies inside or on a triangle (shared edges never crack).
    Returns face index (H, W) int64 (-1 = empty), depth (H, W) float64 (-inf = empty) and
    barycentric weights (H, W, 3) float64."""
    import numpy as np

    p = np.asarray(p, np.float64)
    tri = p[np.asarray(faces, np.int64)]
    u, v = tri[:, :, 0], tri[:, :, 1]
    area = (u[:, 1] - u[:, 0]) * (v[:, 2] - v[:, 0]) - (u[:, 2] - u[:, 0]) * (v[:, 1] - v[:, 0])
    x0 = np.maximum(np.ceil(u.min(1) - 1e-9), 0).astype(np.int64)
    x1 = np.minimum(np.floor(u.max(1) + 1e-9), width - 1).astype(np.int64)
    y0 = np.maximum(np.ceil(v.min(1) - 1e-9), 0).astype(np.int64)
    y1 = np.minimum(np.floor(v.max(1) + 1e-9), height - 1).astype(np.int64)
    ok = (x1 >= x0) & (y1 >= y0) & (np.abs(area) > 1e-12)
    size = np.maximum(x1 - x0, y1 - y0) + 1
    # Bucket triangles by bounding-box size so each bucket tests a fixed k x k pixel block at once.
    bucket = np.where(ok, 2 ** np.ceil(np.log2(np.maximum(size, 1))).astype(np.int64), 0)
    pix_l, dep_l, fid_l, w_l = [], [], [], []
    for k in np.unique(bucket[bucket > 0]):
        ids = np.nonzero(bucket == k)[0]
        oy, ox = np.divmod(np.arange(k * k), k)
        for chunk in np.array_split(ids, max(1, len(ids) * k * k // 2_000_000)):
            X = x0[chunk, None] + ox[None]
            Y = y0[chunk, None] + oy[None]
            t = tri[chunk]
            a = area[chunk, None]
            w0 = ((t[:, 1, None, 0] - X) * (t[:, 2, None, 1] - Y) - (t[:, 2, None, 0] - X) * (t[:, 1, None, 1] - Y)) / a
            w1 = ((t[:, 2, None, 0] - X) * (t[:, 0, None, 1] - Y) - (t[:, 0, None, 0] - X) * (t[:, 2, None, 1] - Y)) / a
            w2 = 1.0 - w0 - w1
            inside = (X <= x1[chunk, None]) & (Y <= y1[chunk, None]) & (w0 >= -1e-9) & (w1 >= -1e-9) & (w2 >= -1e-9)
            r, c = np.nonzero(inside)
            ws = np.stack([w0[r, c], w1[r, c], w2[r, c]], 1)
            pix_l.append(Y[r, c] * width + X[r, c])
            dep_l.append((ws * t[r, :, 2]).sum(1))
            fid_l.append(chunk[r])
            w_l.append(ws)
    fid = np.full(height * width, -1, np.int64)
    depth = np.full(height * width, -np.inf)
    bary = np.zeros((height * width, 3))
    if pix_l:
        pix, dep, f, w = (np.concatenate(x) for x in (pix_l, dep_l, fid_l, w_l))
        order = np.lexsort((-dep, pix))  # per pixel, nearest first
        first = order[np.r_[True, pix[order][1:] != pix[order][:-1]]]
        fid[pix[first]], depth[pix[first]], bary[pix[first]] = f[first], dep[first], w[first]
    return fid.reshape(height, width), depth.reshape(height, width), bary.reshape(height, width, 3)


def front_screen(verts: np.ndarray, side: int) -> np.ndarray:
    """Project (N, 3) world vertices with the front camera; returns (N, 3) screen (u, v, depth = z)."""
    import numpy as np

    uv = world_to_pixel(verts, side)
    return np.column_stack([uv, verts[:, 2]])


def orbit_screen(verts: np.ndarray, side: int, azimuth: float, centre_x: float) -> np.ndarray:
    """Project (N, 3) vertices with the front camera orbited `azimuth` degrees about the vertical
    axis through (centre_x, *, 0) (90 = camera on the character's left, +x); (N, 3) screen points."""
    import numpy as np

    a = np.radians(azimuth)
    x, z = verts[:, 0] - centre_x, verts[:, 2]
    xr = x * np.cos(a) - z * np.sin(a)
    zr = x * np.sin(a) + z * np.cos(a)
    return front_screen(np.column_stack([xr + side / 2.0, verts[:, 1], zr]), side)


def depth_maps(verts: np.ndarray, faces: np.ndarray, side: int) -> tuple[np.ndarray, np.ndarray]:
    """Front-most and back-most z per pixel, (side, side) float64 each, NaN where the mesh is absent."""
    import numpy as np

    scr = front_screen(verts, side)
    _, zf, _ = rasterize(scr, faces, side, side)
    scr[:, 2] *= -1  # seen from behind, the nearest point is the smallest z
    _, zb, _ = rasterize(scr, faces, side, side)
    zf = np.where(np.isfinite(zf), zf, np.nan)
    zb = np.where(np.isfinite(zb), -zb, np.nan)
    return zf, zb


def vertex_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Return (N, 3) unit area-weighted vertex normals of a mesh."""
    import numpy as np

    t = verts[faces]
    fn = np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0])
    n = np.zeros_like(verts, dtype=np.float64)
    for i in range(3):
        np.add.at(n, faces[:, i], fn)
    return n / np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)


def signed_volume(verts: np.ndarray, faces: np.ndarray) -> float:
    """Enclosed volume of a closed mesh, cubic pixels; positive when faces wind counter-clockwise outward."""
    import numpy as np

    t = verts[faces]
    return float(np.einsum("ij,ij->i", t[:, 0], np.cross(t[:, 1], t[:, 2])).sum() / 6.0)


def shade(verts: np.ndarray, faces: np.ndarray, side: int, azimuth: float = 0.0, colors: np.ndarray | None = None,
          size: int | None = None, centre_x: float | None = None) -> np.ndarray:
    """Render the mesh from the orbited front camera: vertex colours (or grey) times a head-light
    Lambert term, on white; returns (size, size, 3) uint8 (size defaults to `side`)."""
    import numpy as np

    size = size or side
    cx = float(verts[:, 0].min() + verts[:, 0].max()) / 2 if centre_x is None else centre_x
    scr = orbit_screen(verts, side, azimuth, cx) * np.array([size / side, size / side, 1.0])
    fid, _, bary = rasterize(scr, faces, size, size)
    hit = fid >= 0
    t = scr[faces[fid[hit]]]
    # Screen v points down, so the face normal's depth component flips sign with the winding.
    nz = -((t[:, 1, 0] - t[:, 0, 0]) * (t[:, 2, 1] - t[:, 0, 1]) - (t[:, 2, 0] - t[:, 0, 0]) * (t[:, 1, 1] - t[:, 0, 1]))
    e = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    light = 0.35 + 0.65 * np.clip(np.abs(nz) / np.maximum(e, 1e-12), 0, 1)
    if colors is None:
        base = np.full((hit.sum(), 3), 200.0)
    else:
        base = (colors[faces[fid[hit]]].astype(np.float64) * bary[hit][:, :, None]).sum(1)
        light = 0.55 + 0.45 * light  # keep the drawing's colours readable
    img = np.full((size, size, 3), 255, np.uint8)
    img[hit] = np.clip(base * light[:, None], 0, 255).astype(np.uint8)
    return img
