"""train_outline: U_outline(O' + G_edge, G_mask, G_pos) → O, trained on one keyframe against the drawing (§3.4).

U_outline (paper: U_contour) re-draws the drawing's outlines along the current silhouette; in this
project "contour" names only the detected contour lines M_c (contour_mask, train_contour).

Inputs: `keyframe` = render directory whose frame 0 is the rest-pose front render; `prepared` = the
prepare output (drawing.png = the drawing I with its contours, mask.png); `texture` = the
train_texture output (its U_texture gives O' of the keyframe, as at inference); optional `vgg`.
Training patches centre on the keyframe mask ∪ the drawing's mask (strokes overhang the render's
silhouette), dilated by 7×7. Outputs: weights.pt, train.json, preview.png (O'+G_edge | O | I).
"""

from __future__ import annotations

from pathlib import Path

from spinup.task import TaskContext, task
from tasks.style.train_texture import PAPER_COMMON, StyleTrainParams, check_size, read_keyframe, run_training


class TrainOutlineParams(StyleTrainParams):
    """U_outline settings (plain convs in the authors' net too)."""


PAPER_OUTLINE = dict(PAPER_COMMON, ric="none")  # the authors' settings: TrainOutlineParams(**PAPER_OUTLINE)


@task(params=TrainOutlineParams, inputs=("keyframe", "prepared", "texture"), optional=("vgg",),
      outputs=("weights.pt", "train.json", "preview.png"), libraries=("torch", "numpy", "scipy",
                                                                      "opencv-contrib-python-headless"))
def train_outline(ctx: TaskContext, params: TrainOutlineParams, keyframe: Path, prepared: Path, texture: Path,
                  vgg: Path | None = None) -> None:
    """Train U_outline on keyframe frame 0: (U_texture(F) + G_edge, G_mask, G_pos) → drawing.png."""
    from tasks.common.raster import read_prepared
    from tasks.style.style_training import (infer, load_weights, outline_input, overlay_edges, patch_centres,
                                      texture_input, to_signed, to_uint8)

    frame = read_keyframe(keyframe)
    drawing, dmask = read_prepared(prepared)
    check_size(drawing, frame, "prepared/drawing.png")
    tex = load_weights(texture, "texture")
    o1 = to_uint8(infer(tex, texture_input(frame.color, frame.mask, frame.pos), bf16=params.bf16))
    x = outline_input(o1, frame.edge, frame.mask, frame.pos)
    centres = patch_centres(frame.mask | dmask)
    run_training(ctx, params, x, to_signed(drawing), centres, vgg, [overlay_edges(o1, frame.edge)])
