"""train_outline: U_outline(O' + G_edge, G_mask, G_pos) → O, trained on one keyframe against the drawing (§3.4).

U_outline (paper: U_contour) re-draws the drawing's outlines along the current silhouette; in this
project "contour" names only the detected contour lines M_c (contour_mask, train_contour).

Inputs: `keyframe` = render directory whose frame 0 is the rest-pose front render; `prepared` = the
prepare output (drawing.png = the drawing I with its contours, mask.png); `texture` = the
train_texture output (its U_texture gives O' of the keyframe, as at inference); optional `vgg`.

Training patches centre on the keyframe mask ∪ the drawing's mask (strokes overhang the render's
silhouette), dilated by 7×7. Outputs: weights.pt, train.json, preview.png (O'+G_edge | O | I).

With `overlap`, the keyframe pair also appears composited over its own 90°-clockwise copy, beside
the plain pair (the authors' stage-2 augmentation, `cat_img` in their training/custom_transforms.py):
the front copy's outline then lies over the rotated copy's body, so the net learns to draw an
occlusion outline over texture (an arm across the chest), which a single upright keyframe never shows.

With `source = "render"` there is no `texture` input and the net reads the flat render F in place of
O': one U-Net from (F + G_edge, G_mask, G_pos) straight to the drawing, the single-network
alternative the paper's two-stage design is argued against (stylize then runs it alone, O' = F);
train.json then also says `"source": "render"`.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, TaskContext, task
from tasks.style.style_training import patch_centres
from tasks.style.train_texture import PAPER_COMMON, StyleTrainParams, check_size, read_keyframe, run_training


class TrainOutlineParams(StyleTrainParams):
    """U_outline settings (plain convs in the authors' net too)."""

    overlap: bool = Field(False, description="also train on the keyframe composited over its 90°-rotated copy "
                          "(the authors' stage-2 augmentation), flag")
    source: Literal["texture", "render"] = Field("texture", description="what the net reads as its image: "
                                                 "U_texture's O' (the paper's two stages) or the flat render F "
                                                 "(a single network, no `texture` input), name")


def over_rotated(img: np.ndarray, alpha: np.ndarray) -> np.ndarray:
    """Composite (C, H, W) `img` (opaque where (H, W) bool `alpha`) over its 90°-clockwise copy; (C, H, W).

    Where neither copy covers a pixel the original's background stays."""
    import numpy as np

    rot, rot_alpha = np.rot90(img, -1, axes=(1, 2)), np.rot90(alpha, -1)
    return np.where(alpha[None], img, np.where(rot_alpha[None], rot, img)).astype(img.dtype)


def with_overlap(x: np.ndarray, y: np.ndarray, mask: np.ndarray, target_mask: np.ndarray, centres: np.ndarray):
    """Put the over-rotated pair right of the plain one: (C, H, 2W) guidance, (3, H, 2W) target, centres (N', 2).

    `mask` (H, W) is the render's (it covers the guidance), `target_mask` the drawing's strokes ∪ it."""
    import numpy as np

    h, w = mask.shape
    if h != w:
        raise InputError(f"keyframe: {w}x{h}; overlap training rotates the frame by 90°, expected a square one")
    gx = over_rotated(x, mask)
    gy = over_rotated(y, target_mask)
    both = mask | np.rot90(mask, -1) | target_mask | np.rot90(target_mask, -1)
    extra = patch_centres(both)
    return (np.concatenate([x, gx], 2), np.concatenate([y, gy], 2),
            np.concatenate([centres, extra + np.array([0, w])], 0))


if TYPE_CHECKING:
    import numpy as np

PAPER_OUTLINE = dict(PAPER_COMMON, ric="none", overlap=True)  # the authors' settings: TrainOutlineParams(**PAPER_OUTLINE)


@task(params=TrainOutlineParams, inputs=("keyframe", "prepared"), optional=("texture", "vgg", "prior"),
      outputs=("weights.pt", "train.json", "preview.png"), libraries=("torch", "numpy", "scipy",
                                                                      "opencv-contrib-python-headless"))
def train_outline(ctx: TaskContext, params: TrainOutlineParams, keyframe: Path, prepared: Path,
                  texture: Path | None = None, vgg: Path | None = None, prior: Path | None = None) -> None:
    """Train U_outline on keyframe frame 0: (U_texture(F) + G_edge, G_mask, G_pos) → drawing.png.

    With `source = "render"` the image it reads is F itself (one network, no texture stage)."""
    import numpy as np

    from tasks.common.raster import read_prepared
    from tasks.style.style_training import (
        infer,
        load_weights,
        outline_input,
        overlay_edges,
        texture_input,
        to_signed,
        to_uint8,
    )

    frame = read_keyframe(keyframe)
    drawing, dmask = read_prepared(prepared)
    check_size(drawing, frame, "prepared/drawing.png")
    if (texture is None) != (params.source == "render"):
        raise InputError(f"texture: {'missing' if texture is None else 'given'} with source = {params.source!r}; "
                         "expected a train_texture output exactly when source = \"texture\"")
    if texture is None:
        o1 = frame.color
    else:
        tex = load_weights(texture, "texture")
        o1 = to_uint8(infer(tex, texture_input(frame.color, frame.mask, frame.pos), bf16=params.bf16))
    x = outline_input(o1, frame.edge, frame.mask, frame.pos)
    y, centres = to_signed(drawing), patch_centres(frame.mask | dmask)
    shown = overlay_edges(o1, frame.edge)
    if params.overlap:
        x, y, centres = with_overlap(x, y, frame.mask, frame.mask | dmask, centres)
        shown = np.concatenate([shown, over_rotated(shown.transpose(2, 0, 1), frame.mask).transpose(1, 2, 0)], 1)
    run_training(ctx, params, x, y, centres, vgg, [shown], prior)
    if params.source == "render":  # stylize reads this to run the net alone
        report = json.loads((ctx.out / "train.json").read_text())
        (ctx.out / "train.json").write_text(json.dumps({**report, "source": "render"}, indent=2) + "\n")
