"""Reconstruct a coarse 3D shape of the drawing as an implicit on a grid, plus a back-view image (paper §3.2.1).

Backends (pluggable, `BACKENDS`): a backend takes `ShapeInputs` and the params and returns a
`ShapeResult`: the implicit f on a grid in the world frame of tasks.common.mesh_io (negative inside,
pixels; layout of `tasks.shape.inflation.Grid`) and the back colour image. The paper's Wonder3D +
Instant-NSR needs a GPU and hub weights; a learned backend is added by registering one more
function here (its mesh or SDF can also come in through `external`). Shipped:

  inflate   (default, CPU, no weights) Poisson inflation of the mask, see tasks.shape.inflation.
  external  a mesh (PLY / OBJ) or an sdf.npz given as the optional `external` input; a mesh is
            fitted to the mask's box (external_fit = "mask") or taken in our frame ("none"),
            then sampled as a signed distance.

back.png is what an orthographic camera behind the character sees (mirrored left-right relative
to the drawing). The default back image is the front (contour-free when `inpainted` is given)
with small high-contrast interior marks suppressed: the eyes, mouth, buttons of an amateur
drawing are front-only, while the colours of its large regions (hair, shirt, trousers) wrap round.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import read_prepared, read_rgba, write_png

if TYPE_CHECKING:
    import numpy as np

    from tasks.shape.inflation import Grid

REFERENCE_SIDE = 512  # pixel lengths below are given at this image side and scaled with it


class CoarseShapeParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    backend: Literal["inflate", "external"] = Field("inflate", description="reconstruction backend, name")
    resolution: int = Field(
        512, ge=16, le=1024, description="grid cells across the image side, count (the authors' 512: one cell "
        "per pixel, lines on pixel centres, so 1-2 px strokes survive; ~3 s and 0.65 GB here; 256 loses them); "
        "capped at the image side")
    depth_scale: float = Field(1.0, gt=0, le=10, description="inflate: half-depth over sqrt(2h), ratio (1: round tubes)")
    min_half_depth: float = Field(
        0.0, ge=0, le=512, description="inflate: half-depth floor inside the mask, pixels (> 0: a deliberately fat shape)")
    back_ratio: float = Field(1.0, gt=0, le=10, description="inflate: back half-depth over front half-depth, ratio")
    blur: float = Field(
        0.0, ge=0, le=64, description="inflate: Gaussian blur of the 3D implicit, pixels (> 0 with grow > 0 "
        "emulates a coarse reconstruction: bloated silhouette, merged gaps, fat limbs, for ablations)")
    grow: float = Field(0.0, ge=0, le=64, description="inflate: outward offset of the surface after blurring, pixels")
    external_fit: Literal["mask", "none"] = Field(
        "mask", description="external mesh: scale/translate its x-y box onto the mask's box, or take it as is")
    back_image: Literal["suppress", "mirror"] = Field(
        "suppress", description="back colours: front with small interior marks removed, or the plain mirrored front")
    detail_window: float = Field(61.0, ge=3, le=255, description="window of the local base colour, pixels")
    detail_contrast: float = Field(45.0, ge=0, le=441, description="colour distance that marks a detail, 8-bit RGB levels")
    detail_area: float = Field(
        0.04, ge=0, le=1, description="largest detail blob, fraction of the mask's area (bigger blobs are regions)")


@dataclass(frozen=True)
class ShapeInputs:
    """What a backend sees: (R, R, 3) uint8 front colours, (R, R) bool mask, an optional external file."""

    front: np.ndarray
    mask: np.ndarray
    external: Path | None


@dataclass(frozen=True)
class ShapeResult:
    """A backend's output: the implicit on a grid and the (R, R, 3) uint8 back-camera image."""

    grid: Grid
    back: np.ndarray


BACKENDS: dict[str, Callable[[ShapeInputs, CoarseShapeParams], ShapeResult]] = {}


def register_backend(name: str):
    """Register `fn(inputs, params) -> ShapeResult` as the backend called `name`."""

    def wrap(fn):
        BACKENDS[name] = fn
        return fn

    return wrap


def suppress_details(rgb: np.ndarray, mask: np.ndarray, window: float, contrast: float, max_area: float
                     ) -> np.ndarray:
    """Remove small marks that differ strongly from their surroundings' base colour from an (R, R, 3)
    uint8 image inside (R, R) bool `mask`, by inpainting them; returns (R, R, 3) uint8."""
    import cv2
    import numpy as np
    from scipy import ndimage as ndi

    # Fill the background with the regional mean colour (normalised convolution) so the base colour
    # near the rim is the character's; a nearest-pixel fill would let a dark eye at the rim spread out.
    k = int(window) | 1
    m = mask.astype(np.float32)
    num = cv2.GaussianBlur(rgb.astype(np.float32) * m[:, :, None], (0, 0), k / 2)
    den = cv2.GaussianBlur(m, (0, 0), k / 2)[:, :, None]
    regional = np.where(den > 1e-3, num / np.maximum(den, 1e-3), rgb[mask].mean(0))
    filled = np.where(mask[:, :, None], rgb, np.clip(regional, 0, 255)).astype(np.uint8)
    base = cv2.medianBlur(np.ascontiguousarray(filled), k)
    diff = np.linalg.norm(filled.astype(np.float32) - base.astype(np.float32), axis=2)
    cand = (diff > contrast) & mask
    lab, n = ndi.label(cand, np.ones((3, 3)))
    if n == 0:
        return np.where(mask[:, :, None], rgb, 255).astype(np.uint8)
    areas = ndi.sum(np.ones_like(lab), lab, np.arange(1, n + 1))
    small = np.zeros(n + 1, bool)
    small[1:] = areas <= max_area * mask.sum()
    detail = small[lab]
    detail = cv2.dilate(detail.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    out = cv2.inpaint(np.ascontiguousarray(filled), (detail & mask).astype(np.uint8) * 255, 5, cv2.INPAINT_TELEA)
    return np.where(mask[:, :, None], out, 255).astype(np.uint8)


def back_view(front: np.ndarray, mask: np.ndarray, params: CoarseShapeParams) -> np.ndarray:
    """The default back image: the (R, R, 3) front, details suppressed unless asked not to, mirrored."""
    import numpy as np

    k = mask.shape[0] / REFERENCE_SIDE
    img = np.where(mask[:, :, None], front, 255).astype(np.uint8)
    if params.back_image == "suppress":
        img = suppress_details(front, mask, params.detail_window * k, params.detail_contrast, params.detail_area)
    return img[:, ::-1].copy()


@register_backend("inflate")
def inflate_backend(inp: ShapeInputs, params: CoarseShapeParams) -> ShapeResult:
    """Poisson-inflate the mask (tasks.shape.inflation), optionally blurred and grown."""
    import numpy as np

    from tasks.shape.inflation import Grid, inflate_grid

    k = inp.mask.shape[0] / REFERENCE_SIDE
    cells = min(params.resolution, inp.mask.shape[0])  # finer than a pixel adds nothing the mask holds
    blur, grow = params.blur * k, params.grow * k
    pad = 2 + int(np.ceil((grow + 3 * blur) * cells / inp.mask.shape[0]))  # room for the grown surface
    grid = inflate_grid(inp.mask, cells, params.depth_scale, params.min_half_depth * k, params.back_ratio, pad)
    if blur > 0 or grow > 0:
        from scipy import ndimage as ndi

        vals = ndi.gaussian_filter(grid.values, blur / grid.spacing) if blur > 0 else grid.values
        grid = Grid(vals - np.float32(grow), grid.origin, grid.spacing, grid.side)
    return ShapeResult(grid, back_view(inp.front, inp.mask, params))


def read_external_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a PLY or OBJ triangle mesh (format sniffed from its bytes); (N, 3) float64, (M, 3) int64."""
    import numpy as np

    from tasks.common.mesh_io import read_ply

    with open(path, "rb") as fh:
        head = fh.read(3)
    if head == b"ply":
        v, f, _ = read_ply(path, "external")
        return v, f
    verts, faces = [], []
    try:
        for ln in Path(path).read_text(encoding="utf-8").splitlines():
            w = ln.split()
            if w[:1] == ["v"]:
                verts.append([float(x) for x in w[1:4]])
            elif w[:1] == ["f"]:
                ids = [int(x.split("/")[0]) for x in w[1:]]
                faces += [[ids[0], ids[i], ids[i + 1]] for i in range(1, len(ids) - 1)]  # fan-triangulate
    except (UnicodeDecodeError, ValueError, IndexError):
        raise InputError(f"external: {path} is neither a PLY, an OBJ nor an sdf.npz file") from None
    if not verts or not faces:
        raise InputError(f"external: {path} has no vertices or faces; expected a PLY / OBJ mesh or an sdf.npz")
    v, f = np.asarray(verts), np.asarray(faces, np.int64)
    if len(v) == 0 or v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
        raise InputError(f"external: {path} has vertices that are not three finite numbers; expected an OBJ mesh")
    f = np.where(f < 0, f + len(v), f - 1)  # OBJ indices are 1-based, negatives count from the end
    if f.min() < 0 or f.max() >= len(v):
        raise InputError(f"external: {path} has face indices outside its {len(v)} vertices (OBJ counts from 1)")
    return v, f


MAX_NPZ_BYTES = 2 << 30  # SPINUP_MAX_NPZ_BYTES: a 512^3 float32 grid is 0.5 GB


def check_npz(path: Path) -> None:
    """Refuse an sdf.npz whose arrays would decompress (or allocate) past the byte limit, reading only
    the zip directory and each array's header: a zip bomb is rejected before anything is inflated."""
    import os
    import zipfile

    import numpy as np

    try:
        cap = max(1, int(os.environ.get("SPINUP_MAX_NPZ_BYTES") or MAX_NPZ_BYTES))
    except ValueError:
        cap = MAX_NPZ_BYTES
    try:
        with zipfile.ZipFile(path) as z:
            infos = z.infolist()
            declared = sum(i.file_size for i in infos)
            if declared > cap:
                raise InputError(f"external: {path} would decompress to {declared / 1e9:.2f} GB, over the limit of "
                                 f"{cap / 1e9:.2f} GB; set SPINUP_MAX_NPZ_BYTES to raise it")
            fmt = np.lib.format
            for info in infos:
                if not info.filename.endswith(".npy"):
                    continue
                with z.open(info) as fh:
                    version = fmt.read_magic(fh)
                    read = fmt.read_array_header_1_0 if version == (1, 0) else fmt.read_array_header_2_0
                    shape, _order, dtype = read(fh)
                nbytes = int(np.prod(shape, dtype=object)) * dtype.itemsize
                if nbytes > info.file_size:  # numpy would allocate the declared shape before reading
                    raise InputError(f"external: {path} member {info.filename[:40]!r} declares {nbytes / 1e9:.2f} GB "
                                     f"of data but holds {info.file_size} bytes; expected an sdf.npz")
    except (zipfile.BadZipFile, ValueError, OSError, EOFError) as e:
        raise InputError(f"external: {path} is not a readable sdf.npz ({type(e).__name__}); expected arrays "
                         "f, origin, spacing, side") from None


def fit_to_mask(verts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Scale (uniformly) and translate (N, 3) vertices so their x-y box matches the mask's box; z centred on 0."""
    import numpy as np

    from tasks.common.mesh_io import pixel_to_world

    ys, xs = np.nonzero(mask)
    lo = pixel_to_world(np.array([[xs.min() - 0.5, ys.max() + 0.5]]), mask.shape[0])[0]
    hi = pixel_to_world(np.array([[xs.max() + 0.5, ys.min() - 0.5]]), mask.shape[0])[0]
    vlo, vhi = verts[:, :2].min(0), verts[:, :2].max(0)
    s = float(np.mean((hi - lo) / np.maximum(vhi - vlo, 1e-12)))
    out = (verts - np.r_[(vlo + vhi) / 2, (verts[:, 2].min() + verts[:, 2].max()) / 2]) * s
    out[:, :2] += (lo + hi) / 2
    return out


def mesh_grid(verts: np.ndarray, faces: np.ndarray, side: int, resolution: int, pad: int = 3) -> Grid:
    """Sample the signed distance of a closed mesh (pixels, negative inside) on a grid spanning the
    image in x, y and the mesh's depth in z, `resolution` cells across the image side."""
    import igl
    import numpy as np

    from tasks.shape.inflation import Grid, grid_lines

    s = side / resolution
    xs = grid_lines(side, resolution, pad)
    z0, z1 = verts[:, 2].min(), verts[:, 2].max()
    zs = (np.arange(int(np.floor(z0 / s)) - pad, int(np.ceil(z1 / s)) + pad + 1) + 0.5) * s
    pts = np.stack(np.meshgrid(xs, xs, zs, indexing="ij"), -1).reshape(-1, 3)
    v, f = np.ascontiguousarray(verts, np.float64), np.ascontiguousarray(faces, np.int64)
    band = 4 * s  # exact distances near the surface; beyond it only the sign matters
    d, _, _, _ = igl.signed_distance(pts, v, f, igl.SignedDistanceType.SIGNED_DISTANCE_TYPE_PSEUDONORMAL, -band, band)
    far = ~np.isfinite(d)
    if far.any():
        inside = igl.fast_winding_number(v, f, pts[far]) > 0.5
        d[far] = np.where(inside, -band, band)
    vals = d.reshape(len(xs), len(xs), len(zs)).astype(np.float32)
    return Grid(vals, (float(xs[0]), float(xs[0]), float(zs[0])), s, side)


@register_backend("external")
def external_backend(inp: ShapeInputs, params: CoarseShapeParams) -> ShapeResult:
    """Take the shape from a given mesh or sdf.npz."""
    from tasks.shape.inflation import load_grid

    if inp.external is None:
        raise InputError("coarse_shape: backend 'external' needs the optional input `external` (a PLY / OBJ "
                         "mesh or an sdf.npz); none was given")
    side = inp.mask.shape[0]
    with open(inp.external, "rb") as fh:
        magic = fh.read(4)
    if magic == b"PK\x03\x04":  # npz files are zip archives
        check_npz(inp.external)
        grid = load_grid(inp.external)
        if grid.side != side:
            raise InputError(f"external: the sdf.npz grid is for a {grid.side}-pixel image, the drawing is {side}")
    else:
        v, f = read_external_mesh(inp.external)
        if params.external_fit == "mask":
            v = fit_to_mask(v, inp.mask)
        grid = mesh_grid(v, f, side, min(params.resolution, side))
    return ShapeResult(grid, back_view(inp.front, inp.mask, params))


@task(params=CoarseShapeParams, inputs=("prepared",), optional=("inpainted", "external"),
      outputs=("sdf.npz", "back.png"), libraries=("numpy", "scipy", "opencv-contrib-python-headless", "libigl"))
def coarse_shape(ctx: TaskContext, params: CoarseShapeParams, prepared: Path, inpainted: Path | None = None,
                 external: Path | None = None) -> None:
    """Write the coarse shape's implicit (sdf.npz) and back-camera colours (back.png) into ctx.out."""
    rgb, mask = read_prepared(prepared)
    if inpainted is not None:  # the paper reconstructs from the contour-free drawing
        rgb, _ = read_rgba(Path(inpainted) / "inpainted.png", "inpainted/inpainted.png")
        if rgb.shape[:2] != mask.shape:
            raise InputError(f"inpainted/inpainted.png: {rgb.shape[1]}x{rgb.shape[0]} but the mask is "
                             f"{mask.shape[1]}x{mask.shape[0]}; expected the same size")
    result = BACKENDS[params.backend](ShapeInputs(rgb, mask, Path(external) if external else None), params)
    result.grid.save(ctx.out / "sdf.npz", params.backend)
    write_png(ctx.out / "back.png", result.back)
