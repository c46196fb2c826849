"""Train the segmentation U-Net (tasks.image.segment_unet; inference: tasks.image.segment_net) on synthetic
photos of drawings (issue 11).

Samples are synth_photos seed directories (photo.png, mask.png, joints.json with "kind"). Each is
read once and shrunk to LOAD_SIDE; every step then makes a fresh view of it on a `canvas`² input:
the whole photo at the network's scale (long side `size`) zoomed in or out, or, with chance
`tight`, only the character's box with a random margin (a cropped drawing such as the bundled
texture.png files, which may cut the paper right at the character), rotated a little, mirrored,
placed at a random offset; what lies outside the photo is its edge replicated, as inference pads.
Colour: gains, offset, contrast, channel order, grey, blur, noise, JPEG. The target is the exact
mask warped the same way (area fraction). Loss: binary cross-entropy plus soft Dice. AdamW with a
warm-up and cosine decay; the checkpoint with the best validation IoU (training seeds held out for
model selection) is kept.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.image.segment_unet import FORMAT
from tasks.synth.samples import synth_samples

if TYPE_CHECKING:
    import numpy as np

# Long side the photos are shrunk to when loaded (views are cut from this), pixels.
LOAD_SIDE = 640


class TrainSegmentParams(Params):
    """Training settings; the run uses SPINUP_THREADS torch threads, else every CPU core (torch_threads())."""

    seed: int = Field(0, ge=0, description="seed of every random choice: init, split, augmentation, batches")
    steps: int = Field(700, ge=1, description="optimiser steps, count")
    batch: int = Field(8, ge=1, description="augmented views per step, count")
    size: int = Field(256, ge=64, le=LOAD_SIDE, description="long side of the photo at the network's input, pixels")
    canvas: int = Field(192, ge=32, le=LOAD_SIDE, description="side of the square training input, pixels")
    width: int = Field(16, ge=4, le=64, description="channels of the first U-Net stage (later ones up to 6x), count")
    samples: int = Field(0, ge=0, description="use at most this many training photos, first seeds first "
                         "(0: all), count")
    lr: float = Field(3e-3, gt=0, description="peak AdamW learning rate, per step")
    weight_decay: float = Field(1e-4, ge=0, description="AdamW decoupled weight decay, per step")
    warmup: float = Field(0.05, ge=0, lt=1, description="linear warm-up before the cosine decay, fraction of steps")
    dice: float = Field(1.0, ge=0, description="weight of the soft Dice loss beside the cross-entropy, ratio")
    rotate: float = Field(8.0, ge=0, le=45, description="largest random rotation, degrees")
    scale: float = Field(0.2, ge=0, lt=0.5, description="largest random zoom in or out of the whole photo, fraction")
    tight: float = Field(0.3, ge=0, le=1, description="chance of a view cropped to the character's box, fraction")
    jitter: float = Field(0.25, ge=0, le=1, description="colour jitter strength: gain spread and offset, fraction")
    jpeg: float = Field(0.4, ge=0, le=1, description="chance of a JPEG round trip (quality 35-95), fraction")
    val_seeds: int = Field(24, ge=0, description="training photos held out for model selection, count")
    eval_every: int = Field(100, ge=1, description="steps between validations (and curve points), count")


def read_sample(sample: Path) -> tuple[np.ndarray, np.ndarray, str]:
    """Read a synth_photos seed directory: (H, W, 3) uint8 photo, (H, W) bool mask and kind."""
    from tasks.common.raster import read_gray, read_rgba

    sample = Path(sample)
    if not (sample / "photo.png").is_file() or not (sample / "mask.png").is_file():
        raise InputError(f"data: {sample} lacks photo.png or mask.png; expected a synth_photos seed directory")
    rgb, _ = read_rgba(sample / "photo.png", f"{sample}/photo.png")
    mask = read_gray(sample / "mask.png", f"{sample}/mask.png") > 127
    kind = "photo"
    if (sample / "joints.json").is_file():
        kind = str(json.loads((sample / "joints.json").read_text()).get("kind", kind))
    return rgb, mask, kind


def load_samples(samples: list[Path]) -> dict[str, Any]:
    """Read and shrink every sample to LOAD_SIDE: lists rgb (uint8), mask (float32 area fraction), kind."""
    import cv2
    import numpy as np

    rgb, mask, kinds = [], [], []
    for s in samples:
        img, m, kind = read_sample(s)
        h, w = m.shape
        k = LOAD_SIDE / max(h, w)
        size = (max(1, round(w * k)), max(1, round(h * k)))
        interp = cv2.INTER_AREA if k < 1 else cv2.INTER_LINEAR
        rgb.append(cv2.resize(img, size, interpolation=interp))
        mask.append(cv2.resize(m.astype(np.float32), size, interpolation=interp))
        kinds.append(kind)
    return {"rgb": rgb, "mask": mask, "kind": np.array(kinds)}


def view(rgb: np.ndarray, mask: np.ndarray, params: TrainSegmentParams, rng) -> tuple[np.ndarray, np.ndarray]:
    """One random view of an (H, W, 3) uint8 photo and its (H, W) soft mask: (c, c, 3) uint8 and (c, c) float32."""
    import cv2
    import numpy as np

    c = params.canvas
    img, m = rgb, mask
    if rng.random() < params.tight and (m > 0.5).any():  # a cropped drawing: the character's box plus a margin
        ys, xs = np.nonzero(m > 0.5)
        x0, x1, y0, y1 = xs.min(), xs.max() + 1, ys.min(), ys.max() + 1
        side = max(x1 - x0, y1 - y0)
        mx, my = (rng.uniform(-0.02, 0.2, 2) * side), (rng.uniform(-0.02, 0.2, 2) * side)
        H, W = m.shape
        a0, a1 = int(max(0, x0 - mx[0])), int(min(W, x1 + mx[1]))
        b0, b1 = int(max(0, y0 - my[0])), int(min(H, y1 + my[1]))
        img, m = img[b0:b1, a0:a1], m[b0:b1, a0:a1]
        zoom = rng.uniform(0.75, 1.0)
    else:
        zoom = float(np.exp(rng.uniform(np.log(1 - params.scale), np.log(1 + params.scale))))
    h, w = m.shape
    s = params.size / max(h, w) * zoom
    ang = rng.uniform(-params.rotate, params.rotate)
    M = cv2.getRotationMatrix2D(((w - 1) / 2, (h - 1) / 2), ang, s)
    # Put the character's centre (or the photo's) at a random place near the canvas centre.
    fg = np.nonzero(m > 0.5)
    if len(fg[0]) and rng.random() < 0.8:
        anchor = np.array([(fg[1].min() + fg[1].max()) / 2, (fg[0].min() + fg[0].max()) / 2])
    else:
        anchor = np.array([(w - 1) / 2, (h - 1) / 2])
    room = np.maximum(c - np.array([w, h]) * s, 0) / 2 + 0.15 * c
    target = (c - 1) / 2 + rng.uniform(-1, 1, 2) * room
    M[:, 2] += target - M[:, :2] @ anchor - M[:, 2]
    M = np.vstack([M, [0, 0, 1]])
    if rng.random() < 0.5:  # mirror
        M = np.array([[-1, 0, c - 1], [0, 1, 0], [0, 0, 1]], np.float64) @ M
    if s < 0.7:  # shrink with area averaging first so thin ink neither aliases in the photo nor in the mask
        k = s / 0.9
        nw, nh = max(1, round(w * k)), max(1, round(h * k))
        img = cv2.resize(img, (nw, nh), interpolation=cv2.INTER_AREA)
        m = cv2.resize(m, (nw, nh), interpolation=cv2.INTER_AREA)
        M = M @ np.array([[w / nw, 0, 0.5 * w / nw - 0.5], [0, h / nh, 0.5 * h / nh - 0.5], [0, 0, 1.0]])
    M = M[:2]
    out = cv2.warpAffine(np.ascontiguousarray(img), M, (c, c), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    tm = cv2.warpAffine(np.ascontiguousarray(m), M, (c, c), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                        borderValue=0.0)
    return out, tm.astype(np.float32)


def colour(img: np.ndarray, params: TrainSegmentParams, rng) -> np.ndarray:
    """Random colour, blur, noise and JPEG changes of a (c, c, 3) uint8 view; (c, c, 3) uint8."""
    import cv2
    import numpy as np

    x = img.astype(np.float32)
    j = params.jitter
    if rng.random() < 0.5:
        x = x[:, :, rng.permutation(3)]
    if rng.random() < 0.1:
        x = np.repeat(x.mean(2, keepdims=True), 3, 2)
    mean = x.mean((0, 1))
    x = (x - mean) * (1 + j * rng.uniform(-1, 0.6)) + mean
    x = x * (1 + j * rng.uniform(-1, 0.5, 3)) + 40.0 * j * rng.uniform(-1, 1)
    if rng.random() < 0.25:
        x = cv2.GaussianBlur(np.ascontiguousarray(x), (0, 0), rng.uniform(0.3, 0.9))
    x = x + rng.normal(0, rng.uniform(0, 5), x.shape)
    x = np.clip(x, 0, 255).astype(np.uint8)
    if rng.random() < params.jpeg:
        ok, buf = cv2.imencode(".jpg", x, [cv2.IMWRITE_JPEG_QUALITY, int(rng.integers(35, 96))])
        if ok:
            x = cv2.imdecode(buf, cv2.IMREAD_UNCHANGED)
    return x


def make_batch(arrays: dict[str, Any], idx: np.ndarray, params: TrainSegmentParams, rng) -> tuple[Any, Any]:
    """Augment samples `idx`: inputs (n, 4, c, c) float32 and targets (n, 1, c, c) float32."""
    import numpy as np

    from tasks.image.segment_unet import features

    xs, ts = [], []
    for i in idx:
        img, m = view(arrays["rgb"][i], arrays["mask"][i], params, rng)
        xs.append(features(colour(img, params, rng)))
        ts.append(m[None])
    return np.stack(xs), np.stack(ts)


def seg_loss(logit, target, dice: float):
    """Binary cross-entropy plus `dice` times the soft Dice loss (per sample, averaged) of (n, 1, h, w) maps."""
    import torch
    from torch.nn import functional as F

    bce = F.binary_cross_entropy_with_logits(logit, target)
    p = torch.sigmoid(logit)
    inter = (p * target).sum((1, 2, 3))
    d = 1 - (2 * inter + 1) / (p.sum((1, 2, 3)) + target.sum((1, 2, 3)) + 1)
    return bce + dice * d.mean()


def validate(model, arrays: dict[str, Any], size: int) -> dict[str, float]:
    """Median and worst IoU of the thresholded probability at the network's size on the un-augmented samples."""
    import cv2
    import numpy as np

    from tasks.image.segment_unet import probability

    model.eval()
    ious = []
    for rgb, m in zip(arrays["rgb"], arrays["mask"]):
        p = probability(model, rgb, flip=False)
        t = cv2.resize(m, (p.shape[1], p.shape[0]), interpolation=cv2.INTER_AREA) >= 0.5
        f = p >= 0.5
        u = (f | t).sum()
        ious.append(float((f & t).sum() / u) if u else 1.0)
    model.train()
    del size
    return {"iou_median": round(float(np.median(ious)), 5), "iou_mean": round(float(np.mean(ious)), 5),
            "iou_worst": round(float(np.min(ious)), 5)}


def train(params: TrainSegmentParams, samples: list[Path], out: Path, progress=None) -> dict[str, Any]:
    """Train on `samples` (synth_photos seed directories); write out/weights.pt; return the metrics document."""

    import numpy as np
    import torch

    from tasks.common.torch_model import torch_threads
    from tasks.common.training import fit
    from tasks.image.segment_unet import build, n_parameters

    t_start = time.perf_counter()
    if params.size % 16:
        raise InputError(f"params: size {params.size}; expected a multiple of 16")
    torch.set_num_threads(torch_threads())
    torch.manual_seed(params.seed)
    rng = np.random.default_rng(params.seed)
    if params.samples:
        samples = samples[:params.samples + params.val_seeds]
    if len(samples) <= params.val_seeds:
        raise InputError(f"data: {len(samples)} samples; expected more than val_seeds={params.val_seeds}")
    order = rng.permutation(len(samples))
    val_s = sorted(samples[i] for i in order[:params.val_seeds])
    train_s = [samples[i] for i in sorted(order[params.val_seeds:])]
    train_a = load_samples(train_s)
    val_a = load_samples(val_s) if val_s else None
    t_loaded = time.perf_counter()
    kinds = {str(k): int(v) for k, v in zip(*np.unique(train_a["kind"], return_counts=True))}
    print(f"train {len(train_s)} samples {kinds}, validate {len(val_s)}; loaded in {t_loaded - t_start:.1f} s",
          flush=True)

    model = build(size=params.size, width=params.width)
    opt = torch.optim.AdamW(model.parameters(), lr=params.lr, weight_decay=params.weight_decay)
    n = len(train_s)

    def loss_at(step: int):
        x, t = make_batch(train_a, rng.integers(0, n, params.batch), params, rng)
        return seg_loss(model(torch.from_numpy(x)), torch.from_numpy(t), params.dice)

    done = fit(model, opt, params.steps, params.warmup, params.eval_every, loss_at,
               (lambda: validate(model, val_a, params.size)) if val_a is not None else None,
               lambda sc: (sc["iou_mean"], sc["iou_median"]), progress)
    train_seconds, val_seconds = done.train_seconds, done.val_seconds
    out.mkdir(parents=True, exist_ok=True)
    torch.save({"format": FORMAT, "config": model.config, "state_dict": done.state}, out / "weights.pt")
    return {
        "format": FORMAT, "config": model.config, "parameters": n_parameters(model),
        "train_samples": len(train_s), "train_kinds": kinds,
        "val_samples": [p.name for p in val_s],
        "best_step": done.step, "val": done.scores, "curve": done.curve,
        "load_seconds": round(t_loaded - t_start, 2), "train_seconds": round(train_seconds, 2),
        "val_seconds": round(val_seconds, 2), "steps_per_second": round(params.steps / train_seconds, 4),
        "seconds": round(time.perf_counter() - t_start, 2), "threads": torch.get_num_threads(),
        "weights_bytes": (out / "weights.pt").stat().st_size,
    }


@task(params=TrainSegmentParams, inputs=("data",), outputs=("weights.pt", "metrics.json"),
      libraries=("torch", "numpy", "opencv-contrib-python-headless"))
def train_segment(ctx: TaskContext, params: TrainSegmentParams, data: Path) -> None:
    """Train the segmentation U-Net on the synth_photos seed directories under `data`; write weights.pt and
    metrics.json (the training curve, validation IoU, timings)."""
    samples = synth_samples(data)
    doc = train(params, samples, ctx.out, ctx.progress)
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
