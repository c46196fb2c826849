"""Evaluate the geometry stages on synthetic characters with ground-truth meshes (paper §3.2).

For every seed of the given synth_bipeds outputs (written with mesh=True): run coarse_shape,
cut (off and on) and thin at the given params on the character's drawing, mask and clean image,
then measure silhouette IoU of the front render vs the mask, watertightness, Chamfer distance to
the ground-truth mesh, and the thickness error of thin parts before and after thinning.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

from spinup.task import Field, Params, TaskContext, task


class EvalGeometryParams(Params):
    """Which variants to score; geometry settings come from the stages' own defaults."""

    theta2: float = Field(6.0, gt=0, description="D at or below which a part counts as thin, pixels at 512²")


def _gt_mesh(sample: Path, side: int):
    import numpy as np

    from tasks.common.mesh_io import read_ply

    v, f, _ = read_ply(sample / "mesh.ply")  # generator frame: origin at the image centre, 1 = one side
    return np.column_stack([(v[:, 0] + 0.5) * side, (v[:, 1] + 0.5) * side, v[:, 2] * side]), f


def _centre_z(v, ref):
    v = v.copy()
    v[:, 2] += (ref[:, 2].min() + ref[:, 2].max() - v[:, 2].min() - v[:, 2].max()) / 2
    return v


def score_sample(sample: Path, work: Path, theta2: float = 6.0) -> dict:
    """Run the geometry stages on one synthetic character under `work`; return its metrics."""
    import shutil

    import cv2

    from tasks.common.mesh_io import read_ply
    from tasks.common.scores import iou
    from tasks.evaluation.geometry_metrics import (
        chamfer,
        front_silhouette,
        thickness_error,
        thickness_map,
        thin_parts,
        topology,
    )
    from tasks.shape.coarse_shape import CoarseShapeParams, coarse_shape
    from tasks.shape.cut import CutParams, cut
    from tasks.shape.thin import ThinParams, thin

    prep, inp = work / "prepared", work / "inpainted"
    prep.mkdir(parents=True)
    inp.mkdir()
    for name in ("drawing.png", "mask.png"):
        shutil.copyfile(sample / name, prep / name)
    shutil.copyfile(sample / "clean.png", inp / "inpainted.png")  # the ideal contour removal
    mask = cv2.imread(str(sample / "mask.png"), 0) > 127
    side = mask.shape[0]
    gv, gf = _gt_mesh(sample, side)
    gthick = thickness_map(gv, gf, side)
    thin_px = thin_parts(mask, theta2 * side / 512)
    height = float(gv[:, 1].max() - gv[:, 1].min())
    dirs = {k: work / k for k in ("shape", "nocut", "cut", "thin")}
    for d in dirs.values():
        d.mkdir()
    t = time.perf_counter()
    coarse_shape(TaskContext(out=dirs["shape"]), CoarseShapeParams(), prepared=prep, inpainted=inp)
    cut(TaskContext(out=dirs["nocut"]), CutParams(enabled=False), prepared=prep, shape=dirs["shape"])
    cut(TaskContext(out=dirs["cut"]), CutParams(), prepared=prep, shape=dirs["shape"])
    thin(TaskContext(out=dirs["thin"]), ThinParams(), prepared=prep, mesh=dirs["cut"])
    out = {"seconds": time.perf_counter() - t}
    for var in ("nocut", "cut", "thin"):
        v, f, _ = read_ply(dirs[var] / "mesh.ply")
        ch = chamfer(_centre_z(v, gv), f, gv, gf)["chamfer"]
        out[var] = {"iou": iou(front_silhouette(v, f, side), mask), "watertight": bool(topology(v, f).ok),
                    "chamfer_px": ch, "chamfer_pct_height": 100 * ch / height,
                    "thin_mae_px": thickness_error(thickness_map(v, f, side), gthick, thin_px)["mae"]}
    return out


@task(params=EvalGeometryParams, inputs=("data",), outputs=("metrics.json",),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless", "libigl", "pymeshlab"))
def eval_geometry(ctx: TaskContext, params: EvalGeometryParams, data: Path) -> None:
    """Write per-seed and mean geometry metrics over every synthetic character in `data`."""
    import shutil

    import numpy as np

    from tasks.synth.samples import synth_samples

    rows = {}
    for sample in ctx.progress(synth_samples(data), label="characters"):
        rows[sample.name] = score_sample(sample, ctx.out / "work" / sample.name, params.theta2)
    shutil.rmtree(ctx.out / "work")
    mean = {var: {k: float(np.nanmean([r[var][k] for r in rows.values()])) for k in rows[next(iter(rows))][var]}
            for var in ("nocut", "cut", "thin")}
    doc = {"count": len(rows), "mean": mean, "seconds_per_character": float(np.mean([r["seconds"] for r in rows.values()])),
           "per_seed": rows}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
