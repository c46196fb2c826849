"""Triangulate a character mask for 2D deformation: the outline polygon (holes kept), an interior
lattice and the handle points, Delaunay-triangulated and cut back to the polygon.

scipy's Delaunay is not constrained, so triangles are kept only when their centroid and edge
midpoints lie inside the polygon; with the outline sampled densely (steps shorter than the
lattice spacing) this keeps every outline edge and drops the triangles that bridge a concavity
(between the legs, between an arm and the body).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np

MIN_AREA_PX = 64  # a region smaller than this many pixels is not a character to animate


@dataclass(frozen=True)
class MaskMesh:
    """A 2D triangle mesh of a mask: (N, 2) float64 vertices (column, row; pixel centres at integers),
    (M, 3) int64 faces, counter-clockwise on screen, and (K,) int64 vertex index of each handle."""

    verts: np.ndarray
    faces: np.ndarray
    handles: np.ndarray


def _polygons(mask: np.ndarray, simplify: float, step: float) -> list[np.ndarray]:
    """Outer outline then holes of the (H, W) bool mask's largest region, simplified by `simplify` px and
    resampled so no edge is longer than `step` px; each (P, 2) float64 column, row."""
    import cv2
    import numpy as np

    n, labels, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=4)
    if n < 2 or stats[1:, cv2.CC_STAT_AREA].max() < MIN_AREA_PX:
        raise InputError(f"arap_2d: the mask has no region of at least {MIN_AREA_PX} pixels "
                         f"(largest {int(stats[1:, cv2.CC_STAT_AREA].max()) if n > 1 else 0}); expected a character mask")
    region = (labels == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))).astype(np.uint8)
    contours, _ = cv2.findContours(region, cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    if max(cv2.contourArea(c) for c in contours) < 1.0:
        raise InputError("arap_2d: the mask's outline is degenerate (a line or a point); expected a region")
    # Trace the ring just outside the region: the outline then runs through the centres of the pixels
    # around the mask, so every mask pixel (the drawing's outline strokes are there) is covered.
    region = cv2.dilate(region, np.ones((3, 3), np.uint8))
    contours, hierarchy = cv2.findContours(region, cv2.RETR_CCOMP, cv2.CHAIN_APPROX_NONE)
    outer = int(np.argmax([cv2.contourArea(c) for c in contours]))
    keep = [outer] + [i for i in range(len(contours)) if hierarchy[0][i][3] == outer
                      and cv2.contourArea(contours[i]) >= MIN_AREA_PX / 4]  # pinholes are not worth vertices
    out = []
    for i in keep:
        poly = cv2.approxPolyDP(contours[i], simplify, True)[:, 0].astype(np.float64)
        if len(poly) < 3 or abs(cv2.contourArea(poly.astype(np.float32))) < 1.0:
            if i == outer:
                raise InputError("arap_2d: the mask's outline is degenerate (a line or a point); expected a region")
            continue
        nxt = np.roll(poly, -1, axis=0)
        pieces = [p + (q - p) * t[:, None] for p, q in zip(poly, nxt)
                  for t in [np.arange(max(1, int(np.ceil(np.linalg.norm(q - p) / step)))) /
                            max(1, int(np.ceil(np.linalg.norm(q - p) / step)))]]
        out.append(np.concatenate(pieces, 0))
    return out


def _inside(polys: list[np.ndarray], pts: np.ndarray) -> np.ndarray:
    """(P,) bool: which (P, 2) points lie inside the outer polygon and outside every hole."""
    from skimage.measure import points_in_poly

    ok = points_in_poly(pts, polys[0])
    for hole in polys[1:]:
        ok &= ~points_in_poly(pts, hole)
    return ok


def triangulate_mask(mask: np.ndarray, handles: np.ndarray, spacing: float, step: float, simplify: float
                     ) -> MaskMesh:
    """Triangulate the (H, W) bool mask's largest region with (K, 2) handle points (column, row) as vertices.

    Interior vertices lie on a hexagonal lattice of `spacing` px; handles off the region snap to its
    nearest pixel. Only triangles connected to a handle are kept (an unconstrained piece has no pose)."""
    import numpy as np
    from scipy import ndimage as ndi
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import Delaunay

    mask = np.asarray(mask, bool)
    polys = _polygons(mask, simplify, step)
    boundary = np.concatenate(polys, 0)
    h, w = mask.shape
    handles = np.asarray(handles, np.float64).reshape(-1, 2)
    if len(handles) == 0:
        raise InputError("arap_2d: no handle joints; expected the drawing's skeleton in joints.json")
    dist, (ir, ic) = ndi.distance_transform_edt(~mask, return_indices=True)
    hc = np.clip(np.rint(handles).astype(int), [0, 0], [w - 1, h - 1])
    snapped = np.where((dist[hc[:, 1], hc[:, 0]] > 0)[:, None],
                       np.stack([ic[hc[:, 1], hc[:, 0]], ir[hc[:, 1], hc[:, 0]]], 1).astype(np.float64), handles)
    snapped = np.where(_inside(polys, snapped)[:, None], snapped, _nearest(boundary, snapped))
    rows = np.arange(0.0, h, spacing * np.sqrt(3) / 2)
    lattice = np.array([(c + (k % 2) * spacing / 2, r) for k, r in enumerate(rows) for c in np.arange(0.0, w, spacing)])
    inner = ndi.distance_transform_edt(mask)
    lc = np.clip(np.rint(lattice).astype(int), [0, 0], [w - 1, h - 1])
    lattice = lattice[(inner[lc[:, 1], lc[:, 0]] >= 0.6 * spacing) & _inside(polys, lattice)]
    near_handle = np.linalg.norm(lattice[:, None] - snapped[None], axis=2).min(1) < 0.5 * spacing
    lattice = lattice[~near_handle]
    # A handle on the outline would duplicate an outline vertex: reuse the nearest one within a pixel.
    gap = np.linalg.norm(boundary[None] - snapped[:, None], axis=2)
    on_outline = gap.min(1) < 1.0
    verts = np.concatenate([boundary, lattice, snapped[~on_outline]], 0)
    handle_idx = np.empty(len(snapped), np.int64)
    handle_idx[on_outline] = gap[on_outline].argmin(1)
    handle_idx[~on_outline] = len(boundary) + len(lattice) + np.arange(int((~on_outline).sum()))
    faces = Delaunay(verts).simplices.astype(np.int64)
    tri = verts[faces]
    mid = 0.5 * (tri + np.roll(tri, -1, axis=1))
    # An outline edge's midpoint lies on the outline, where points_in_poly may say either: nudge it inwards.
    mid += 0.05 * (tri.mean(1, keepdims=True) - mid)
    probes = np.concatenate([tri.mean(1), mid.reshape(-1, 2)], 0)
    ok = _inside(polys, probes)
    m = len(faces)
    keep = ok[:m] & ok[m:].reshape(m, 3).all(1)
    area = _signed_area(tri)
    keep &= np.abs(area) > 1e-6
    faces = np.where((area < 0)[:, None], faces[:, [0, 2, 1]], faces)[keep]
    # Keep the pieces that hold a handle; drop vertices no triangle uses.
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]], 0)
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(verts), len(verts)))
    _, comp = connected_components(adj, directed=False)
    used = np.zeros(len(verts), bool)
    used[faces.ravel()] = True
    good = set(comp[handle_idx[used[handle_idx]]].tolist())
    faces = faces[np.isin(comp[faces[:, 0]], list(good))]
    used[:] = False
    used[faces.ravel()] = True
    if not len(faces) or not used[handle_idx].any():
        raise InputError("arap_2d: the mask gives no triangle around any joint; expected a character mask "
                         "that contains its skeleton")
    remap = np.cumsum(used) - 1
    return MaskMesh(verts[used], remap[faces], np.where(used[handle_idx], remap[handle_idx], -1))


def _nearest(points: np.ndarray, query: np.ndarray) -> np.ndarray:
    """The nearest of (P, 2) `points` to each of (Q, 2) `query`; (Q, 2)."""
    import numpy as np

    return points[np.linalg.norm(points[None] - query[:, None], axis=2).argmin(1)]


def _signed_area(tri: np.ndarray) -> np.ndarray:
    """(M,) signed areas of (M, 3, 2) triangles, positive = counter-clockwise on screen (rows down)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    return 0.5 * -((b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (c[:, 0] - a[:, 0]) * (b[:, 1] - a[:, 1]))


def flipped(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(M,) bool: faces of (N, 2) `verts` whose orientation is reversed (inverted triangles)."""
    return _signed_area(verts[faces]) <= 0
