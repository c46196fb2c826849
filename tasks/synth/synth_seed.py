"""synth_seed: one character of a synth_bipeds chunk as the files `prepare` reads, plus its exact mesh.

Input `data` is a synth_bipeds output made with views=True and mesh=True. Output:

  drawing.png, mask.png   the front sheet and its mask, as generated (prepare's `drawing` and `mask`)
  char_cfg.yaml           the 16 front joints in AnimatedDrawings format (prepare's `joints`)
  sdf.npz                 the generator's own signed distance (its blended primitives, evaluated
                          exactly) on a grid in the world frame of the drawing *after* prepare
                          (tasks.common.mesh_io, one cell per pixel, z centred on 0): coarse_shape's
                          `external` input, so the geometry is exact (sampling the marching-cubes
                          mesh.ply instead leaves sign errors: slits and fins a few pixels deep)
  mesh.ply                the generator's mesh, mapped the same way (for looking at)
  views/<name>/           the held-out views (drawing, mask, contour, silhouette, edges), as generated
  meta.json               the generator's meta.json, plus "prepared_crop" (scale, offset, side)

The mesh is mapped with the very crop prepare computes (tasks.image.prepare.crop_box and
tasks.common.raster.square_crop on the given mask and joints), so `resolution` and `margin` must be
prepare's: the workflow passes them from the job's prepare params.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

VIEW_FILES = ("drawing", "mask", "contour", "silhouette", "edges")


class SynthSeedParams(Params):
    """Which seed of the chunk, and prepare's crop settings."""

    seed: int = Field(ge=0, description="the character's seed (a folder <seed:06d>/ of the chunk), integer")
    resolution: int = Field(512, ge=64, le=4096, description="prepare's output side, pixels")
    margin: float = Field(0.05, ge=0.0, le=1.0, description="prepare's padding around the box, fraction of its longer side")


def char_cfg(joints_2d: dict[str, list[float]], size: int) -> str:
    """An AnimatedDrawings char_cfg.yaml (as JSON, which YAML reads) for {name: [x, y]} pixel joints."""
    from tasks.common.joints import JOINT_NAMES, PARENTS

    skel = [{"name": n, "loc": [float(v) for v in joints_2d[n]], "parent": PARENTS[n]} for n in JOINT_NAMES]
    return json.dumps({"width": size, "height": size, "skeleton": skel}, indent=1) + "\n"


def frame_to_prepared(verts, source_side: int, scale: float, offset: tuple[float, float], side: int):
    """Map (N, 3) generator front-frame vertices (unit = the source image side, origin its centre) to
    (N, 3) world coordinates of the prepared image (pixels, tasks.common.mesh_io), z centred on 0."""
    import numpy as np

    v = np.asarray(verts, np.float64)
    col = (v[:, 0] + 0.5) * source_side - 0.5  # generator pixels, centres at integers
    row = (0.5 - v[:, 1]) * source_side - 0.5
    col, row = col * scale + offset[0], row * scale + offset[1]  # prepare's SquareCrop.apply
    z = v[:, 2] * source_side * scale
    return np.stack([col + 0.5, side - row - 0.5, z - (z.min() + z.max()) / 2], 1)


def prepared_sdf(meta: dict, source_side: int, scale: float, offset: tuple[float, float], side: int,
                 zrange: tuple[float, float], zmid: float, pad: int = 3, band: float = 4.0):
    """The generator's blended SDF of the front pose on a tasks.shape.inflation.Grid over the prepared
    image (one cell per pixel, lines on pixel centres), z over `zrange` (pixels, after subtracting
    `zmid`); values in pixels, negative inside, capped at `band` pixels."""
    import numpy as np

    from tasks.shape.inflation import Grid, grid_lines
    from tasks.synth.biped_model import primitives
    from tasks.synth.sdf_render import compile_prims, sdf

    prims, boxes = compile_prims(primitives(meta["spec"]))
    w = meta["window"]
    centre, wside = np.asarray(w["center_world"], np.float64), float(w["side_world"])
    px = source_side * scale / wside  # prepared pixels per generator world unit
    xs = grid_lines(side, side, pad)
    zs = np.arange(np.floor(zrange[0]) - pad, np.ceil(zrange[1]) + pad + 1) + 0.5
    cap = np.float32(band / px)
    vals = np.empty((len(xs), len(xs), len(zs)), np.float32)
    for k, zk in enumerate(zs):  # one z slice at a time: (X * Y) points
        X, Y = np.meshgrid(xs, xs, indexing="ij")
        col = ((X - 0.5) - offset[0]) / scale
        row = ((side - Y - 0.5) - offset[1]) / scale
        frame = np.stack([(col + 0.5) / source_side - 0.5, 0.5 - (row + 0.5) / source_side,
                          np.full_like(X, (zk + zmid) / (source_side * scale))], -1).reshape(-1, 3)
        pts = (frame * wside + centre).astype(np.float32)
        cover = ((pts[:, None] >= boxes[None, :, 0] - cap) & (pts[:, None] <= boxes[None, :, 1] + cap)).all(-1)
        d, _ = sdf(prims, pts, cover, cap)
        vals[:, :, k] = (d * px).reshape(X.shape)
    return Grid(vals, (float(xs[0]), float(xs[0]), float(zs[0])), 1.0, side)


@task(params=SynthSeedParams, inputs=("data",), outputs=("drawing.png", "mask.png", "char_cfg.yaml", "sdf.npz",
                                                     "mesh.ply", "meta.json"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def synth_seed(ctx: TaskContext, params: SynthSeedParams, data: Path) -> None:
    """Copy one seed's front sheet, joints and views out of the chunk; write its mesh in the prepared frame."""
    from tasks.common.joints import JOINT_NAMES, joints_array
    from tasks.common.mesh_io import read_ply, write_ply
    from tasks.common.raster import read_mask, square_crop
    from tasks.image.prepare import crop_box

    src = Path(data) / f"{params.seed:06d}"
    if not (src / "meta.json").is_file():
        raise InputError(f"data: no character {params.seed:06d}/ in the synth_bipeds chunk; expected its seed range")
    meta = json.loads((src / "meta.json").read_text(encoding="utf-8"))
    if "views" not in meta or not (src / "mesh.ply").is_file():
        raise InputError(f"data: character {params.seed:06d} has no views or no mesh.ply; expected synth_bipeds "
                         "with views = true and mesh = true")
    size = int(meta["resolution"])
    for name in ("drawing.png", "mask.png"):
        shutil.copyfile(src / name, ctx.out / name)
    (ctx.out / "char_cfg.yaml").write_text(char_cfg(meta["joints"]["2d"], size), encoding="utf-8")
    mask = read_mask(src / "mask.png", "data mask")
    xy = joints_array({n: tuple(meta["joints"]["2d"][n]) for n in JOINT_NAMES})
    crop = square_crop(crop_box(mask, xy), params.margin, params.resolution)
    verts, faces, colors = read_ply(src / "mesh.ply", "data mesh")
    z = verts[:, 2] * size * crop.scale
    zmid = float(z.min() + z.max()) / 2
    write_ply(ctx.out / "mesh.ply", frame_to_prepared(verts, size, crop.scale, crop.offset, params.resolution),
              faces, colors)
    prepared_sdf(meta, size, crop.scale, crop.offset, params.resolution, (z.min() - zmid, z.max() - zmid),
                 zmid).save(ctx.out / "sdf.npz", "external")
    for view in meta["views"]:
        (ctx.out / "views" / view).mkdir(parents=True)
        for name in VIEW_FILES:
            shutil.copyfile(src / "views" / view / f"{name}.png", ctx.out / "views" / view / f"{name}.png")
    meta["prepared_crop"] = {"scale": crop.scale, "offset": list(crop.offset), "side": params.resolution}
    (ctx.out / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")
