"""Cut the coarse shape by the front-view mask and extract its surface (paper §3.2.2).

G = {p : f(p) <= 0 and M(X, Y) = 1}. As an implicit: g(p) = max(f(p), m(X, Y)) with m the signed
2D distance to the mask's boundary (negative inside); marching cubes of g's zero level gives G's
surface, whose front silhouette is M. The no-cut ablation extracts f's zero level alone.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import read_prepared, write_png

if TYPE_CHECKING:
    import numpy as np

    from tasks.shape.inflation import Grid


class CutParams(Params):
    """Front-view cutting and surface extraction."""

    enabled: bool = Field(True, description="cut by the mask; False = marching cubes of f alone (no-cut ablation)")
    max_faces: int = Field(
        150_000, ge=0, le=10_000_000,
        description="decimate (quadric edge collapse, topology kept) to at most this many triangles, count; "
        "0 = keep all (a 512-cell grid gives 0.3-0.9 M; 150 k keeps the silhouette IoU at 1.000 and the "
        "bi-harmonic solve and rigging fast)")


def cut_field(grid: Grid, mask: np.ndarray) -> np.ndarray:
    """Return max(f, m): the implicit of G on the grid, (nx, ny, nz) float32, pixels."""
    import numpy as np

    from tasks.shape.inflation import sample_grid_2d, signed_distance_2d

    if mask.shape != (grid.side, grid.side):
        raise InputError(f"mask: {mask.shape[1]}x{mask.shape[0]} but the shape grid was built for a "
                         f"{grid.side}x{grid.side} image; expected the same prepared drawing")
    m = sample_grid_2d(signed_distance_2d(mask), grid).astype(np.float32)
    return np.maximum(grid.values, m[:, :, None])


def extract_surface(values: np.ndarray, origin: tuple[float, float, float], spacing: float, inplace: bool = False
                    ) -> tuple[np.ndarray, np.ndarray]:
    """Marching cubes of the zero level of (nx, ny, nz) `values` (negative inside; `inplace` lets it
    overwrite them to save a copy); returns (N, 3) float64 world vertices and (M, 3) int64 faces
    wound counter-clockwise seen from outside."""
    import numpy as np
    from skimage.measure import marching_cubes

    v = np.asarray(values, np.float32) if inplace else np.array(values, np.float32)
    # A positive outer layer closes every surface; no sample exactly at the level avoids
    # zero-area triangles (two crossings on one grid point).
    v[[0, -1]] = np.maximum(v[[0, -1]], spacing)
    v[:, [0, -1]] = np.maximum(v[:, [0, -1]], spacing)
    v[:, :, [0, -1]] = np.maximum(v[:, :, [0, -1]], spacing)
    v[v == 0] = 1e-6 * spacing
    if not (v < 0).any():
        raise InputError("mask: the shape has no inside at this grid resolution (the character is thinner "
                         "than one grid cell); expected parts at least a few pixels wide or a finer resolution")
    verts, faces, _, _ = marching_cubes(v, 0.0, spacing=(spacing,) * 3, method="lewiner")
    verts = verts.astype(np.float64) + np.asarray(origin)
    faces = faces.astype(np.int64)
    from tasks.common.mesh_raster import signed_volume

    if signed_volume(verts, faces) < 0:
        faces = faces[:, ::-1].copy()
    return clean(verts, faces)


def clean(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop faces with a repeated vertex and vertices no face uses; returns (N', 3), (M', 3)."""
    import numpy as np

    f = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 2] != faces[:, 0])]
    used, inv = np.unique(f, return_inverse=True)
    return verts[used], inv.reshape(f.shape).astype(np.int64)


def decimate(verts: np.ndarray, faces: np.ndarray, max_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge collapse to at most `max_faces` triangles, keeping topology; (N', 3), (M', 3)."""
    import numpy as np

    from tasks.blender.library_preload import share_native_libraries

    share_native_libraries()  # before pymeshlab, so a later bpy task in this worker still imports
    import pymeshlab

    if max_faces <= 0 or len(faces) <= max_faces:
        return verts, faces
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(verts, faces))
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=int(max_faces), preservetopology=True,
                                                preservenormal=True, qualitythr=0.5, optimalplacement=True,
                                                planarquadric=True)
    m = ms.current_mesh()
    return clean(np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64))


def preview(verts: np.ndarray, faces: np.ndarray, side: int) -> np.ndarray:
    """Grey-shaded front and side (camera at +x) views side by side; (side, 2·side, 3) uint8."""
    import numpy as np

    from tasks.common.mesh_raster import shade

    return np.concatenate([shade(verts, faces, side, 0.0), shade(verts, faces, side, 90.0)], axis=1)


@task(params=CutParams, inputs=("prepared", "shape"), outputs=("mesh.ply", "preview.png"),
      libraries=("numpy", "scipy", "scikit-image", "pymeshlab", "libigl"))
def cut(ctx: TaskContext, params: CutParams, prepared: Path, shape: Path) -> None:
    """Write the (cut) surface of the coarse shape as mesh.ply and a front/side preview into ctx.out."""
    from tasks.common.mesh_io import write_ply
    from tasks.shape.inflation import load_grid

    _, mask = read_prepared(prepared)
    grid = load_grid(Path(shape) / "sdf.npz")
    values = cut_field(grid, mask) if params.enabled else grid.values
    ctx.report(1, 3, "marching cubes")
    verts, faces = extract_surface(values, grid.origin, grid.spacing, inplace=True)
    verts, faces = decimate(verts, faces, params.max_faces)
    ctx.report(2, 3, "writing")
    write_ply(ctx.out / "mesh.ply", verts, faces)
    write_png(ctx.out / "preview.png", preview(verts, faces, grid.side))
