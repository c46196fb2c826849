"""Measure meshes: watertight/manifold checks, front silhouette IoU, thickness maps, Chamfer distance.

All lengths are pixels of the prepared image in the world frame of tasks.common.mesh_io.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from tasks.common.mesh_raster import depth_maps

if TYPE_CHECKING:
    import numpy as np


@dataclass(frozen=True)
class Topology:
    """Closedness facts of a triangle mesh."""

    watertight: bool  # every edge has exactly two faces, traversed in opposite directions
    edge_manifold: bool
    vertex_manifold: bool
    components: int
    euler: int  # V - E + F; 2 per sphere-like component

    @property
    def ok(self) -> bool:
        return self.watertight and self.edge_manifold and self.vertex_manifold


def topology(verts: np.ndarray, faces: np.ndarray) -> Topology:
    """Check (N, 3) vertices and (M, 3) int faces for watertightness and manifoldness."""
    import numpy as np
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    faces = np.asarray(faces, np.int64)
    directed = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    und = np.sort(directed, axis=1)
    _, inv, counts = np.unique(und, axis=0, return_inverse=True, return_counts=True)
    edge_manifold = bool((counts <= 2).all())
    # Directed edges must be unique: a consistently oriented closed surface uses each once.
    uniq_dir = len(np.unique(directed, axis=0)) == len(directed)
    watertight = bool((counts == 2).all()) and uniq_dir and not (faces[:, 0] == faces[:, 1]).any()
    used = np.unique(faces)
    n = len(verts)
    adj = coo_matrix((np.ones(len(directed)), (directed[:, 0], directed[:, 1])), shape=(n, n))
    ncomp, labels = connected_components(adj, directed=False)
    ncomp -= n - len(used)  # isolated vertices are not components of the surface
    vertex_manifold = edge_manifold and _vertex_manifold(faces, n)
    euler = len(used) - len(counts) + len(faces)
    return Topology(watertight, edge_manifold, vertex_manifold, int(ncomp), int(euler))


def _vertex_manifold(faces: np.ndarray, n: int) -> bool:
    """True when the faces around every vertex form one fan (no two cones touching at a point)."""
    import igl
    import numpy as np

    ok = np.asarray(igl.is_vertex_manifold(np.ascontiguousarray(faces, np.int64)))
    return bool(ok[np.unique(faces)].all())  # igl calls unreferenced vertices non-manifold


def front_silhouette(verts: np.ndarray, faces: np.ndarray, side: int) -> np.ndarray:
    """Render the front-camera silhouette of a mesh at the prepared image's pixels; (side, side) bool."""
    from tasks.common.mesh_raster import front_screen, rasterize

    fid, _, _ = rasterize(front_screen(verts, side), faces, side, side)
    return fid >= 0


def thickness_map(verts: np.ndarray, faces: np.ndarray, side: int) -> np.ndarray:
    """Front-to-back extent of the mesh per pixel, (side, side) float64 pixels, NaN where absent."""
    zf, zb = depth_maps(verts, faces, side)
    return zf - zb


def thin_parts(mask: np.ndarray, theta2: float) -> np.ndarray:
    """Skeleton pixels of (H, W) bool `mask` whose distance to the background is <= theta2 pixels:
    the axes of the parts thinning should act on; (H, W) bool."""
    from scipy import ndimage as ndi
    from skimage.morphology import skeletonize

    d = ndi.distance_transform_edt(mask)
    return skeletonize(mask, method="lee").astype(bool) & (d <= theta2)


def thickness_error(thick: np.ndarray, reference: np.ndarray, where: np.ndarray) -> dict[str, float]:
    """Compare (H, W) thickness maps at (H, W) bool `where`: mean |error|, mean ratio, pixels counted."""
    import numpy as np

    sel = where & np.isfinite(thick) & np.isfinite(reference) & (reference > 0)
    if not sel.any():
        return {"mae": float("nan"), "ratio": float("nan"), "n": 0}
    t, r = thick[sel], reference[sel]
    return {"mae": float(np.abs(t - r).mean()), "ratio": float((t / r).mean()), "n": int(sel.sum())}


def sample_surface(verts: np.ndarray, faces: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """Draw `n` area-uniform random points on a mesh's surface; (n, 3) float64."""
    import numpy as np

    rng = np.random.default_rng(seed)
    t = verts[faces]
    area = np.linalg.norm(np.cross(t[:, 1] - t[:, 0], t[:, 2] - t[:, 0]), axis=1)
    pick = rng.choice(len(faces), n, p=area / area.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    w = np.stack([1 - s, s * (1 - r2), s * r2], 1)
    return (t[pick] * w[:, :, None]).sum(1)


def chamfer(verts_a: np.ndarray, faces_a: np.ndarray, verts_b: np.ndarray, faces_b: np.ndarray,
            n: int = 30000) -> dict[str, float]:
    """Symmetric Chamfer distance between two meshes from `n` surface samples each, pixels:
    mean of both directions' mean nearest distances, each direction, and the 95th percentile."""
    import numpy as np
    from scipy.spatial import cKDTree

    pa, pb = sample_surface(verts_a, faces_a, n, 1), sample_surface(verts_b, faces_b, n, 2)
    ab, _ = cKDTree(pb).query(pa)
    ba, _ = cKDTree(pa).query(pb)
    return {"chamfer": float((ab.mean() + ba.mean()) / 2), "a_to_b": float(ab.mean()), "b_to_a": float(ba.mean()),
            "p95": float(np.percentile(np.concatenate([ab, ba]), 95))}
