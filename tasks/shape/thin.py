"""Thin the parts of the cut mesh that are thinner in the drawing than in depth (paper §3.2.3).

From the mask M: distance map D and Lee skeleton S; M_fix = M·(D >= θ1), S'_mov = S·(D <= θ2);
(plus, by default, a hysteresis: skeleton pixels up to θ2 + 2 joined to them, so a limb whose D
wavers about θ2 is not broken into pieces);
S_mov = IR(S'_mov) drops a disc of radius r around each end of S'_mov that is not an end of S
(where a thin part meets a thicker one, so thinning a neck does not dent the face). Vertices over
M_fix are fixed handles (displacement 0); vertices over S_mov are move handles, pulled along z to
the target half-thickness D (full thickness 2·D, at least one pixel) about the local mid-plane.
The displacement field is bi-harmonic (uniform Laplacian, as the authors run libigl) between the
handles, clamped so that free vertices only move towards the mid-plane (bi-harmonic fields
overshoot linearly past the last handle), then a z-only Laplacian smoothing of the free vertices
rounds the sharp edges. Only z changes, so the front silhouette (cut to M) is kept exactly.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import read_prepared, write_png

if TYPE_CHECKING:
    import numpy as np

REFERENCE_SIDE = 512  # θ1, θ2, r and handle_radius are pixels at this image side, scaled with it


class ThinParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    enabled: bool = Field(True, description="thin; False passes the mesh through (the no-thin ablation)")
    theta1: float = Field(11.0, gt=0, le=200, description="D at or above which a part is fixed, pixels")
    theta2: float = Field(6.0, gt=0, le=200, description="D at or below which a skeleton part is thinned, pixels")
    hysteresis: float = Field(
        2.0, ge=0, le=50, description="S'_mov also takes skeleton pixels with D <= θ2 + this that connect to a "
        "D <= θ2 pixel, pixels (0: the paper's rule, under which a limb whose D wavers about θ2 breaks into "
        "pieces that IR then erases; measured on synthetic fat limbs: thickness error 8.0 px at 0, 1.3 at 2)")
    ir_radius: float = Field(11.0, ge=0, le=200, description="radius of the intersection-removal disc, pixels")
    target_scale: float = Field(1.0, gt=0, le=10, description="target half-thickness over D, ratio (1: thickness 2·D)")
    handle_radius: float = Field(
        1.5, gt=0, le=20, description="a vertex within this distance of S_mov is a move handle, pixels "
        "(raised to 0.6 × the mean edge length so coarse meshes still get handles)")
    laplacian: Literal["uniform", "cotangent"] = Field(
        "uniform", description="bi-harmonic operator: uniform (authors' choice, robust to slivers) or cotangent")
    smooth_iterations: int = Field(5, ge=0, le=200, description="z-only Laplacian smoothing steps, count")
    smooth_lambda: float = Field(0.5, gt=0, le=1, description="Laplacian smoothing step size, ratio")


@dataclass(frozen=True)
class HandleMaps:
    """Pixel maps of the thinning: all (H, W); D float64 pixels, the rest bool."""

    dist: np.ndarray
    skeleton: np.ndarray
    fix: np.ndarray
    mov_raw: np.ndarray  # S'_mov
    mov: np.ndarray  # S_mov = IR(S'_mov)
    ir_centres: np.ndarray  # (K, 2) int row, col of the removed discs' centres
    ir_radius: float  # pixels


def endpoints(skel: np.ndarray) -> np.ndarray:
    """Pixels of (H, W) bool `skel` with at most one 8-neighbour in it; (H, W) bool."""
    import numpy as np
    from scipy import ndimage as ndi

    nb = ndi.convolve(skel.astype(np.uint8), np.ones((3, 3), np.uint8), mode="constant") - skel
    return skel & (nb <= 1)


def handle_maps(mask: np.ndarray, theta1: float, theta2: float, ir_radius: float, hysteresis: float = 0.0
                ) -> HandleMaps:
    """Compute D, S, M_fix, S'_mov and S_mov of an (H, W) bool mask (thresholds in pixels)."""
    import numpy as np
    from scipy import ndimage as ndi
    from skimage.morphology import skeletonize

    d = ndi.distance_transform_edt(mask)
    s = skeletonize(mask, method="lee").astype(bool)
    fix = mask & (d >= theta1)
    raw = s & (d <= theta2)
    if hysteresis > 0:
        lab, _ = ndi.label(s & (d <= theta2 + hysteresis), np.ones((3, 3)))
        keep = np.unique(lab[raw])
        raw = np.isin(lab, keep[keep > 0])
    ends = np.argwhere(endpoints(raw) & ~endpoints(s))
    mov = raw.copy()
    if len(ends) and ir_radius > 0:
        hit = np.zeros_like(mask)
        hit[ends[:, 0], ends[:, 1]] = True
        mov &= ndi.distance_transform_edt(~hit) > ir_radius
    return HandleMaps(d, s, fix, raw, mov, ends, ir_radius)


def uniform_laplacian(faces: np.ndarray, n: int):
    """Return the (n, n) sparse uniform (graph) Laplacian A - diag(degree) of a mesh."""
    import numpy as np
    import scipy.sparse as sp

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    a = sp.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    a = ((a + a.T) > 0).astype(np.float64)
    return (a - sp.diags(np.asarray(a.sum(1)).ravel())).tocsr()


def biharmonic(verts: np.ndarray, faces: np.ndarray, known: np.ndarray, values: np.ndarray,
               laplacian: str = "uniform") -> np.ndarray:
    """Bi-harmonic interpolation of (K,) `values` at (K,) int vertex indices `known` over a mesh;
    returns (N,) float64. Vertices of components without a known vertex get 0."""
    import numpy as np
    from scipy.sparse.csgraph import connected_components
    from scipy.sparse.linalg import spsolve

    n = len(verts)
    out = np.zeros(n)
    out[known] = values
    lap = uniform_laplacian(faces, n)
    # A component with no handle has a singular system; pin it at zero displacement.
    _, comp = connected_components(lap != 0, directed=False)
    has = np.zeros(comp.max() + 1, bool)
    has[comp[known]] = True
    is_known = np.zeros(n, bool)
    is_known[known] = True
    is_known |= ~has[comp]
    free = np.nonzero(~is_known)[0]
    if len(free) == 0:
        return out
    if laplacian == "cotangent":
        import igl

        kn = np.nonzero(is_known)[0]
        w = igl.harmonic(np.ascontiguousarray(verts, np.float64), np.ascontiguousarray(faces, np.int64),
                         kn.astype(np.int64), out[kn][:, None], 2)
        return np.asarray(w).ravel()
    q = (lap.T @ lap).tocsr()
    kn = np.nonzero(is_known)[0]
    qff = q[free][:, free].tocsc()
    rhs = -(q[free][:, kn] @ out[kn])
    out[free] = spsolve(qff, rhs)
    return out


def smooth_z(verts: np.ndarray, faces: np.ndarray, movable: np.ndarray, iterations: int, lam: float) -> np.ndarray:
    """Uniform Laplacian smoothing of z on (N,) bool `movable` vertices only; returns (N, 3)."""
    import numpy as np

    if iterations == 0 or not movable.any():
        return verts
    lap = uniform_laplacian(faces, len(verts))
    deg = -lap.diagonal()
    v = verts.copy()
    for _ in range(iterations):
        step = (lap @ v[:, 2]) / np.maximum(deg, 1)
        v[movable, 2] += lam * step[movable]
    return v


def thin_mesh(verts: np.ndarray, faces: np.ndarray, mask: np.ndarray, params: ThinParams
              ) -> tuple[np.ndarray, HandleMaps, np.ndarray, np.ndarray]:
    """Thin a mesh over the (R, R) bool mask; returns new (N, 3) vertices, the handle maps and the
    (N,) bool fixed and move-handle vertex sets."""
    import numpy as np
    from scipy import ndimage as ndi

    from tasks.common.mesh_io import world_to_pixel
    from tasks.common.mesh_raster import depth_maps

    side = mask.shape[0]
    k = side / REFERENCE_SIDE
    maps = handle_maps(mask, params.theta1 * k, params.theta2 * k, params.ir_radius * k, params.hysteresis * k)
    px = np.rint(world_to_pixel(verts, side)).astype(np.int64)
    col, row = np.clip(px[:, 0], 0, side - 1), np.clip(px[:, 1], 0, side - 1)
    fixed = maps.fix[row, col]
    if not maps.mov.any():  # nothing thin enough to move
        return verts.copy(), maps, fixed, np.zeros(len(verts), bool)
    edges = verts[faces] - verts[np.roll(faces, 1, axis=1)]
    radius = max(params.handle_radius * k, 0.6 * float(np.linalg.norm(edges, axis=2).mean()))
    dist, (nr, nc) = ndi.distance_transform_edt(~maps.mov, return_indices=True)
    near = (dist[row, col] <= radius) & ~fixed
    zf, zb = depth_maps(verts, faces, side)
    mid = np.nan_to_num((zf + zb) / 2)
    sr, sc = nr[row, col], nc[row, col]
    target = np.maximum(maps.dist[sr, sc] * params.target_scale, 0.5)  # thickness 2·D, at least one pixel
    m = mid[sr, sc]
    z = verts[:, 2]
    # Move only towards the mid-plane: a part already thinner than its target keeps its depth.
    new_z = np.where(z >= m, np.minimum(z, m + target), np.maximum(z, m - target))
    dz_handle = np.where(near, new_z - z, 0.0)
    if not near.any():
        return verts.copy(), maps, fixed, near
    known = np.nonzero(fixed | near)[0]
    dz = biharmonic(verts, faces, known, dz_handle[known], params.laplacian)
    # Bi-harmonic fields extrapolate linearly past the last handle (a hand beyond a thinned
    # forearm): allow only motion towards the local mid-plane, never past half a pixel from it
    # and never more than the largest handle displacement.
    vmid = mid[row, col]
    side_ = np.sign(z - vmid)
    room = np.maximum(np.abs(z - vmid) - 0.5, 0.0)
    towards = np.clip(-side_ * dz, 0.0, np.minimum(room, np.abs(dz_handle).max()))
    dz = np.where(fixed | near, dz, -side_ * towards)
    out = verts.copy()
    out[:, 2] += dz
    out = smooth_z(out, faces, ~fixed, params.smooth_iterations, params.smooth_lambda)
    return out, maps, fixed, near


def handles_image(maps: HandleMaps, mask: np.ndarray) -> np.ndarray:
    """Draw the mask (grey), M_fix (blue), S'_mov removed by IR (orange), S_mov (red) and the IR
    discs (green circles); (H, W, 3) uint8."""
    import cv2
    import numpy as np

    img = np.full(mask.shape + (3,), 255, np.uint8)
    img[mask] = (215, 215, 215)
    img[maps.fix] = (140, 175, 235)
    grow = np.ones((3, 3), np.uint8)
    img[cv2.dilate((maps.mov_raw & ~maps.mov).astype(np.uint8), grow) > 0] = (255, 150, 30)
    img[cv2.dilate(maps.mov.astype(np.uint8), grow) > 0] = (220, 20, 20)
    r = max(1, int(round(maps.ir_radius)))
    for y, x in maps.ir_centres:
        cv2.circle(img, (int(x), int(y)), r, (0, 160, 0), 1)
    return img


@task(params=ThinParams, inputs=("prepared", "mesh"), outputs=("mesh.ply", "handles.png", "preview.png"),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless", "libigl"))
def thin(ctx: TaskContext, params: ThinParams, prepared: Path, mesh: Path) -> None:
    """Write the thinned mesh.ply, the handle map and a front/side preview into ctx.out."""
    from tasks.common.mesh_io import read_ply, write_ply
    from tasks.shape.cut import preview

    _, mask = read_prepared(prepared)
    verts, faces, _ = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    if params.enabled:
        verts, maps, _, _ = thin_mesh(verts, faces, mask, params)
    else:
        k = mask.shape[0] / REFERENCE_SIDE
        maps = handle_maps(mask, params.theta1 * k, params.theta2 * k, params.ir_radius * k, params.hysteresis * k)
    write_ply(ctx.out / "mesh.ply", verts, faces)
    write_png(ctx.out / "handles.png", handles_image(maps, mask))
    write_png(ctx.out / "preview.png", preview(verts, faces, mask.shape[0]))
