"""stylize: full-frame inference of both U-Nets on every rendered frame (paper §3.4).

Inputs: `frames` = a render output directory (frames.json + N frames, tasks.common.frames layout);
`texture`, `outline` = the train_texture and train_outline outputs. For frame i it writes
frames/{i:04d}_texture.png (O' = U_texture(F, G_mask, G_pos), RGB) and frames/{i:04d}_stylized.png
(O = U_outline(O' + G_edge, G_mask, G_pos), RGBA, alpha = the frame mask grown by `alpha_grow`
pixels), plus stylized.json {count, size, fps}. With `strokes` (an outline_stroke output), O's outlines
are gated by G_edge (tasks.style.outline_stroke): the drawing's stroke is laid along every edge, half of
it beyond the silhouette (the alpha grows with it, anti-aliased), and dark paint far from any edge
is taken back to O'. Frames go through the nets `batch` at a time, in clip
order; with `temporal` > 0 each O is blended with the previous frame's along the surface
(tasks.style.temporal), away from G_edge, so texture strokes stay put instead of shimmering.
Without `texture`, `outline` must be a single network (train_outline `source = "render"`): O' = F.
"""

from __future__ import annotations

import json
from pathlib import Path

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task


class StylizeParams(Params):
    """Inference settings."""

    batch: int = Field(1, ge=1, description="frames per network pass (one: the tightest box; 0.30 against 0.38-0.41 s "
                       "per 640² frame for two), count")
    bf16: bool = Field(False, description="bfloat16 autocast for the network passes (~2x faster with AMX, 7-10x slower "
                                           "without native bf16), flag")
    crop: bool = Field(True, description="run the nets' lean graph on the box of each batch's masks grown by their "
                       "receptive radius (the full frames' pixels under the alpha to ~3e-6; outside it O' is F), flag")
    temporal: float = Field(0.7, ge=0, lt=1, description="share of the previous stabilised frame blended into "
                            "each pixel of O at the same surface point (0 = every frame alone), fraction")
    temporal_band: int = Field(2, ge=0, description="pixels within this distance of G_edge (either frame) keep the "
                               "nets' own stroke, which depends on the view, pixels")
    temporal_tol: float = Field(1.0, gt=0, description="largest rest-pose distance of a surface-point match, "
                                "pixels of the drawing")
    alpha_grow: int = Field(0, ge=0, description="dilate the frame mask by this much for the alpha of O (strokes "
                                                  "overhang the silhouette), pixels")
    outline: float = Field(0.5, ge=0, le=1, description="share of the drawing's stroke colour laid along G_edge on "
                           "the body where the nets left it out (beyond the silhouette it is laid whole; needs the "
                           "`strokes` input), fraction")
    false_ink: bool = Field(True, description="take back to O' the paint O darkens farther than a stroke from any "
                            "G_edge (needs `strokes`), flag")


def stylize_frames(tex, outl, frames: list, bf16: bool = False, batch: int = 2, crop: int | None = None):
    """Run both nets on a list of tasks.common.frames.Frame; returns (O' list, O list) of (R, R, 3) uint8.

    `crop` (pixels kept around the masks' box, or None for full frames through the reference graph):
    see tasks.style.unet_window.window_passes.
    `tex` None: `outl` is a single network reading F (O' = F)."""
    import numpy as np

    from tasks.style.style_net import receptive_radius
    from tasks.style.style_training import infer, overlay_edges, texture_input, to_uint8
    from tasks.style.unet_window import stylize_window

    def run(net, rgb, keep):
        x = np.stack([texture_input(c, f.mask, f.pos) for c, f in zip(rgb, frames)])
        if crop is None:
            return to_uint8(infer(net, x, batch=batch, bf16=bf16))
        return stylize_window(net, x, np.stack(rgb), batch=batch, bf16=bf16, crop=keep)

    rgb = [f.color for f in frames]
    # U_outline reads O' up to its own reach beyond the box it keeps: O' must be exact that far too
    o1 = np.stack(rgb) if tex is None else run(tex, rgb, None if crop is None else crop + receptive_radius(outl.config))
    o2 = run(outl, [overlay_edges(o, f.edge) for o, f in zip(o1, frames)], crop)  # U_outline reads O' + G_edge
    return list(o1), list(o2)


def _single(outline: Path) -> bool:
    """Whether `outline` (a train_outline output) is a single network trained on F (source = "render")."""
    doc = Path(outline) / "train.json"
    return doc.is_file() and json.loads(doc.read_text()).get("source") == "render"


@task(params=StylizeParams, inputs=("frames", "outline"), optional=("texture", "strokes"), outputs=("stylized.json",),
      libraries=("torch", "numpy", "opencv-contrib-python-headless"))
def stylize(ctx: TaskContext, params: StylizeParams, frames: Path, texture: Path | None, outline: Path,
            strokes: Path | None = None) -> None:
    """Stylise every frame of `frames` with the trained U_texture and U_outline, their outlines gated by G_edge
    with the drawing's stroke (`strokes`, an outline_stroke output); write PNGs and stylized.json."""
    import cv2
    import numpy as np

    from tasks.common.frames import read_frame, read_index, rest_points, write_fast_png
    from tasks.style.outline_stroke import box, lay_stroke, read_stroke, remove_false_ink
    from tasks.style.style_net import warn_bf16
    from tasks.style.style_training import load_weights
    from tasks.style.temporal import stabilise

    warn_bf16(ctx.warn, params.bf16)

    index = read_index(Path(frames))
    count = int(index["count"])
    depth_scale = float(index.get("depth_scale", 1.0))  # read frames.json once, not per frame
    side = float(index.get("drawing_side", index["size"]))
    memory = None
    single = _single(outline)
    if (texture is None) != single:
        raise InputError(f"texture: {'missing' if texture is None else 'given'}, but outline was trained with "
                         f"source = {'render' if single else 'texture'}; expected a texture net exactly "
                         "for the two stages")
    tex = None if texture is None else load_weights(texture, "texture")
    outl = load_weights(outline, "outline")
    stroke = read_stroke(strokes)
    out = ctx.out / "frames"
    out.mkdir(parents=True, exist_ok=True)
    starts = range(0, count, params.batch)
    kernel = np.ones((2 * params.alpha_grow + 1,) * 2, np.uint8)
    for s in ctx.progress(starts, total=len(starts), label="stylize"):
        ids = list(range(s, min(count, s + params.batch)))
        got = [read_frame(Path(frames), i, depth_scale) for i in ids]
        o1, o2 = stylize_frames(tex, outl, got, params.bf16, params.batch, params.alpha_grow if params.crop else None)
        for i, f, a, b in zip(ids, got, o1, o2):
            if stroke is not None:
                win = box(f.mask, f.edge, stroke)  # the gate's reach: outside it nothing changes
            if stroke is not None and params.false_ink:  # before the blend, which steadies what it leaves
                b = b.copy()
                b[win] = remove_false_ink(b[win], a[win], f.edge[win], f.mask[win], f.rest_z[win], stroke)
            if params.temporal:
                b, memory = stabilise(b, rest_points(f) * side, f.mask, f.edge, memory, params.temporal,
                                      params.temporal_tol, params.temporal_band)
            if stroke is not None:  # after it: outlines belong to the view, not to the surface
                alpha = f.mask.astype(np.uint8) * 255
                b = b.copy()
                b[win], alpha[win] = lay_stroke(b[win], f.edge[win], f.mask[win], stroke, params.outline)
            else:
                alpha = f.mask.astype(np.uint8) * 255
            if params.alpha_grow:
                alpha = cv2.dilate(alpha, kernel)
            write_fast_png(out / f"{i:04d}_texture.png", a)
            write_fast_png(out / f"{i:04d}_stylized.png", np.dstack([b, alpha]))
    doc = {"count": count, "size": int(index["size"]), "fps": float(index["fps"])}
    (ctx.out / "stylized.json").write_text(json.dumps(doc, indent=2) + "\n")
