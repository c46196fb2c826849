"""Render smooth-blended SDF primitives orthographically along -z; texture them; mesh them.

Front frame (shared by depth.npy, the joints' 3D coordinates and mesh.ply): x right, y up, z towards
the camera, origin at the image centre, unit = the image side (resolution pixels). A point (x, y, z)
lands on pixel column (x + 0.5)·R - 0.5, row (0.5 - y)·R - 0.5; depth = 1 - z (camera plane z = 1).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from tasks.synth.biped_model import Prim


@dataclass
class Fit:
    """World window of a view: centre (cx, cy, cz) and side, world units; maps world to the front frame."""

    cx: float
    cy: float
    cz: float
    side: float

    def to_frame(self, p: np.ndarray) -> np.ndarray:
        """Map (N, 3) world points to frame units (image sides, origin at the image centre)."""
        import numpy as np

        return (np.asarray(p, np.float64) - [self.cx, self.cy, self.cz]) / self.side

    def to_pixels(self, p: np.ndarray, resolution: int) -> np.ndarray:
        """Map (N, 3) world points to (N, 2) pixel x, y (pixel centres at integers)."""
        f = self.to_frame(p)
        return f[:, :2] * [resolution, -resolution] + resolution / 2 - 0.5


@dataclass
class View:
    """A rendered view: (H, W) depth float32 (+inf off), (H, W, 3) normal float32, (H, W) part uint8
    (0 = background), (H, W, 3) albedo uint8 on white, (H, W) silhouette and interior-line bools."""

    depth: np.ndarray
    normal: np.ndarray
    part: np.ndarray
    albedo: np.ndarray
    silhouette: np.ndarray
    interior: np.ndarray
    fit: Fit


def _smin(np, a, b, k: float):
    """Polynomial smooth minimum with blend radius k (k = 0: plain min); (N,) arrays."""
    if k <= 0:
        return np.minimum(a, b)
    h = np.maximum(k - np.abs(a - b), 0.0) / k
    return np.minimum(a, b) - h * h * (k * 0.25)


def _sd(np, p: Prim, x: np.ndarray) -> np.ndarray:
    """Signed distance from (N, 3) float32 points to one primitive; returns (N,) float32."""
    if p.kind == "ellipsoid":
        q = (x - p.c) @ p.rot
        r = p.size
        k0 = np.sqrt(((q / r) ** 2).sum(1))
        k1 = np.sqrt(((q / (r * r)) ** 2).sum(1)) + 1e-9
        return k0 * (k0 - 1.0) / k1
    if p.kind == "box":
        q = np.abs((x - p.c) @ p.rot) - (p.size - p.rnd)
        return np.sqrt((np.maximum(q, 0.0) ** 2).sum(1)) + np.minimum(q.max(1), 0.0) - p.rnd
    a, b = p.a, p.b
    if p.kind == "cone":
        return _round_cone(np, x, a, b, p.r1, p.r2)
    ax = (b - a) / (np.linalg.norm(b - a) + 1e-12)
    return _capped_cone(np, x, a + ax * p.rnd, b - ax * p.rnd, p.r1 - p.rnd, p.r2 - p.rnd) - p.rnd


def _round_cone(np, x, a, b, r1, r2):
    """Exact distance to the round cone from a (radius r1) to b (radius r2), after Quilez."""
    ba = b - a
    l2 = float(ba @ ba)
    rr = r1 - r2
    a2 = l2 - rr * rr
    if a2 <= 1e-12:  # one end sphere swallows the other: the cone is just that sphere
        return np.sqrt(((x - (a if r1 >= r2 else b)) ** 2).sum(1)) - max(r1, r2)
    il2 = 1.0 / l2
    pa = x - a
    y = pa @ ba
    z = y - l2
    x2 = ((pa * l2 - y[:, None] * ba) ** 2).sum(1)
    y2, z2 = y * y * l2, z * z * l2
    k = np.sign(rr) * rr * rr * x2
    d_mid = (np.sqrt(x2 * a2 * il2) + y * rr) * il2 - r1
    d_b = np.sqrt(x2 + z2) * il2 - r2
    d_a = np.sqrt(x2 + y2) * il2 - r1
    return np.where(np.sign(z) * a2 * z2 > k, d_b, np.where(np.sign(y) * a2 * y2 < k, d_a, d_mid))


def _capped_cone(np, x, a, b, ra, rb):
    """Exact distance to the flat-capped cone from a (radius ra) to b (radius rb), after Quilez."""
    ba = b - a
    baba = float(ba @ ba)
    rba = rb - ra
    pa = x - a
    papa = (pa * pa).sum(1)
    paba = (pa @ ba) / baba
    xr = np.sqrt(np.maximum(papa - paba * paba * baba, 0.0))
    cax = np.maximum(0.0, xr - np.where(paba < 0.5, ra, rb))
    cay = np.abs(paba - 0.5) - 0.5
    f = np.clip((rba * (xr - ra) + paba * baba) / (rba * rba + baba), 0.0, 1.0)
    cbx = xr - ra - f * rba
    cby = paba - f
    s = np.where((cbx < 0) & (cay < 0), -1.0, 1.0)
    return s * np.sqrt(np.minimum(cax * cax + cay * cay * baba, cbx * cbx + cby * cby * baba))


def _aabb(np, p: Prim) -> np.ndarray:
    """(2, 3) conservative world bounding box of one primitive, grown by its blend reach."""
    if p.kind in ("ellipsoid", "box"):
        e = np.abs(p.rot) @ p.size
        lo, hi = p.c - e, p.c + e
    else:
        r = max(p.r1, p.r2)
        lo, hi = np.minimum(p.a - p.r1, p.b - p.r2), np.maximum(p.a + p.r1, p.b + p.r2)
        if p.kind == "capcone":
            lo, hi = np.minimum(p.a, p.b) - r, np.maximum(p.a, p.b) + r
    g = p.blend * 0.25 + 1e-4
    return np.stack([lo - g, hi + g]).astype(np.float32)


def compile_prims(prims: list[Prim]) -> tuple[list[Prim], np.ndarray]:
    """Cast primitive geometry to float32 and return it with the (P, 2, 3) bounding boxes."""
    import numpy as np

    for p in prims:
        for f in ("c", "rot", "size", "a", "b"):
            setattr(p, f, np.asarray(getattr(p, f), np.float32))
    return prims, np.stack([_aabb(np, p) for p in prims])


def sdf(prims: list[Prim], x: np.ndarray, cover: np.ndarray | None, cap: float,
        nearest: bool = False) -> tuple[np.ndarray, np.ndarray | None]:
    """Blended distance at (N, 3) float32 points, evaluating prim j only where (N, P) `cover` is set.

    Returns (N,) distances capped at `cap` (a lower bound of every skipped primitive's distance) and,
    if `nearest`, the (N,) index of the primitive closest to each point.
    """
    import numpy as np

    n = len(x)
    d = np.full(n, cap, np.float32)
    best = np.full(n, np.inf, np.float32) if nearest else None
    arg = np.zeros(n, np.int32) if nearest else None
    for j, p in enumerate(prims):
        idx = np.flatnonzero(cover[:, j]) if cover is not None else slice(None)
        if cover is not None and len(idx) == 0:
            continue
        dj = _sd(np, p, x[idx]).astype(np.float32)
        d[idx] = _smin(np, d[idx], dj, p.blend)
        if nearest:
            closer = dj < best[idx]
            best[idx] = np.where(closer, dj, best[idx])
            arg[idx] = np.where(closer, j, arg[idx])
    return d, arg


def trace(prims: list[Prim], boxes: np.ndarray, fit: Fit, res: int, max_steps: int = 96):
    """Sphere-trace res x res orthographic rays along -z over `fit`'s window.

    Returns (res*res, 3) float32 hit points (world), (res*res,) bool hits and the (res*res, P) cover.
    """
    import numpy as np

    px = fit.side / res
    t = ((np.arange(res, dtype=np.float32) + 0.5) / res - 0.5) * fit.side
    xs, ys = np.meshgrid(fit.cx + t, fit.cy - t)
    xs, ys = xs.ravel(), ys.ravel()
    margin = 3 * px + 0.02 * fit.side + float(max(p.blend for p in prims))
    cap = np.float32(margin - max(p.blend for p in prims) * 0.25)
    lo, hi = boxes[:, 0] - margin, boxes[:, 1] + margin
    cover = ((xs[:, None] >= lo[None, :, 0]) & (xs[:, None] <= hi[None, :, 0])
             & (ys[:, None] >= lo[None, :, 1]) & (ys[:, None] <= hi[None, :, 1]))
    anyc = cover.any(1)
    zs = np.where(cover, hi[None, :, 2], -np.inf).max(1)
    zend = np.where(cover, lo[None, :, 2], np.inf).min(1)
    eps = np.float32(0.2 * px)
    act = np.flatnonzero(anyc)
    z = zs[act].astype(np.float32)
    hit = np.zeros(res * res, bool)
    zhit = np.full(res * res, -np.inf, np.float32)
    for _ in range(max_steps):
        if len(act) == 0:
            break
        pts = np.stack([xs[act], ys[act], z], 1).astype(np.float32)
        d, _ = sdf(prims, pts, cover[act], cap)
        done = d < eps
        hit[act[done]] = True
        zhit[act[done]] = z[done] - d[done]
        z = z - 0.9 * d
        keep = ~done & (z > zend[act])
        act, z = act[keep], z[keep]
    pts = np.stack([xs, ys, zhit], 1).astype(np.float32)
    return pts, hit, cover


def fit_view(prims: list[Prim], boxes: np.ndarray, margin: float, probe: int = 160) -> Fit:
    """Window the character like the prepare stage: silhouette box + `margin` × its longer side, centred."""
    import numpy as np

    lo, hi = boxes[:, 0].min(0), boxes[:, 1].max(0)
    c = (lo + hi) / 2
    rough = Fit(float(c[0]), float(c[1]), float(c[2]), float((hi - lo)[:2].max() * 1.05))
    _, hit, _ = trace(prims, boxes, rough, probe, max_steps=64)
    m = hit.reshape(probe, probe)
    rows, cols = np.flatnonzero(m.any(1)), np.flatnonzero(m.any(0))
    px = rough.side / probe
    x0 = rough.cx - rough.side / 2 + cols[0] * px
    x1 = rough.cx - rough.side / 2 + (cols[-1] + 1) * px
    y1 = rough.cy + rough.side / 2 - rows[0] * px
    y0 = rough.cy + rough.side / 2 - (rows[-1] + 1) * px
    w, h = x1 - x0, y1 - y0
    return Fit(float((x0 + x1) / 2), float((y0 + y1) / 2), float(c[2]), float(max(w, h) * (1 + 2 * margin)))


def render(prims: list[Prim], resolution: int, margin: float = 0.05, fit: Fit | None = None) -> View:
    """Render primitives front-on at resolution² pixels, fitted with `margin` unless `fit` is given."""
    import numpy as np

    from tasks.synth.biped_textures import shade

    prims, boxes = compile_prims(prims)
    fit = fit or fit_view(prims, boxes, margin)
    R = resolution
    pts, hit, cover = trace(prims, boxes, fit, R)
    idx = np.flatnonzero(hit)
    hp, cv = pts[idx], cover[idx]
    cap = np.float32(1e3)
    _, near = sdf(prims, hp, cv, cap, nearest=True)
    # Tetrahedral gradient: four evaluations give the normal without a bias towards any axis.
    e = np.float32(0.5 * fit.side / R)
    nrm = np.zeros_like(hp)
    for kx in ((1, -1, -1), (-1, -1, 1), (-1, 1, -1), (1, 1, 1)):
        kv = np.array(kx, np.float32)
        d, _ = sdf(prims, hp + e * kv, cv, cap)
        nrm += kv * d[:, None]
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True) + 1e-12
    rgb, line = shade(prims, hp, near)
    n = R * R
    depth = np.full(n, np.inf, np.float32)
    depth[idx] = 1.0 - (hp[:, 2] - fit.cz) / fit.side
    normal = np.zeros((n, 3), np.float32)
    normal[idx] = nrm
    part = np.zeros(n, np.uint8)
    part[idx] = np.array([p.part for p in prims], np.uint8)[near]
    albedo = np.full((n, 3), 255, np.uint8)
    albedo[idx] = rgb
    interior = np.zeros(n, bool)
    interior[idx] = line
    return View(depth.reshape(R, R), normal.reshape(R, R, 3), part.reshape(R, R), albedo.reshape(R, R, 3),
                hit.reshape(R, R), interior.reshape(R, R), fit)


def mesh(prims: list[Prim], fit: Fit, resolution: int = 128) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Marching-cubes mesh of the blended SDF: (V, 3) float32 front-frame vertices, (F, 3) int32 faces
    (counter-clockwise seen from outside), (V, 3) uint8 vertex colours."""
    import numpy as np
    from skimage.measure import marching_cubes

    from tasks.synth.biped_textures import shade

    prims, boxes = compile_prims(prims)
    lo, hi = boxes[:, 0].min(0), boxes[:, 1].max(0)
    h = float((hi - lo).max()) / (resolution - 3)
    lo = lo - h
    shape = tuple(int(np.ceil(v)) + 3 for v in (hi - lo) / h)
    cap = np.float32(3 * h)
    vol = np.full(shape, cap, np.float32)
    grid = [lo[i] + h * np.arange(shape[i], dtype=np.float32) for i in range(3)]
    for p, bx in zip(prims, boxes):
        # Each primitive only touches the grid block inside its box (plus the cap reach).
        s = [slice(max(int((bx[0, i] - cap - lo[i]) / h), 0), min(int((bx[1, i] + cap - lo[i]) / h) + 2, shape[i]))
             for i in range(3)]
        X, Y, Z = np.meshgrid(grid[0][s[0]], grid[1][s[1]], grid[2][s[2]], indexing="ij")
        pts = np.stack([X.ravel(), Y.ravel(), Z.ravel()], 1)
        blk = vol[s[0], s[1], s[2]]
        vol[s[0], s[1], s[2]] = _smin(np, blk.ravel(), _sd(np, p, pts).astype(np.float32), p.blend).reshape(blk.shape)
    verts, faces, _, _ = marching_cubes(-vol, 0.0, spacing=(h, h, h))
    verts = (verts + lo).astype(np.float32)
    _, near = sdf(prims, verts, None, np.float32(1e3), nearest=True)
    rgb, _ = shade(prims, verts, near)
    return fit.to_frame(verts).astype(np.float32), faces.astype(np.int32), rgb


def view_meta(fit: Fit, resolution: int) -> dict[str, Any]:
    """Describe a view's window for meta.json."""
    return {"center_world": [round(fit.cx, 9), round(fit.cy, 9), round(fit.cz, 9)], "side_world": round(fit.side, 9),
            "pixels_per_world_unit": round(resolution / fit.side, 9)}
