"""Colour the mesh's vertices by back-projecting the front and back images (paper §3.2.4).

Orthographic, in the world frame of tasks.common.mesh_io. A vertex is seen by the front camera when no
surface lies more than `tolerance` in front of it at its pixel and it does not face away
(n_z >= 0), and by the back camera likewise (n_z < 0); it takes the contour-free drawing's colour,
or the back image's (a back-camera view: mirrored). Vertices neither view sees (the inner side of
an arm against the body, between the legs) get the inverse-edge-length weighted mean of their
coloured neighbours, grown ring by ring. Colours are read a few pixels inside the mask's edge, and
never from paper-coloured pixels near it (`colour_source`): the steep sides of the mesh take
their colours from the silhouette's outermost pixels, so paper there would paint white stripes
over every part that turns from the camera.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import read_prepared, read_rgba, write_png

if TYPE_CHECKING:
    import numpy as np

REFERENCE_SIDE = 512
# A pixel has the paper's colour when no channel differs from the paper's by this much, 8-bit levels.
PAPER_DELTA = 20.0
# A paper-coloured region reaching the mask's rim smaller than this share of the mask is paper.
PAPER_POCKET = 0.03


class ColorizeParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    tolerance: float = Field(
        1.5, gt=0, le=50, description="depth slack of the visibility test, pixels (raised to 1.5 x the mean edge length)")
    rim_inset: float = Field(
        3.0, ge=0, le=50, description="colours are read this far inside the mask's edge, pixels (a segmentation "
        "mask runs a little past the ink, so its edge pixels show paper)")
    rim_band: float = Field(
        10.0, ge=0, le=100, description="within this distance of the mask's edge, paper-coloured pixels lend "
        "no colour (the sides take the character's own colours instead), pixels")
    turntable_views: int = Field(8, ge=1, le=36, description="views in the turntable preview, count (even azimuths)")
    turntable_size: int = Field(256, ge=32, le=1024, description="side of one turntable view, pixels")


def spread_colors(rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Give every background pixel of (R, R, 3) `rgb` its nearest (R, R) bool `mask` pixel's colour, so
    sampling at the rim never picks up paper; returns (R, R, 3) uint8."""
    from scipy import ndimage as ndi

    _, (ir, ic) = ndi.distance_transform_edt(~mask, return_indices=True)
    return rgb[ir, ic]


def sample_image(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinearly sample (R, R, 3) uint8 `img` at (N, 2) pixel (column, row); returns (N, 3) float64."""
    import numpy as np
    from scipy import ndimage as ndi

    return np.stack([ndi.map_coordinates(img[:, :, c].astype(np.float64), [uv[:, 1], uv[:, 0]], order=1,
                                         mode="nearest") for c in range(3)], 1)


def visibility(verts: np.ndarray, faces: np.ndarray, side: int, tolerance: float
               ) -> tuple[np.ndarray, np.ndarray]:
    """Which of (N, 3) vertices the front and the back camera see; two (N,) bool arrays."""
    import numpy as np

    from tasks.common.mesh_io import world_to_pixel
    from tasks.common.mesh_raster import depth_maps, vertex_normals

    zf, zb = depth_maps(verts, faces, side)
    px = np.clip(np.rint(world_to_pixel(verts, side)).astype(np.int64), 0, side - 1)
    f_at, b_at = zf[px[:, 1], px[:, 0]], zb[px[:, 1], px[:, 0]]
    nz = vertex_normals(verts, faces)[:, 2]
    z = verts[:, 2]
    # A rim vertex can land on an uncovered pixel (NaN): nothing occludes it.
    front = (np.isnan(f_at) | (z >= f_at - tolerance)) & (nz >= 0)
    back = (np.isnan(b_at) | (z <= b_at + tolerance)) & (nz < 0)
    return front, back


def fill_unseen(verts: np.ndarray, faces: np.ndarray, colors: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Give each (N,) ~known vertex the 1/edge-length weighted mean colour of its known neighbours,
    growing ring by ring; vertices of components with no known vertex get mid grey. (N, 3) float64."""
    import numpy as np
    import scipy.sparse as sp

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.concatenate([e, e[:, ::-1]])
    w = 1.0 / np.maximum(np.linalg.norm(verts[e[:, 0]] - verts[e[:, 1]], axis=1), 1e-6)
    adj = sp.csr_matrix((w, (e[:, 0], e[:, 1])), shape=(len(verts),) * 2)
    adj.sum_duplicates()
    out = np.where(known[:, None], colors, 0.0)
    known = known.copy()
    while not known.all():
        k = known.astype(np.float64)
        wsum = adj @ k
        grow = ~known & (wsum > 0)
        if not grow.any():
            out[~known] = 128.0
            break
        out[grow] = (adj @ (out * k[:, None]))[grow] / wsum[grow, None]
        known |= grow
    return out


def colour_source(img: np.ndarray, mask: np.ndarray, paper: np.ndarray | None, rim_inset: float,
                  rim_band: float) -> np.ndarray:
    """Choose the (R, R) bool pixels of (R, R, 3) `img` whose colours vertices may take: the mask
    `rim_inset` pixels in (parts thinner than twice that keep their middle), without pixels within
    `rim_band` of the edge that have the (3,) `paper` colour (a mask that runs past the ink shows
    paper there; a white shirt keeps its white from further in)."""
    import numpy as np
    from scipy import ndimage as ndi

    dist = ndi.distance_transform_edt(mask)
    # A part thinner than twice the inset keeps its middle rather than borrowing a neighbour's colour.
    local = ndi.maximum_filter(dist, size=int(2 * rim_inset) * 2 + 1)
    core = mask & (dist > np.minimum(rim_inset, 0.5 * local))
    if paper is None or rim_band <= 0:
        return core
    papery = mask & (np.abs(img.astype(np.float32) - paper).max(axis=2) < PAPER_DELTA)
    near = papery & (dist <= rim_band)
    # A small paper pocket reaching the band (between an arm and the body, where a wide mask merged
    # them) is paper too; a large one (a white shirt) is the drawing's own colour.
    lab, n = ndi.label(papery & ~near, np.ones((3, 3), bool))
    area = np.bincount(lab.ravel(), minlength=n + 1)
    touches = np.bincount(lab[ndi.binary_dilation(near)], minlength=n + 1) > 0
    pocket = touches & (area < PAPER_POCKET * mask.sum())
    pocket[0] = False
    keep = core & ~near & ~pocket[lab]
    # Where every pixel of a part is paper-coloured (a white drawing), its colour is its own.
    return keep if keep.any() else core


def paper_colour(drawing: np.ndarray, mask: np.ndarray) -> np.ndarray | None:
    """The median colour of the (R, R, 3) prepared drawing outside its (R, R) bool mask; (3,) or None."""
    import numpy as np

    out = drawing[~mask]
    return np.median(out, axis=0).astype(np.float32) if len(out) else None


def vertex_colors(verts: np.ndarray, faces: np.ndarray, front: np.ndarray, back: np.ndarray, mask: np.ndarray,
                  tolerance: float, rim_inset: float = 0.0, paper: np.ndarray | None = None,
                  rim_band: float = 0.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Colour (N, 3) vertices from the (R, R, 3) front and back-camera images over the (R, R) mask,
    reading colours as `colour_source` allows (never the (3,) `paper` colour near the edge); returns
    (N, 3) uint8 colours and the (N,) bool front- and back-seen sets."""
    import numpy as np

    from tasks.common.mesh_io import world_to_pixel

    side = mask.shape[0]
    seen_f, seen_b = visibility(verts, faces, side, tolerance)
    uv = world_to_pixel(verts, side)
    col = np.zeros((len(verts), 3))
    src_f = colour_source(front, mask, paper, rim_inset, rim_band)
    col[seen_f] = sample_image(spread_colors(front, src_f), uv[seen_f])
    mirrored = np.column_stack([side - 1 - uv[:, 0], uv[:, 1]])  # the back camera sees x flipped
    src_b = colour_source(back, mask[:, ::-1], paper, rim_inset, rim_band)
    col[seen_b] = sample_image(spread_colors(back, src_b), mirrored[seen_b])
    col = fill_unseen(verts, faces, col, seen_f | seen_b)
    return np.clip(np.rint(col), 0, 255).astype(np.uint8), seen_f, seen_b


def turntable(verts: np.ndarray, faces: np.ndarray, colors: np.ndarray, side: int, views: int, size: int
              ) -> np.ndarray:
    """Render `views` evenly spaced azimuths of the coloured mesh in one row per four; (rows·size, 4·size, 3)."""
    import numpy as np

    from tasks.common.mesh_raster import shade

    cx = float(verts[:, 0].min() + verts[:, 0].max()) / 2
    ims = [shade(verts, faces, side, 360.0 * i / views, colors, size, cx) for i in range(views)]
    cols = min(4, views)
    ims += [np.full_like(ims[0], 255)] * (-len(ims) % cols)
    return np.concatenate([np.concatenate(ims[r:r + cols], 1) for r in range(0, len(ims), cols)], 0)


def read_image(path: Path, role: str, shape: tuple[int, int]) -> np.ndarray:
    """Read an RGB image that must match the mask's (H, W) `shape`; (H, W, 3) uint8."""
    rgb, _ = read_rgba(path, role)
    if rgb.shape[:2] != shape:
        raise InputError(f"{role}: {rgb.shape[1]}x{rgb.shape[0]} but the mask is {shape[1]}x{shape[0]}; "
                         "expected the same size")
    return rgb


@task(params=ColorizeParams, inputs=("prepared", "inpainted", "shape", "mesh"),
      outputs=("mesh.ply", "mesh.glb", "turntable.png"),
      libraries=("numpy", "scipy", "opencv-contrib-python-headless"))
def colorize(ctx: TaskContext, params: ColorizeParams, prepared: Path, inpainted: Path, shape: Path,
             mesh: Path) -> None:
    """Write the vertex-coloured mesh (PLY, GLB) and a turntable preview into ctx.out."""
    import numpy as np

    from tasks.common.mesh_io import read_ply, write_glb, write_ply
    from tasks.common.mesh_raster import vertex_normals

    drawing, mask = read_prepared(prepared)
    front = read_image(Path(inpainted) / "inpainted.png", "inpainted/inpainted.png", mask.shape)
    back = read_image(Path(shape) / "back.png", "shape/back.png", mask.shape)
    verts, faces, _ = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    edge = float(np.linalg.norm(verts[faces[:, 0]] - verts[faces[:, 1]], axis=1).mean())
    tol = max(params.tolerance * mask.shape[0] / REFERENCE_SIDE, 1.5 * edge)
    k = mask.shape[0] / REFERENCE_SIDE
    colors, _, _ = vertex_colors(verts, faces, front, back, mask, tol, params.rim_inset * k,
                                 paper_colour(drawing, mask), params.rim_band * k)
    write_ply(ctx.out / "mesh.ply", verts, faces, colors)
    write_glb(ctx.out / "mesh.glb", verts, faces, colors, vertex_normals(verts, faces))
    write_png(ctx.out / "turntable.png",
              turntable(verts, faces, colors, mask.shape[0], params.turntable_views, params.turntable_size))
