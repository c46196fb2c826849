"""Train the FFC-ResNet contour detector on synthetic characters (paper §3.1).

The paper trains on Blender renders of 3DBiCar characters with contour lines of random thickness
and colour drawn on; we train on synth_bipeds outputs, which are made the same way. Random crops
at native scale (centres on the character), flips and colour jitter; loss = pos-weighted BCE +
soft Dice, both inside the mask (outside it the contour is zero by definition); AdamW with a
warm-up and cosine decay; the checkpoint with the best F1 on held-out characters is kept.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.scores import confusion, summarise
from tasks.image.ffc_resnet import FORMAT
from tasks.synth.samples import read_sample, synth_samples

if TYPE_CHECKING:
    import numpy as np


class TrainContourParams(Params):
    """Training settings; the run uses SPINUP_THREADS torch threads, else every CPU core (torch_threads())."""

    seed: int = Field(0, ge=0, description="seed of every random choice: init, split, crops, jitter, count")
    steps: int = Field(2000, ge=1, description="optimiser steps, count")
    batch: int = Field(8, ge=1, description="crops per step, count")
    crop: int = Field(256, ge=16, description="side of a training crop at the data's native scale, pixels")
    lr: float = Field(2e-3, gt=0, description="peak AdamW learning rate, per step")
    weight_decay: float = Field(1e-4, ge=0, description="AdamW decoupled weight decay, per step")
    warmup: float = Field(0.05, ge=0, lt=1, description="linear warm-up before the cosine decay, fraction of steps")
    width: int = Field(16, ge=2, description="channels of the full-resolution layers, count")
    blocks: int = Field(4, ge=0, description="FFC residual blocks at the bottleneck, count")
    downsamples: int = Field(3, ge=1, le=6, description="stride-2 stages; inputs must divide by 2^this, count")
    max_width: int = Field(128, ge=2, description="cap on the channels of the downsampled layers, count")
    ratio: float = Field(0.75, ge=0, le=1, description="global (spectral) share of the bottleneck channels, fraction")
    skip: bool = Field(True, description="concatenate the stem's full-resolution features into the head, flag")
    pos_weight: float = Field(3.0, gt=0, description="BCE weight of contour pixels relative to others, ratio")
    dice: float = Field(1.0, ge=0, description="weight of the soft-Dice term relative to BCE, ratio")
    jitter: float = Field(0.2, ge=0, le=1, description="colour jitter strength: per-channel gain spread, fraction")
    restroke_every: int = Field(
        4, ge=0, description="steps between re-strokings of one training character in a fresh style (0 = never), count")
    sketchy: float = Field(0.0, ge=0, le=1, description="chance that a re-stroking traces the outline 2-3 times "
                           "(tasks.synth.contour_strokes.sample_style), fraction")
    spill: float = Field(0.0, ge=0, le=1, description="chance that a re-stroking colours 2-10 px past the outline, "
                         "fraction")
    bf16: bool = Field(True, description="bfloat16 autocast for the training passes (AMX CPUs run ~2x faster), flag")
    val_seeds: int = Field(16, ge=0, description="characters held out for model selection, count")
    eval_every: int = Field(50, ge=1, description="steps between validations (and curve points), count")


def load_split(data: Path, val_count: int, rng) -> tuple[list[Path], list[Path]]:
    """Split every sample under `data` into (train, validation) lists, `val_count` held out at random."""
    samples = synth_samples(data)
    if len(samples) <= val_count:
        raise InputError(f"data: {data} holds {len(samples)} samples; expected more than val_seeds={val_count}")
    order = rng.permutation(len(samples))
    val = sorted(samples[i] for i in order[:val_count])
    return [samples[i] for i in sorted(order[val_count:])], val


def load_arrays(samples: list[Path], sources: bool = False) -> dict[str, np.ndarray]:
    """Stack samples into rgb (N, H, W, 3) uint8, mask (N, H, W) bool, contour (N, H, W) bool.

    With `sources`, also the re-stroking inputs albedo (N, H, W, 3) uint8, silhouette and edges
    (N, H, W) bool, when every sample has them, and the interior pen lines pen (N, H, W) bool
    (empty for samples without pen.png)."""
    import numpy as np

    from tasks.common.raster import read_gray, read_rgba

    got = [read_sample(s) for s in samples]
    shapes = {g[0].shape for g in got}
    if len(shapes) != 1:
        raise InputError(f"data: samples differ in size {sorted(shapes)}; expected one resolution")
    out = {k: np.stack([g[i] for g in got]) for i, k in enumerate(("rgb", "mask", "contour"))}
    names = ("albedo.png", "silhouette.png", "edges.png")
    if sources and all((s / n).is_file() for s in samples for n in names):
        out["albedo"] = np.stack([read_rgba(s / names[0], "albedo")[0] for s in samples])
        out["silhouette"] = np.stack([read_gray(s / names[1], "silhouette") > 127 for s in samples])
        out["edges"] = np.stack([read_gray(s / names[2], "edges") > 127 for s in samples])
        out["pen"] = np.stack([read_gray(s / "pen.png", "pen") > 127 if (s / "pen.png").is_file()
                               else np.zeros(out["mask"].shape[1:], bool) for s in samples])
    return out


def restroke(arrays: dict[str, np.ndarray], rng, sketchy: float = 0.0, spill: float = 0.0) -> None:
    """Redraw one random character of `arrays` in a fresh stroke style (a re-traced outline with
    chance `sketchy`, colouring past it with chance `spill`), in place (needs load_arrays sources)."""
    from tasks.synth.contour_strokes import draw_contour_strokes

    i = int(rng.integers(len(arrays["mask"])))
    pen = arrays["pen"][i] if "pen" in arrays else None
    arrays["rgb"][i], arrays["mask"][i], arrays["contour"][i] = draw_contour_strokes(
        arrays["albedo"][i], arrays["silhouette"][i], arrays["edges"][i], rng, pen=pen, sketchy=sketchy,
        spill=spill)


def sample_batch(arrays: dict[str, np.ndarray], n: int, crop: int, jitter: float, rng) -> tuple[Any, Any, Any]:
    """Draw `n` augmented crops; returns rgb (n, 3, c, c) float 0..255, mask and contour (n, 1, c, c) float."""
    import numpy as np

    count, h, w = arrays["mask"].shape
    c = min(crop, h, w)
    rgb = np.empty((n, c, c, 3), np.float32)
    mask = np.empty((n, c, c), bool)
    cont = np.empty((n, c, c), bool)
    for b in range(n):
        i = int(rng.integers(count))
        ys, xs = np.nonzero(arrays["mask"][i])  # centre on the character: the background teaches nothing
        k = int(rng.integers(len(ys))) if len(ys) else 0
        cy, cx = (ys[k], xs[k]) if len(ys) else (h // 2, w // 2)
        y0 = int(np.clip(cy - c // 2, 0, h - c))
        x0 = int(np.clip(cx - c // 2, 0, w - c))
        sl = (i, slice(y0, y0 + c), slice(x0, x0 + c))
        img, m, t = arrays["rgb"][sl].astype(np.float32), arrays["mask"][sl], arrays["contour"][sl]
        if rng.random() < 0.5:  # characters are left-right symmetric in kind, not upside-down
            img, m, t = img[:, ::-1], m[:, ::-1], t[:, ::-1]
        if rng.random() < 0.5:  # stroke and fill colours are arbitrary: any channel order is a drawing
            img = img[:, :, rng.permutation(3)]
        gain = 1.0 + jitter * rng.uniform(-1, 1, 3)
        offset = 60.0 * jitter * rng.uniform(-1, 1)
        rgb[b] = np.clip(img * gain + offset, 0, 255)
        mask[b], cont[b] = m, t
    return rgb.transpose(0, 3, 1, 2), mask[:, None].astype(np.float32), cont[:, None].astype(np.float32)


def contour_loss(logit, target, mask, pos_weight: float, dice: float):
    """Pos-weighted BCE + soft Dice of (B, 1, H, W) logits against `target`, both counted inside `mask` only."""
    import torch
    from torch.nn import functional as F

    logit = logit.float()
    bce = F.binary_cross_entropy_with_logits(logit, target, reduction="none",
                                             pos_weight=torch.tensor(pos_weight))
    inside = mask.sum().clamp_min(1.0)
    loss = (bce * mask).sum() / inside
    if dice > 0:
        p = torch.sigmoid(logit) * mask
        loss = loss + dice * (1 - (2 * (p * target).sum() + 1) / (p.sum() + target.sum() + 1))
    return loss


def validate(model, arrays: dict[str, np.ndarray], threshold: float = 0.5) -> dict[str, float]:
    """Score `model` (eval mode, fp32, whole images as at inference) on the validation arrays."""
    import torch

    from tasks.image.ffc_resnet import to_input

    model.eval()
    counts = []
    with torch.inference_mode():
        for i in range(len(arrays["mask"])):
            rgb = torch.from_numpy(arrays["rgb"][i]).permute(2, 0, 1)[None]
            m = torch.from_numpy(arrays["mask"][i])[None, None]
            prob = torch.sigmoid(model(to_input(rgb, m).contiguous(memory_format=torch.channels_last)))
            pred = (prob[0, 0].numpy() >= threshold) & arrays["mask"][i]
            counts.append(confusion(pred, arrays["contour"][i]))
    model.train()
    return summarise(counts)


@task(params=TrainContourParams, inputs=("data",), optional=("init",), outputs=("weights.pt", "metrics.json"),
      libraries=("torch", "numpy", "opencv-contrib-python-headless"))
def train_contour(ctx: TaskContext, params: TrainContourParams, data: Path, init: Path | None = None) -> None:
    """Train the contour FFC-ResNet on synth_bipeds outputs under `data`; write weights.pt and metrics.json.

    With `init` (a weights.pt of the same architecture) training fine-tunes those weights instead of
    starting from a random initialisation; the width/blocks/... params must then match its config."""

    import numpy as np
    import torch

    from tasks.common.torch_model import n_parameters
    from tasks.image.ffc_resnet import build

    t_start = time.perf_counter()
    data = Path(data)
    from tasks.common.torch_model import torch_threads
    from tasks.common.training import fit

    torch.set_num_threads(torch_threads())
    torch.manual_seed(params.seed)
    rng = np.random.default_rng(params.seed)
    train_s, val_s = load_split(data, params.val_seeds, rng)
    train_a = load_arrays(train_s, sources=params.restroke_every > 0)
    val_a = load_arrays(val_s) if val_s else None
    can_restroke = params.restroke_every > 0 and "albedo" in train_a
    if params.restroke_every > 0 and not can_restroke:
        print("data lacks albedo/silhouette/edges: training without re-stroking", flush=True)
    side = train_a["mask"].shape[1]
    if side % 2**params.downsamples or min(params.crop, side) % 2**params.downsamples:
        raise InputError(f"data: images of {side} px or crops of {params.crop} px do not divide by "
                         f"2^downsamples = {2**params.downsamples}; expected multiples")
    print(f"train {len(train_s)} samples, validate {len(val_s)}; {side} px", flush=True)

    cfg = dict(width=params.width, blocks=params.blocks, downsamples=params.downsamples, ratio=params.ratio,
               max_width=params.max_width, skip=params.skip)
    model = build(**cfg)
    if init is not None:
        from tasks.common.torch_model import load_network
        from tasks.image.contour_mask import EXPECTED

        start, _ = load_network(Path(init), "init", FORMAT, "spinup FFC contour model", EXPECTED, build)
        if start.config != model.config:
            raise InputError(f"init: {init} was trained with {start.config}; expected the params' {model.config}")
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in start.state_dict().items()})
        print(f"fine-tuning from {init}", flush=True)
    model = model.to(memory_format=torch.channels_last)
    opt = torch.optim.AdamW(model.parameters(), lr=params.lr, weight_decay=params.weight_decay)

    def loss_at(step: int):
        if can_restroke and step % params.restroke_every == params.restroke_every - 1:
            restroke(train_a, rng, params.sketchy, params.spill)
        rgb, mask, target = (torch.from_numpy(np.ascontiguousarray(a)) for a in
                             sample_batch(train_a, params.batch, params.crop, params.jitter, rng))
        x = torch.cat([rgb / 127.5 - 1.0, mask], dim=1).contiguous(memory_format=torch.channels_last)
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=params.bf16):
            logit = model(x)
        return contour_loss(logit, target, mask, params.pos_weight, params.dice)

    done = fit(model, opt, params.steps, params.warmup, params.eval_every, loss_at,
               (lambda: validate(model, val_a)) if val_a is not None else None, lambda sc: (sc["f1"],),
               ctx.progress)
    train_seconds, val_seconds = done.train_seconds, done.val_seconds
    torch.save({"format": FORMAT, "config": model.config, "state_dict": done.state}, ctx.out / "weights.pt")
    doc = {
        "format": FORMAT, "config": model.config, "parameters": n_parameters(model),
        "train_samples": len(train_s), "val_samples": [str(p.relative_to(data)) for p in val_s],
        "init": init is not None, "best_step": done.step, "val": done.scores, "curve": done.curve,
        "train_seconds": round(train_seconds, 2), "val_seconds": round(val_seconds, 2),
        "steps_per_second": round(params.steps / train_seconds, 4),
        "seconds": round(time.perf_counter() - t_start, 2), "threads": torch.get_num_threads(),
    }
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
