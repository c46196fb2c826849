"""train_style_prior: one U_texture or U_outline trained on many characters' keyframe pairs, the style prior.

Per-character training (train_texture, train_outline) starts from these weights instead of from
zero, and `preset = "preview"` keeps them as they are. The pairs are the rest keyframes of synthetic
characters run through the normal chain (workflows.style_novel, target `prior`): F, G_mask, G_pos
(and G_edge) against the character's contour-free drawing (texture) or its drawing (outline).

Inputs (lists, one entry per character, in the same order): `keyframes` (render outputs, frame 0
= the rest front view), `targets` (inpaint outputs for "texture", prepare outputs for "outline");
`texture` (the texture prior, for "outline": it makes each pair's O' as fine-tuning will see it).
The pairs are laid side by side on one canvas, `GAP` pixels of background apart so no patch straddles
two characters, and trained as one pair by tasks.style.style_training.train_patches.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, TaskContext, task
from tasks.style.train_texture import StyleTrainParams

if TYPE_CHECKING:
    import numpy as np

PREVIEW = 3  # characters shown in preview.png
GAP = 40  # background between two characters' pairs on the canvas: more than a patch, pixels


class StylePriorParams(StyleTrainParams):
    """The prior's net (the per-character defaults) and its longer training."""

    role: Literal["texture", "outline"] = Field("texture", description="which net: U_texture or U_outline, name")
    steps: int = Field(6000, ge=1, description="optimiser steps (early stopping may end sooner), count")
    patience: int = Field(10, ge=1, description="evaluations without improvement before stopping, count")
    eval_every: int = Field(200, ge=1, description="steps between held-out evaluations, count")
    scales: tuple[int, ...] = Field((1, 2), min_length=1, description="each pair also enlarged by these factors, "
                                    "so one prior serves 256- and 512-pixel characters, ratio")


def enlarge(x: np.ndarray, y: np.ndarray, m: np.ndarray, k: int):
    """Scale a (C, H, W) guidance, (3, H, W) target and (H, W) bool mask by integer `k`: colours and G_pos
    bilinear, the mask channel and `m` nearest."""
    import cv2
    import numpy as np

    if k == 1:
        return x, y, m
    size = (x.shape[2] * k, x.shape[1] * k)
    up = lambda a, f: cv2.resize(np.ascontiguousarray(a.transpose(1, 2, 0)), size, interpolation=f)  # noqa: E731
    gx = up(x, cv2.INTER_LINEAR).transpose(2, 0, 1)
    gx[3] = up(x[3:4], cv2.INTER_NEAREST)
    gm = cv2.resize(m.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    return np.ascontiguousarray(gx), np.ascontiguousarray(up(y, cv2.INTER_LINEAR).transpose(2, 0, 1)), gm


def side_by_side(pairs: list[tuple[np.ndarray, np.ndarray, np.ndarray]]):
    """Lay (C, H, W) guidance, (3, H, W) target and (H, W) bool centre mask of each pair side by side;
    returns (C, H*, W*) guidance, (3, H*, W*) target, (N, 2) centres. Background guidance is the render's
    (white, mask 0, pos 0), background target white."""
    import numpy as np

    from tasks.style.style_training import patch_centres

    h = max(x.shape[1] for x, _, _ in pairs)
    xs, ys, ms = [], [], []
    for x, y, m in pairs:
        pad = ((0, 0), (0, h - x.shape[1]), (0, GAP))
        xb = np.pad(x, pad)
        xb[:3, :, x.shape[2]:] = 1.0  # white RGB beyond the frame
        xb[:3, x.shape[1]:, :] = 1.0
        yb = np.pad(y, pad, constant_values=1.0)
        xs.append(xb)
        ys.append(yb)
        ms.append(np.pad(m, ((0, h - m.shape[0]), (0, GAP))))
    centres = patch_centres(np.concatenate(ms, 1))
    return np.concatenate(xs, 2), np.concatenate(ys, 2), centres


@task(params=StylePriorParams, inputs=("keyframes", "targets"), optional=("texture",),
      outputs=("weights.pt", "train.json", "preview.png"), libraries=("torch", "numpy", "scipy",
                                                                      "opencv-contrib-python-headless"))
def train_style_prior(ctx: TaskContext, params: StylePriorParams, keyframes: Path, targets: Path,
                      texture: Path | None = None) -> None:
    """Train the `role` net on every character's keyframe pair; write weights, report and a preview of the first."""
    import numpy as np

    from tasks.common.raster import read_prepared, read_rgba, write_png
    from tasks.style.style_training import (
        infer,
        load_weights,
        outline_input,
        prepare_for_inference,
        save_weights,
        texture_input,
        to_signed,
        to_uint8,
        train_patches,
    )
    from tasks.style.train_texture import check_size, read_keyframe

    runs = [sorted(Path(d).iterdir(), key=lambda p: int(p.name)) for d in (keyframes, targets)]
    if len(runs[0]) != len(runs[1]) or not runs[0]:
        raise InputError(f"train_style_prior: {len(runs[0])} keyframes and {len(runs[1])} targets; "
                         "expected one target per keyframe, at least one")
    if (texture is None) != (params.role == "texture"):
        raise InputError(f"texture: {'missing' if texture is None else 'given'} for role {params.role!r}; "
                         "expected the texture prior exactly for the outline prior")
    tex = None if texture is None else load_weights(texture, "texture")
    pairs = []
    for key, tgt in zip(*runs):
        frame = read_keyframe(key)
        if params.role == "texture":
            target, _ = read_rgba(tgt / "inpainted.png", "inpainted.png")
            check_size(target, frame, "inpainted.png")
            pairs.append((texture_input(frame.color, frame.mask, frame.pos), to_signed(target), frame.mask))
        else:
            drawing, dmask = read_prepared(tgt)
            check_size(drawing, frame, "drawing.png")
            o1 = to_uint8(infer(tex, texture_input(frame.color, frame.mask, frame.pos)))
            pairs.append((outline_input(o1, frame.edge, frame.mask, frame.pos), to_signed(drawing),
                          frame.mask | dmask))
    x, y, centres = side_by_side([enlarge(*p, k) for k in params.scales for p in pairs])
    model, report = train_patches(params.net_config(x.shape[0]), x, y, centres, params.train_settings(),
                                  progress=ctx.progress, log=lambda p: print(json.dumps(p), flush=True))
    save_weights(ctx.out / "weights.pt", model)
    report["characters"] = len(pairs)
    (ctx.out / "train.json").write_text(json.dumps(report, indent=2) + "\n")
    rows = []
    for gx, gy, _ in pairs[:PREVIEW]:  # guidance | prior's output | target, one row per character
        o = to_uint8(infer(prepare_for_inference(model), gx))
        rows.append(np.concatenate([to_uint8(gx[:3]), o, to_uint8(gy)], 1))
    write_png(ctx.out / "preview.png", np.concatenate(rows, 0))
