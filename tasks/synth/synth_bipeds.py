"""Synthesise contour-mask training data (paper §3.1): random cartoon bipeds drawn with child-like strokes.

DrawingSpinUp trains its FFC-ResNet on front renders of 3DBiCar characters with added contour lines;
we have no such set, so each seed is a procedural character (sampled by tasks.synth.biped_spec, built
by tasks.synth.biped_model) rendered front-on by sphere tracing (tasks.synth.sdf_render), whose
contour centre lines are stroked on paper (tasks.synth.contour_strokes). Per seed directory (<seed:06d>/):

  drawing.png     RGB: character + contour strokes on paper (network input I)
  mask.png        0/255: M = silhouette ∪ stroke footprint (network input)
  contour.png     0/255: M_c = stroke footprint (target)
  clean.png       RGB: the same sheet without strokes (ideal inpainting result)
  albedo.png      RGB: part colours + interior texture, white off the character; pass THIS as the
                  first argument of contour_strokes.draw_contour_strokes(albedo, silhouette, edges, rng)
                  to re-stroke the character on a fresh paper
  silhouette.png  0/255: the character alone;  edges.png  0/255: contour centre lines E (1 px)
  interior.png    0/255: interior texture lines (mouths, doodles): texture, never contour
  pen.png         0/255: centre lines of interior linework drawn with the contour's own pen (faces,
                  seams, belts, buttons, hems: tasks.synth.pen_lines; with `filled`, the outlines of
                  filled mouths, eyes, pockets...: tasks.synth.pen_fills, whose colour is in
                  albedo.png), stroked but never labelled;
                  pass it as draw_contour_strokes(..., pen=pen.png > 0) when re-stroking
  depth.npy       float32 (H, W): 1 - z in the front frame (image sides), +inf off the character
  normal.png      RGB (n + 1) / 2 · 255 in the front frame, black off;  parts.png  part ids, 0 = none
  meta.json       seed, sampled spec, stroke style, joints (2D pixels + 3D front frame), windows
  mesh.ply        (mesh=True) marching cubes with vertex colours, front frame
  views/<name>/   (views=True) az045, az090, az180, pose_arms_up, pose_step: drawing, mask, contour,
                  albedo, silhouette, edges; same stroke style as the front, each view windowed alone

Front frame: x right, y up, z towards the camera, origin the image centre, unit = the image side
(resolution pixels). Every file of a seed depends only on the seed and the parameters.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import write_png

if TYPE_CHECKING:
    import numpy as np

VIEWS = (("az045", "front", 45.0), ("az090", "front", 90.0), ("az180", "front", 180.0),
         ("pose_arms_up", "arms_up", 0.0), ("pose_step", "step", 0.0))
MESH_FRAME = "spinup synth_bipeds; frame: x right, y up, z to camera, unit = front image side"  # mesh.ply's comment


class SynthBipedsParams(Params):
    """Which seeds to synthesise and how big; defaults give 16 front views at 512 px."""

    start: int = Field(0, ge=0, description="first seed, integer")
    count: int = Field(16, ge=1, le=10000, description="number of characters (seeds start..start+count-1), count")
    resolution: int = Field(512, ge=64, le=2048, description="side of the square renders, pixels")
    views: bool = Field(False, description="also render side/back views and two other poses")
    mesh: bool = Field(False, description="also write mesh.ply")
    mesh_resolution: int = Field(128, ge=32, le=512, description="marching-cubes cells along the longest side, count")
    margin: float = Field(
        0.05, ge=0.0, le=0.5, description="padding around the character's box, fraction of its longer side"
    )
    pen: float = Field(0.85, ge=0.0, le=1.0, description="chance that a character gets interior linework drawn "
                       "with the outline's pen (faces, seams, belts...; 0 = the data before issue 12), fraction")
    occlude: float = Field(0.0, ge=0.0, le=1.0, description="chance that a character is posed with a forearm across "
                           "the body or a leg over the other (occlusion contours inside the silhouette; 0 = as "
                           "before), fraction")
    sketchy: float = Field(0.0, ge=0.0, le=1.0, description="chance that a character's outline is traced 2-3 "
                           "times with a thin, straying line (0 = as before), fraction")
    spill: float = Field(0.0, ge=0.0, le=1.0, description="chance that a character's colouring runs 2-10 px out "
                         "past its outline, so the outline lies inside the mask (0 = as before), fraction")
    filled: float = Field(0.0, ge=0.0, le=1.0, description="chance that a character gets filled closed shapes "
                          "drawn with the outline's pen round crayon colour (open mouths, coloured eyes, cheeks, "
                          "pockets, patches, shirt symbols, buttons; labelled not contour; 0 = as before), fraction")


def _rng(seed: int, *key: int) -> np.random.Generator:
    """A generator for one seed's purpose `key`, independent of the chunk that runs it."""
    import numpy as np

    return np.random.default_rng([int(seed), *key])


def _r(x: Any, nd: int = 6) -> Any:
    """Round floats (recursively) so that meta.json is short and stable."""
    if isinstance(x, float):
        return round(x, nd)
    if isinstance(x, dict):
        return {k: _r(v, nd) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_r(v, nd) for v in x]
    return x


def draw_view(spec: dict, pose: str, azimuth: float, resolution: int, margin: float, style, rng,
              pen_rng=None, pen: float = 0.0, fill_rng=None, filled: float = 0.0):
    """Render one view and stroke it (with interior pen linework drawn from `pen_rng` with chance
    `pen`, filled outlined shapes from `fill_rng` with chance `filled`); returns (View with the
    fills in its albedo, (H, W) edges, Sheet, (H, W) pen centre lines)."""
    import dataclasses

    import numpy as np

    from tasks.synth.biped_model import primitives
    from tasks.synth.contour_strokes import contour_lines, stroke_sheet
    from tasks.synth.pen_lines import pen_lines
    from tasks.synth.sdf_render import render

    prims = primitives(spec, pose, azimuth)
    view = render(prims, resolution, margin)
    edges = contour_lines(view.depth, view.normal, view.part, view.silhouette)
    lines = np.zeros_like(edges)
    names = {int(q.part): q.name for q in prims}
    face = False
    if filled > 0 and fill_rng is not None:
        from tasks.synth.pen_fills import pen_fills

        # Into the albedo, before the strokes: albedo.png then carries the fills into every re-stroking.
        fills, albedo, face = pen_fills(view.part, names, view.silhouette, view.albedo, fill_rng, filled)
        view = dataclasses.replace(view, albedo=albedo)
        lines = fills & ~edges
    if pen > 0 and pen_rng is not None:
        lines |= pen_lines(view.part, names, view.silhouette, pen_rng, pen, face=not face) & ~edges
    return view, edges, stroke_sheet(view.albedo, view.silhouette, edges, rng, style, pen=lines), lines


def _joints(spec: dict, pose: str, fit, resolution: int) -> dict[str, Any]:
    """Joints of the front-azimuth view `fit`: 2D pixels of its image and 3D front-frame coordinates."""
    import numpy as np

    from tasks.synth.biped_model import skeleton

    j = skeleton(spec, pose)
    names = list(j)
    w = np.array([j[n] for n in names])
    px, fr = fit.to_pixels(w, resolution), fit.to_frame(w)
    return {"2d": {n: _r(px[i].tolist(), 3) for i, n in enumerate(names)},
            "3d": {n: _r(fr[i].tolist(), 6) for i, n in enumerate(names)}}


def synth_one(out: Path, seed: int, p: SynthBipedsParams) -> None:
    """Write every file of character `seed` into directory `out`."""
    import numpy as np

    from tasks.common.mesh_io import write_ply
    from tasks.synth.biped_model import primitives
    from tasks.synth.biped_spec import sample_character, sample_occlusion
    from tasks.synth.contour_strokes import sample_style
    from tasks.synth.sdf_render import mesh, view_meta

    out.mkdir(parents=True, exist_ok=True)
    R = p.resolution
    spec = sample_character(seed)
    if p.occlude > 0:
        spec = sample_occlusion(spec, _rng(seed, 5), p.occlude)
    style = sample_style(_rng(seed, 1), R, p.sketchy, p.spill)
    view, edges, sheet, pen = draw_view(spec, "front", 0.0, R, p.margin, style, _rng(seed, 2), _rng(seed, 4), p.pen,
                                        _rng(seed, 6), p.filled)
    if p.pen > 0 or p.filled > 0:
        write_png(out / "pen.png", pen)
    for name, img in (("drawing", sheet.drawing), ("mask", sheet.mask), ("contour", sheet.contour),
                      ("clean", sheet.clean), ("albedo", view.albedo), ("silhouette", view.silhouette),
                      ("edges", edges), ("interior", view.interior), ("parts", view.part)):
        write_png(out / f"{name}.png", img)
    nrm = np.where(view.silhouette[:, :, None], np.rint((view.normal + 1) * 127.5), 0).astype(np.uint8)
    write_png(out / "normal.png", nrm)
    np.save(out / "depth.npy", view.depth.astype(np.float32))
    prims = primitives(spec)
    meta: dict[str, Any] = {
        "seed": int(seed), "resolution": R, "spec": _r(spec), "style": style.meta(),
        "stroke": {"thickness_px": round(style.width, 4), "color": list(style.color), "medium": style.medium},
        "joints": _joints(spec, "front", view.fit, R), "window": view_meta(view.fit, R),
        "parts": {str(q.part): q.name for q in prims},
        "frame": "x right, y up, z towards the camera; origin image centre; unit = image side (resolution px); "
                 "pixel col = (x + 0.5) * R - 0.5, row = (0.5 - y) * R - 0.5; depth.npy = 1 - z",
        "restroke": "contour_strokes.draw_contour_strokes(albedo.png, silhouette.png > 0, edges.png > 0, rng"
                    + (", pen=pen.png > 0)" if p.pen > 0 or p.filled > 0 else ")"),
        "contour_fraction_of_mask": round(float(sheet.contour.sum() / max(sheet.mask.sum(), 1)), 6),
    }
    if p.views:
        meta["views"] = {}
        for i, (name, pose, az) in enumerate(VIEWS):
            v, e, s, _ = draw_view(spec, pose, az, R, p.margin, style, _rng(seed, 3, i))
            d = out / "views" / name
            d.mkdir(parents=True, exist_ok=True)
            for fn, img in (("drawing", s.drawing), ("mask", s.mask), ("contour", s.contour), ("albedo", v.albedo),
                            ("silhouette", v.silhouette), ("edges", e)):
                write_png(d / f"{fn}.png", img)
            vm = {"pose": pose, "azimuth_deg": az, "window": view_meta(v.fit, R)}
            if az == 0.0:
                vm["joints"] = _joints(spec, pose, v.fit, R)
            meta["views"][name] = vm
    if p.mesh:
        verts, faces, cols = mesh(prims, view.fit, p.mesh_resolution)
        write_ply(out / "mesh.ply", verts, faces, cols, comment=MESH_FRAME)
        meta["mesh"] = {"vertices": int(len(verts)), "faces": int(len(faces)), "grid": p.mesh_resolution}
    (out / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")


@task(params=SynthBipedsParams, inputs=(), outputs=("index.json",),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless"))
def synth_bipeds(ctx: TaskContext, params: SynthBipedsParams) -> None:
    """Write characters start..start+count-1 and index.json into ctx.out."""
    seeds = list(range(params.start, params.start + params.count))
    for seed in ctx.progress(seeds, label="bipeds"):
        synth_one(ctx.out / f"{seed:06d}", seed, params)
    doc = {"seeds": seeds, "resolution": params.resolution, "version": 1}
    (ctx.out / "index.json").write_text(json.dumps(doc, sort_keys=True) + "\n", encoding="utf-8")
