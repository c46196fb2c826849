"""Paper Fig. ab3 (RIC vs plain convolutions on head-down frames) and the two-stage design vs one network (§3.4)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, spread, stack, write_figure

if TYPE_CHECKING:
    import numpy as np


def _frame(stylized: Path, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Frame `i` of a stylize output: (H, W, 3) uint8 over white and (H, W) bool alpha."""
    from tasks.common.raster import composite_over_white, read_rgba

    rgb, a = read_rgba(Path(stylized) / "frames" / f"{i:04d}_stylized.png", "stylized frame")
    return composite_over_white(rgb, a), a > 127


def _count(stylized: Path) -> int:
    return int(json.loads((Path(stylized) / "stylized.json").read_text())["count"])


def _box(alphas: list[np.ndarray], margin: int = 8) -> tuple[slice, slice]:
    """Rows and columns of the union of (H, W) bool `alphas`, grown by `margin` pixels (all when empty)."""
    import numpy as np

    union = np.logical_or.reduce(alphas)
    if not union.any():
        return slice(None), slice(None)
    ys, xs = np.nonzero(union)
    h, w = union.shape
    return (slice(max(0, ys.min() - margin), min(h, ys.max() + margin + 1)),
            slice(max(0, xs.min() - margin), min(w, xs.max() + margin + 1)))


def _rest(prepared: Path, stylized: Path) -> dict:
    """Masked PSNR/SSIM/L1 and stroke F1 of a stylised rest keyframe vs the drawing (the user study's measures)."""
    from tasks.common.raster import read_prepared
    from tasks.figures.study_measures import ink_level, rest_scores

    drawing, mask = read_prepared(prepared)
    return rest_scores(_frame(stylized, 0)[0], drawing, mask, ink_level(drawing, mask), 2.0)


class RicAblationParams(Params):
    """Layout of the ab3 figure."""

    height: int = Field(170, ge=32, le=1024, description="height of one panel, pixels")
    at: tuple[float, ...] = Field((0.375, 0.5, 0.625), description="frames shown, as fractions of the clip "
                                  "(a full roll over the clip: 0.5 is head-down), fractions")
    characters: tuple[str, ...] = Field((), description="row labels, names")
    ric: str = Field("inner", description="the RIC variant shown (train_texture `ric`), name")


@task(params=RicAblationParams, inputs=("prepared", "render", "plain", "ric", "plain_rest", "ric_rest"),
      outputs=("ab3_ric.png", "ab3_ric.md", "ab3_ric.json"),
      libraries=("numpy", "opencv-contrib-python-headless", "scikit-image", "scipy"))
def fig_ric_ablation(ctx: TaskContext, params: RicAblationParams, prepared: Path, render: Path, plain: Path,
                     ric: Path, plain_rest: Path, ric_rest: Path) -> None:
    """Write ab3_ric.png: per character the head-down render F, then O with plain convs + rot90 and with RIC."""
    import numpy as np

    from tasks.common.raster import read_prepared
    from tasks.figures.study_measures import ink_level, ink_share

    h, rows, doc = params.height, [], {"ric": params.ric, "at": list(params.at), "characters": {}}
    for k, (p, r, pl, ri, plr, rir) in enumerate(zip(*(members(x) for x in (prepared, render, plain, ric,
                                                                             plain_rest, ric_rest)))):
        name = params.characters[k] if k < len(params.characters) else str(k)
        n = _count(pl)
        ids = [min(n - 1, round(a * (n - 1))) for a in params.at]  # frame n - 1 ends the turn
        drawing, mask = read_prepared(p)
        level = ink_level(drawing, mask)
        base = ink_share(drawing, mask, level)
        box = _box([_frame(pl, i)[1] for i in ids])  # the frames' common box: larger panels, same scale
        rows.append(row([panel(drawing, "drawing", h)] + [panel(read_rgb(r / f"{i:04d}_color.png")[box],
                                                                f"F, frame {i}" if j == 0 else f"frame {i}", h)
                                                          for j, i in enumerate(ids)], name))
        doc["characters"][name] = {"frames": ids}
        for label, styl, rest in (("plain + rot90", pl, plr), (f"RIC {params.ric}", ri, rir)):
            got = [_frame(styl, i) for i in ids]
            shown = [panel(_frame(rest, 0)[0], f"{label}: rest", h)] + [panel(rgb[box], "", h) for rgb, _ in got]
            rows.append(row(shown, name))
            ratio = float(np.nanmean([ink_share(rgb, a, level) for rgb, a in got]) / base) if base else float("nan")
            doc["characters"][name][label] = {"rest": _rest(p, rest), "head_down_ink_ratio": round(ratio, 4)}
    (ctx.out / "ab3_ric.json").write_text(json.dumps(doc, indent=2) + "\n")
    pl, ri = "plain + rot90", f"RIC {params.ric}"
    nums = "; ".join(f"{c}: rest PSNR/SSIM {v[pl]['rest']['psnr']:.2f}/{v[pl]['rest']['ssim']:.3f} plain vs "
                     f"{v[ri]['rest']['psnr']:.2f}/{v[ri]['rest']['ssim']:.3f} RIC, head-down ink ratio "
                     f"{v[pl]['head_down_ink_ratio']:.2f} vs {v[ri]['head_down_ink_ratio']:.2f}"
                     for c, v in doc["characters"].items())
    title = f"ab3: plain convolutions + rot90 vs RIC ({params.ric}) on head-down frames"
    write_figure(ctx.out, "ab3_ric", stack(rows, title),
                 caption("the paper's `fig:ab3` (w/o vs w/ rotation-invariant convolutions, RIC, on head-down frames).",
                         "Each character plays a head-down clip (by default examples/motions/cartwheel.bvh, made "
                         "by tasks/motion/cartwheel.py: a full roll about the viewing axis), seen from the front; "
                         "shown are F and the "
                         "frames around the head-down moment, stylised by two pairs of U-Nets trained on the same "
                         "upright keyframe. The project's default is not the paper's plain baseline: its U_texture "
                         "has plain convolutions but is trained on patches turned by random multiples of 90° "
                         "(`rot90 = true`), which already addresses rotation by augmentation. The second pair has "
                         f"RIC convolutions in U_texture (`ric = \"{params.ric}\"`; U_outline, plain, retrained after "
                         "it), so the figure compares augmentation against RIC rather than nothing against RIC. "
                         f"Measured (`ab3_ric.json`): {nums}; the ink ratio is the share of the character's pixels "
                         "that are strokes in the head-down frames, over the drawing's share (1 = as much stroke "
                         "as the drawing).",
                         f"drawings {', '.join(params.characters)}; the head-down clip from the front camera."))


class TwoStageParams(Params):
    """Layout of the two-stage vs single-network figure."""

    height: int = Field(160, ge=32, le=1024, description="height of one panel, pixels")
    frames: int = Field(3, ge=1, le=8, description="frames taken evenly from each clip, count")
    characters: tuple[str, ...] = Field((), description="row labels, names")
    clips: tuple[str, ...] = Field((), description="labels of each character's clips after the rest pose, names")


@task(params=TwoStageParams, inputs=("prepared", "two_stage", "single"),
      outputs=("two_stage.png", "two_stage.md", "two_stage.json"),
      libraries=("numpy", "opencv-contrib-python-headless", "scikit-image", "scipy"))
def fig_two_stage(ctx: TaskContext, params: TwoStageParams, prepared: Path, two_stage: Path, single: Path) -> None:
    """Write two_stage.png: per character the rest keyframe and clip frames, U_texture + U_outline vs one U-Net."""
    import numpy as np

    from tasks.common.raster import read_prepared
    from tasks.figures.study_measures import ink_level, ink_share

    preps, twos, ones = members(prepared), members(two_stage), members(single)
    per = max(1, len(twos) // max(1, len(preps)))
    h, rows, doc = params.height, [], {"characters": {}}
    for k, p in enumerate(preps):
        name = params.characters[k] if k < len(params.characters) else str(k)
        drawing = panel(read_rgb(p / "drawing.png"), "drawing", h)
        dr, dmask = read_prepared(p)
        level = ink_level(dr, dmask)
        base = ink_share(dr, dmask, level)
        doc["characters"][name] = {}
        for label, styls in (("two-stage", twos[k * per:(k + 1) * per]), ("single net", ones[k * per:(k + 1) * per])):
            rest, alpha = _frame(styls[0], 0)
            panels = [drawing, panel(rest[_box([alpha])], f"{label}: rest", h)]
            for j, s in enumerate(styls[1:]):
                clip = params.clips[j] if j < len(params.clips) else f"clip {j}"
                got = [_frame(s, i) for i in spread(_count(s), params.frames)]
                box = _box([a for _, a in got])  # alpha is the render's mask: the same box for both variants
                panels += [panel(rgb[box], clip if m == 0 else "", h) for m, (rgb, _) in enumerate(got)]
            rows.append(row(panels, name))
            shares = [ink_share(*_frame(s, i), level) for s in styls[1:] for i in range(_count(s))]
            doc["characters"][name][label] = {**_rest(p, styls[0]),
                                              "clip_ink_ratio": round(float(np.nanmean(shares)) / base, 4)}
    (ctx.out / "two_stage.json").write_text(json.dumps(doc, indent=2) + "\n")
    nums = "; ".join(f"{c}: PSNR {v['two-stage']['psnr']:.2f} vs {v['single net']['psnr']:.2f} dB, SSIM "
                     f"{v['two-stage']['ssim']:.3f} vs {v['single net']['ssim']:.3f}, stroke F1 "
                     f"{v['two-stage']['stroke_f1']:.3f} vs {v['single net']['stroke_f1']:.3f}; ink ratio over "
                     f"the clips {v['two-stage']['clip_ink_ratio']:.2f} vs {v['single net']['clip_ink_ratio']:.2f}"
                     for c, v in doc["characters"].items())
    write_figure(ctx.out, "two_stage", stack(rows, "Two stages (U_texture then U_outline) vs a single network"),
                 caption("the paper's §3.4 argument for two stages (U_texture for the texture, then U_contour, "
                         "here U_outline, for the outlines) over one network.",
                         "Per character: the stylised rest keyframe and frames of one motion from the front and the "
                         "orbiting camera. Two-stage is the pipeline's own result; the single net is one U-Net of the "
                         "same size and training (train_outline with `source = \"render\"`) from (F + G_edge, G_mask, "
                         "G_pos) straight to the drawing with its outlines, applied per frame alone. Measured, "
                         "two-stage "
                         f"vs single (`two_stage.json`): {nums}. PSNR, SSIM and stroke F1 compare the rest keyframe "
                         "with the drawing inside its mask; that keyframe is the one both nets were trained on, so "
                         "these numbers reward fitting it and say nothing about new poses or views, which have no "
                         "ground truth here. The ink ratio is the share of the character's pixels that are strokes "
                         "in every frame of the clips, over the drawing's share (1 = as much stroke as the "
                         "drawing; above 1, strokes are painted where the drawing has fill).",
                         f"drawings {', '.join(params.characters)}; clips {', '.join(params.clips)}."))
