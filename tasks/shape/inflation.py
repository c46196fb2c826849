"""Inflate a silhouette into an implicit solid (Teddy / Monster Mash family) and sample it on a grid.

Depth profile (the documented choice): solve the Poisson problem  laplace(h) = -1  inside the
mask M with h = 0 on the background pixels, and take the half-depth H = sqrt(2 h). For a strip of
half-width r this gives H = sqrt(r^2 - u^2): an exact circular cross-section, so a stick limb
becomes a round tube whose depth equals its width (= 2 D at its medial axis, the thinning
target). For a disc of radius R it gives H = sqrt((R^2 - rho^2) / 2): a dome 0.71 R deep, so a
round body is an oblate, not a ball-shaped, blob. Unlike height = f(distance transform), h is
smooth across the medial axis, so no ridge crease runs along the skeleton.
The solid is symmetric about z = 0 unless back_ratio != 1 (front half-depth H, back back_ratio·H):
one drawing carries no evidence of front/back asymmetry, and a shared mid-plane z = 0 is
where the rig puts its bones.

The implicit f(x, y, z) = |z| - H(x, y) (back side: -z - back_ratio·H) is negative inside, in
pixels, exact as a distance along z; outside M, H is continued as minus the distance to M so f
stays continuous and positive there.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class Grid:
    """A regular grid in the world frame (see tasks.common.mesh_io): values[i, j, k] sits at
    origin + (i, j, k) * spacing, i.e. x grows with i, y with j, z with k; all in pixels."""

    values: np.ndarray  # (nx, ny, nz) float32, negative inside the solid
    origin: tuple[float, float, float]
    spacing: float
    side: int  # side of the prepared image, pixels

    def axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return the (nx,), (ny,), (nz,) world coordinates of the grid lines."""
        import numpy as np

        return tuple(self.origin[a] + np.arange(self.values.shape[a]) * self.spacing for a in range(3))

    def save(self, path, backend: str, band: float = 4.0) -> None:
        """Write the grid as sdf.npz: f (clipped to ±band cells: only its zero level is used, and the
        flat clipped region compresses ~8x better), origin, spacing, side, backend."""
        import numpy as np

        from tasks.common.npz import write_npz

        lim = band * self.spacing
        write_npz(path, f=np.clip(self.values, -lim, lim).astype(np.float32), origin=np.asarray(self.origin, np.float64),
                  spacing=np.float64(self.spacing), side=np.int64(self.side), backend=np.str_(backend))


def load_grid(path) -> Grid:
    """Read an sdf.npz written by `Grid.save` (or by any backend that follows its layout)."""
    import numpy as np

    try:
        with np.load(path) as z:
            f, origin, spacing, side = z["f"], z["origin"], float(z["spacing"]), int(z["side"])
    except (OSError, KeyError, ValueError) as e:
        raise InputError(f"shape: cannot read {path} as an sdf.npz ({e}); expected arrays f, origin, spacing, side") from e
    if f.ndim != 3 or min(f.shape) < 2 or spacing <= 0 or origin.shape != (3,):
        raise InputError(f"shape: {path} holds a {f.shape} grid with spacing {spacing}; expected a 3D grid")
    return Grid(f.astype(np.float32), tuple(float(o) for o in origin), spacing, side)


def signed_distance_2d(mask: np.ndarray) -> np.ndarray:
    """Signed distance (H, W) float32 to the boundary of (H, W) bool `mask`, pixels, negative inside;
    the zero level runs along pixel edges (the centre of a boundary pixel sits at -0.5). Outside
    the image counts as background, as in `poisson_height`."""
    import numpy as np
    from scipy import ndimage as ndi

    m = np.pad(mask, 1)
    inside = ndi.distance_transform_edt(m) - 0.5
    outside = ndi.distance_transform_edt(~m) - 0.5
    return np.where(m, -inside, outside)[1:-1, 1:-1].astype(np.float32)


def poisson_height(mask: np.ndarray) -> np.ndarray:
    """Solve laplace(h) = -1 on the (H, W) bool mask's pixels, h = 0 on the background; (H, W) float64."""
    import numpy as np
    import scipy.sparse as sp
    from scipy.sparse.linalg import spsolve

    h, w = mask.shape
    m = np.pad(mask, 1)  # the image border counts as background
    idx = -np.ones(m.shape, np.int64)
    n = int(m.sum())
    idx[m] = np.arange(n)
    rows, cols = [np.arange(n)], [np.arange(n)]
    vals = [np.full(n, 4.0)]
    ys, xs = np.nonzero(m)
    for dy, dx in ((0, 1), (0, -1), (1, 0), (-1, 0)):
        nb = idx[ys + dy, xs + dx]
        ok = nb >= 0
        rows.append(idx[ys, xs][ok])
        cols.append(nb[ok])
        vals.append(np.full(ok.sum(), -1.0))
    a = sp.csc_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    sol = spsolve(a, np.ones(n))
    out = np.zeros(m.shape)
    out[m] = sol
    return out[1:-1, 1:-1]


def half_depth(mask: np.ndarray, depth_scale: float = 1.0, min_half_depth: float = 0.0) -> np.ndarray:
    """Front half-depth H (H, W) float64 in pixels: depth_scale·sqrt(2h), floored at `min_half_depth`
    inside the mask (a floor > 0 makes the deliberately fat profile); 0 outside."""
    import numpy as np

    hd = depth_scale * np.sqrt(2.0 * np.maximum(poisson_height(mask), 0.0))
    return np.where(mask, np.maximum(hd, min_half_depth), 0.0)


def inflate_grid(mask: np.ndarray, resolution: int, depth_scale: float = 1.0, min_half_depth: float = 0.0,
                 back_ratio: float = 1.0, pad: int = 2) -> Grid:
    """Sample f = |z| - H of the inflated (H, W) bool mask on a grid of `resolution` cells across
    the image side (spacing = side / resolution pixels), padded by `pad` cells all round."""
    import numpy as np
    from scipy import ndimage as ndi

    side = mask.shape[0]
    if mask.shape[0] != mask.shape[1]:
        raise InputError(f"mask: {mask.shape[1]}x{mask.shape[0]} is not square; expected a prepared drawing")
    hd = half_depth(mask, depth_scale, min_half_depth)
    dist_out = ndi.distance_transform_edt(~mask)
    ext = np.where(mask, hd, -(dist_out - 0.5))  # continue H outside as minus the distance to M
    s = side / resolution
    xs = grid_lines(side, resolution, pad)
    cols, rows = xs - 0.5, side - xs - 0.5  # world x -> column, world y -> row (grid y = x lines)
    cc, rr = np.meshgrid(cols, rows, indexing="ij")  # (nx, ny): i along x, j along y
    hxy = ndi.map_coordinates(ext, [rr.ravel(), cc.ravel()], order=1, mode="nearest").reshape(cc.shape)
    top, bottom = float(hd.max()), float(hd.max() * back_ratio)
    # Offset the z lines by half a cell so no sample lands exactly on z = 0 (f would tie there).
    k0, k1 = int(np.floor(-bottom / s)) - pad, int(np.ceil(top / s)) + pad
    zs = (np.arange(k0, k1 + 1) + 0.5) * s
    h32, z32 = hxy.astype(np.float32)[:, :, None], zs.astype(np.float32)
    f = np.empty(hxy.shape + zs.shape, np.float32)  # filled in two halves: one array of peak memory
    up = zs >= 0
    f[:, :, up] = z32[up] - h32
    f[:, :, ~up] = -z32[~up] - np.float32(back_ratio) * h32
    return Grid(f, (float(xs[0]), float(xs[0]), float(zs[0])), s, side)


def grid_lines(side: int, resolution: int, pad: int) -> np.ndarray:
    """World x (= y) of the grid lines across the image, (resolution + 2·pad,) float64, pixels.

    They start at the centre of pixel 0, so at spacing 1 (or 2, 4) they sit on pixel centres and
    the sign of f there is the mask itself: the surface crosses between inside and outside pixel
    centres, which is where the silhouette test looks (measured: IoU 1.000 at 512 cells; 0.976-0.997
    at 256 cells with lines on pixel edges, vs 0.99x aligned)."""
    import numpy as np

    return 0.5 + np.arange(-pad, resolution + pad) * (side / resolution)


def sample_grid_2d(img: np.ndarray, grid: Grid) -> np.ndarray:
    """Sample an (R, R) image (pixel grid of the prepared drawing) bilinearly at the grid's (x, y)
    lines; returns (nx, ny) float64."""
    import numpy as np
    from scipy import ndimage as ndi

    gx, gy, _ = grid.axes()
    cc, rr = np.meshgrid(gx - 0.5, grid.side - gy - 0.5, indexing="ij")
    return ndi.map_coordinates(img.astype(np.float64), [rr.ravel(), cc.ravel()], order=1,
                               mode="nearest").reshape(cc.shape)
