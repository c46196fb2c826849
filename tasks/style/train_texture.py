"""train_texture: U_texture(F, G_mask, G_pos) → O', trained on one keyframe against the contour-free drawing (§3.4).

Inputs: `keyframe` = a render output directory (tasks.common.frames layout) whose frame 0 is the rest-pose
front render, pixel-aligned with the drawing; `inpainted` = the inpaint output (inpainted.png, RGB
R × R); optional `vgg` = a local torchvision VGG19 state dict, used when perceptual="vgg".
Outputs: weights.pt ({"format", "config", "state_dict"}), train.json (settings, loss curve, timing,
early stopping), preview.png (F | O' | I_inpaint side by side).

Defaults were chosen by measurement on synthetic characters (tests/bench/style.py, notes_style.md):
a narrow U-Net with 3×3 outer convs, L1 only, early stopping on held-out tiles, fp32 (bf16 autocast is an option for CPUs with native bf16).
PAPER_TEXTURE holds the authors' settings (RIC everywhere, 7 res blocks, 7×7 outer convs, 4·L1 +
0.5·adv + 6·perceptual, 3 epochs of batch 40 ≈ 10k steps) for comparison: it runs ~100× slower here.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np


class StyleTrainParams(Params):
    """Network and patch-training settings shared by train_texture and train_outline."""

    seed: int = Field(0, ge=0, description="seed of every random choice: init, hold-out tiles, patches, count")
    width: int = Field(8, ge=2, description="stem channels; the U-Net's widths are (w, 2w, 4w, 4w, 4w, 2w), count")
    blocks: int = Field(3, ge=0, description="residual blocks at 1/4 resolution, count")
    k_outer: int = Field(3, ge=1, description="kernel side of the stem and the last full-resolution conv, pixels")
    smoothers: int = Field(1, ge=0, description="3×3 'smoother' convs before the 1×1 head, count")
    ric: Literal["none", "inner", "all"] = Field(
        "none", description="RIC convs: nowhere, below full resolution, or in every conv but the head, choice")
    ric_rank: int = Field(0, ge=0, le=15, description="RIC implementation: 0 grid_sample, J>0 rank-J basis convs, count")
    residual: bool = Field(True, description="predict a change of the input colour instead of the colour, flag")
    steps: int = Field(1500, ge=0, description="upper bound on optimiser steps (early stopping may end sooner; "
                       "0 keeps the prior as it is), count")
    batch: int = Field(40, ge=1, description="patches per step, count")
    patch: int = Field(32, ge=8, description="side of a training patch (multiple of 4), pixels")
    lr: float = Field(1e-3, gt=0, description="Adam learning rate, per step")
    beta1: float = Field(0.9, ge=0, lt=1, description="Adam first-moment decay, ratio")
    beta2: float = Field(0.999, ge=0, lt=1, description="Adam second-moment decay, ratio")
    weight_decay: float = Field(1e-5, ge=0, description="Adam L2 weight decay, per step")
    w_l1: float = Field(4.0, ge=0, description="weight of the L1 loss, ratio")
    w_adv: float = Field(0.0, ge=0, description="weight of the LSGAN PatchGAN loss (0 = no discriminator), ratio")
    w_perc: float = Field(0.0, ge=0, description="weight of the perceptual feature loss (0 = none), ratio")
    perceptual: Literal["none", "random", "vgg"] = Field(
        "none", description="perceptual features: none, fixed seeded random VGG-shaped convs, or the vgg input, choice")
    eval_every: int = Field(50, ge=1, description="steps between held-out evaluations, count")
    patience: int = Field(6, ge=1, description="evaluations without improvement before stopping, count")
    min_delta: float = Field(1e-3, ge=0, description="held-out L1 decrease that counts as improvement, [-1, 1] units")
    holdout: float = Field(0.06, ge=0, lt=0.5, description="tiles held out for early stopping (0 = none), fraction")
    tile: int = Field(64, ge=8, description="side of a hold-out tile, pixels")
    rot90: bool = Field(True, description="rotate each batch by a random multiple of 90°, flag")
    from_prior: bool = Field(True, description="start from the shipped style prior (workflows pass it as the "
                             "`prior` input; it must have this net's shape), flag")
    prior_steps: int = Field(400, ge=0, description="upper bound on optimiser steps when starting from a prior "
                             "(fine-tuning needs far fewer than `steps`), count")
    bf16: bool = Field(False, description="bfloat16 autocast for training and inference passes (~2x faster with AMX or "
                       "avx512_bf16, 7-10x slower on CPUs without: see tasks.style.style_net.bf16_native), flag")

    def net_config(self, in_channels: int = 6) -> dict:
        """The tasks.style.style_net.build config these params describe."""
        w = self.width
        return dict(in_channels=in_channels, widths=(w, 2 * w, 4 * w, 4 * w, 4 * w, 2 * w), blocks=self.blocks,
                    k_outer=self.k_outer, smoothers=self.smoothers, ric=self.ric, ric_rank=self.ric_rank,
                    residual=self.residual)

    def train_settings(self) -> dict:
        """The tasks.style.style_training.train_patches settings these params describe."""
        keys = ("steps", "batch", "patch", "lr", "beta1", "beta2", "weight_decay", "w_l1", "w_adv", "w_perc",
                "perceptual", "eval_every", "patience", "min_delta", "holdout", "tile", "rot90", "bf16", "seed")
        return {k: getattr(self, k) for k in keys}


class TrainTextureParams(StyleTrainParams):
    """U_texture settings; the authors' net has RIC convs (use ric="inner"/"all" to compare)."""


# The authors' settings (DrawingSpinUp configs), for comparison runs: TrainTextureParams(**PAPER_TEXTURE).
PAPER_COMMON = dict(width=32, blocks=7, k_outer=7, smoothers=2, residual=False, steps=10000, batch=40, lr=4e-4,
                    weight_decay=1e-5, w_l1=4.0, w_adv=0.5, w_perc=6.0, perceptual="random", holdout=0.0,
                    rot90=False, bf16=False, from_prior=False)  # the prior is a width-8 net
PAPER_TEXTURE = dict(PAPER_COMMON, ric="all")


def read_keyframe(keyframe: Path):  # -> tasks.common.frames.Frame
    """Frame 0 of a keyframe render directory."""
    from tasks.common.frames import read_frame

    frame = read_frame(Path(keyframe), 0)
    if not frame.mask.any():
        raise InputError(f"keyframe: frame 0 of {keyframe} has an empty mask; expected the character's front render")
    return frame


def check_size(img: np.ndarray, frame, role: str) -> None:
    """InputError unless `img` has the keyframe's H × W."""
    if img.shape[:2] != frame.mask.shape:
        h, w = frame.mask.shape
        raise InputError(f"{role}: image is {img.shape[1]}x{img.shape[0]} but the keyframe is {w}x{h}; "
                         "expected a pixel-aligned pair")


def vgg_state(params: StyleTrainParams, vgg: Path | None) -> dict | None:
    """The VGG19 state dict when params ask for it (InputError when they do and none is given)."""
    from tasks.style.style_training import read_vgg

    if params.w_perc > 0 and params.perceptual == "vgg":
        if vgg is None:
            raise InputError("vgg: perceptual='vgg' but no vgg input was given; expected a VGG19 state dict file")
        return read_vgg(vgg)
    return None


def run_training(ctx: TaskContext, params: StyleTrainParams, x, y, centres, vgg: Path | None, preview: list,
                 prior: Path | None = None):
    """Train (from `prior` weights when given), then write weights.pt, train.json and preview.png (`preview`:
    images left of the net's output)."""
    import numpy as np

    from tasks.common.raster import write_png
    from tasks.style.style_net import warn_bf16
    from tasks.style.style_training import (
        infer,
        prepare_for_inference,
        prior_state,
        save_weights,
        to_uint8,
        train_patches,
    )

    warn_bf16(ctx.warn, params.bf16)
    config = params.net_config(x.shape[0])
    init = None if prior is None else prior_state(prior, config, "prior")
    settings = params.train_settings()
    if init is not None:
        settings["steps"] = min(settings["steps"], params.prior_steps)
    model, report = train_patches(config, x, y, centres, settings,
                                  progress=ctx.progress, vgg_state=vgg_state(params, vgg),
                                  log=lambda p: print(json.dumps(p), flush=True), init=init)
    save_weights(ctx.out / "weights.pt", model)
    out = to_uint8(infer(prepare_for_inference(model), x, bf16=params.bf16))
    target = to_uint8(y)
    (ctx.out / "train.json").write_text(json.dumps(report, indent=2) + "\n")
    write_png(ctx.out / "preview.png", np.concatenate([*preview, out, target], 1))
    return out


@task(params=TrainTextureParams, inputs=("keyframe", "inpainted"), optional=("vgg", "prior"),
      outputs=("weights.pt", "train.json", "preview.png"), libraries=("torch", "numpy", "scipy",
                                                                      "opencv-contrib-python-headless"))
def train_texture(ctx: TaskContext, params: TrainTextureParams, keyframe: Path, inpainted: Path,
                  vgg: Path | None = None, prior: Path | None = None) -> None:
    """Train U_texture on keyframe frame 0 (F, G_mask, G_pos) → inpainted.png (from the `prior` weights when
    given); write weights, report, preview."""
    from tasks.common.raster import read_rgba
    from tasks.style.style_training import patch_centres, texture_input, to_signed

    frame = read_keyframe(keyframe)
    target, _ = read_rgba(Path(inpainted) / "inpainted.png", "inpainted/inpainted.png")
    check_size(target, frame, "inpainted/inpainted.png")
    x = texture_input(frame.color, frame.mask, frame.pos)
    run_training(ctx, params, x, to_signed(target), patch_centres(frame.mask), vgg, [frame.color], prior)
