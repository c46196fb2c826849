"""Train the joint heatmap network (tasks.image.keypoint_net) on synthetic characters' 2D joints (issue 11).

Training sees what inference sees: every sample goes through prepare's crop (crop_like_prepare:
tasks.image.prepare.prepare_arrays' at 512², margin 0.05) and is then shrunk to the network's input
size. Augmentation, all at the input size: mirror with left/right joints swapped, rotation, scale
and shift; the mask is eroded/dilated by a random sub-pixel amount with a noisy edge (at inference it
comes from segmentation); colour gain/offset/contrast, channel shuffles, grey, blur and noise.
Loss: cross-entropy of each joint's spatial softmax against a normalised Gaussian around the
joint. AdamW with a warm-up and cosine decay; the checkpoint with the lowest mean joint error on the
validation characters is kept. "torso" is relabelled at the shoulders' midpoint
(as_char_cfg_convention), AnimatedDrawings' convention.

Samples are synth_photos seed directories (photo.png, mask.png, joints.json) or, as a stand-in,
synth_bipeds ones (drawing.png, mask.png, meta.json "joints"/"2d"; their "neck" is at the base of
the head, not AnimatedDrawings' head centre).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.joints import JOINT_NAMES
from tasks.image.keypoint_net import FLIP_INDEX, FORMAT
from tasks.synth.samples import synth_samples

if TYPE_CHECKING:
    import numpy as np

# prepare's crop, as at inference (PrepareParams defaults).
PREPARED = 512
MARGIN = 0.05


class TrainKeypointsParams(Params):
    """Training settings; the run uses SPINUP_THREADS torch threads, else every CPU core (torch_threads())."""

    seed: int = Field(0, ge=0, description="seed of every random choice: init, split, augmentation, batches")
    steps: int = Field(2000, ge=1, description="optimiser steps, count")
    batch: int = Field(16, ge=1, description="augmented samples per step, count")
    size: int = Field(128, ge=32, le=512, description="side of the network input (the 512² crop shrunk), pixels")
    stride: int = Field(4, description="heatmap cell side: 2, 4 or 8 input pixels, pixels")
    width: int = Field(16, ge=4, le=128, description="channels of the first encoder stage (later ones 2x, 4x), count")
    sigma: float = Field(1.0, gt=0, description="std of the target Gaussian around each joint, heatmap cells")
    lr: float = Field(3e-3, gt=0, description="peak AdamW learning rate, per step")
    weight_decay: float = Field(1e-4, ge=0, description="AdamW decoupled weight decay, per step")
    warmup: float = Field(0.05, ge=0, lt=1, description="linear warm-up before the cosine decay, fraction of steps")
    rotate: float = Field(12.0, ge=0, le=45, description="largest random rotation, degrees")
    scale: float = Field(0.15, ge=0, lt=0.5, description="largest random zoom in or out, fraction")
    shift: float = Field(0.06, ge=0, lt=0.5, description="largest random shift, fraction of the input side")
    mask_jitter: float = Field(1.5, ge=0, description="largest erosion/dilation of the mask, input pixels")
    jitter: float = Field(0.25, ge=0, le=1, description="colour jitter strength: gain spread and offset, fraction")
    val_seeds: int = Field(32, ge=0, description="training characters held out for model selection, count")
    eval_every: int = Field(100, ge=1, description="steps between validations (and curve points), count")


def read_keypoint_sample(sample: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Read a sample's (H, W, 3) uint8 image, (H, W) bool mask, (16, 2) joints (x, y pixels) and kind."""
    import numpy as np

    from tasks.common.raster import read_gray, read_rgba

    sample = Path(sample)
    if (sample / "photo.png").is_file():  # synth_photos
        rgb, _ = read_rgba(sample / "photo.png", f"{sample}/photo.png")
        doc = json.loads((sample / "joints.json").read_text())
        locs, kind = doc["joints"], str(doc.get("kind", "photo"))
    elif (sample / "drawing.png").is_file() and (sample / "meta.json").is_file():  # synth_bipeds stand-in
        rgb, _ = read_rgba(sample / "drawing.png", f"{sample}/drawing.png")
        locs, kind = json.loads((sample / "meta.json").read_text())["joints"]["2d"], "biped"
    else:
        raise InputError(f"data: {sample} holds neither photo.png + joints.json nor drawing.png + meta.json; "
                         "expected a synth_photos (or synth_bipeds) seed directory")
    missing = [n for n in JOINT_NAMES if n not in locs]
    if missing:
        raise InputError(f"data: {sample} lacks joints {', '.join(missing)}; expected all 16")
    mask = read_gray(sample / "mask.png", f"{sample}/mask.png") > 127
    return rgb, mask, as_char_cfg_convention(np.array([locs[n] for n in JOINT_NAMES], np.float64)), kind


def as_char_cfg_convention(xy: np.ndarray) -> np.ndarray:
    """Move "torso" of (16, 2) joints to the shoulders' midpoint, where AnimatedDrawings' char_cfg files
    put it (examples/characters: within 0.5 px; tasks.image.joint_estimate does the same); both
    generators put it half-way between shoulders and hips. Returns a copy."""
    out = xy.copy()
    k = {n: i for i, n in enumerate(JOINT_NAMES)}
    out[k["torso"]] = 0.5 * (xy[k["right_shoulder"]] + xy[k["left_shoulder"]])
    return out


def crop_like_prepare(rgb: np.ndarray, mask: np.ndarray, joints: np.ndarray, resolution: int = PREPARED,
                      margin: float = MARGIN) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """prepare's crop (tasks.image.prepare.prepare_arrays with given joints), re-stated so that training
    does not depend on the rest of prepare; tests/unit/test_keypoints.py checks that they agree.

    Returns the (R, R, 3) uint8 drawing, (R, R) bool mask and (16, 2) joints at `resolution`."""
    import numpy as np

    from tasks.common.raster import cut_square, mask_box, resize_color, resize_mask, square_crop

    x0, y0, x1, y1 = mask_box(mask)
    lo, hi = np.floor(joints.min(0)).astype(int), np.ceil(joints.max(0)).astype(int) + 1
    box = (min(x0, lo[0]), min(y0, lo[1]), max(x1, hi[0]), max(y1, hi[1]))
    crop = square_crop(box, margin, resolution)
    drawing = resize_color(cut_square(rgb, crop, 255), resolution)
    small = resize_mask(cut_square(mask, crop, False), (resolution, resolution))
    return drawing, small, crop.apply(joints)


def prepared_sample(rgb: np.ndarray, mask: np.ndarray, joints: np.ndarray) -> dict[str, Any]:
    """Crop a sample as prepare does (512², margin 0.05): drawing, mask, joints at 512, character height."""
    import numpy as np

    drawing, small, xy = crop_like_prepare(rgb, mask, joints)
    rows = np.flatnonzero(small.any(1))  # the character's height, as tasks.evaluation.joint_scores measures it
    return {"drawing": drawing, "mask": small, "joints": xy, "height": float(rows[-1] - rows[0] + 1)}


def load_samples(samples: list[Path], size: int) -> dict[str, Any]:
    """Prepare every sample and shrink it to `size`: rgb (N, s, s, 3) uint8, mask (N, s, s) float32 (area
    fraction), joints (N, 16, 2) at `size`, joints512 (N, 16, 2), height (N,) at 512, kind (N,) str."""
    import cv2
    import numpy as np

    rgb, mask, joints, j512, height, kinds = [], [], [], [], [], []
    for s in samples:
        img, m, xy, kind = read_keypoint_sample(s)
        p = prepared_sample(img, m, xy)
        rgb.append(cv2.resize(p["drawing"], (size, size), interpolation=cv2.INTER_AREA))
        mask.append(cv2.resize(p["mask"].astype(np.float32), (size, size), interpolation=cv2.INTER_AREA))
        joints.append((p["joints"] + 0.5) * size / PREPARED - 0.5)
        j512.append(p["joints"])
        height.append(p["height"])
        kinds.append(kind)
    return {"rgb": np.stack(rgb), "mask": np.stack(mask), "joints": np.stack(joints), "joints512": np.stack(j512),
            "height": np.array(height), "kind": np.array(kinds)}


def augment(rgb: np.ndarray, mask: np.ndarray, joints: np.ndarray, params: TrainKeypointsParams, rng
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One random augmentation of an (s, s, 3) uint8 image, (s, s) soft mask and (16, 2) joints at input scale."""
    import cv2
    import numpy as np

    s = rgb.shape[0]
    img, m, xy = rgb.astype(np.float32), mask.astype(np.float32), joints.copy()
    if rng.random() < 0.5:  # mirror: the character's left becomes its right
        img, m = img[:, ::-1], m[:, ::-1]
        xy = xy[list(FLIP_INDEX)]
        xy[:, 0] = s - 1 - xy[:, 0]
    ang = rng.uniform(-params.rotate, params.rotate)
    zoom = float(np.exp(rng.uniform(np.log(1 - params.scale), np.log(1 + params.scale))))
    t = rng.uniform(-params.shift, params.shift, 2) * s
    c = (s - 1) / 2.0
    M = cv2.getRotationMatrix2D((c, c), ang, zoom)
    M[:, 2] += t
    paper = np.median(np.concatenate([img[0], img[-1], img[:, 0], img[:, -1]]), axis=0)
    img = cv2.warpAffine(np.ascontiguousarray(img), M, (s, s), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                         borderValue=tuple(float(v) for v in paper))
    m = cv2.warpAffine(np.ascontiguousarray(m), M, (s, s), flags=cv2.INTER_LINEAR, borderValue=0.0)
    xy = xy @ M[:, :2].T + M[:, 2]
    # Mask as segmentation would give it: shifted edge (erode/dilate by a sub-pixel amount), noisy border.
    if params.mask_jitter > 0:
        d = rng.uniform(-params.mask_jitter, params.mask_jitter)
        hard = m > 0.5
        inside = cv2.distanceTransform(hard.astype(np.uint8), cv2.DIST_L2, 3)
        outside = cv2.distanceTransform((~hard).astype(np.uint8), cv2.DIST_L2, 3)
        signed = np.where(hard, inside - 0.5, 0.5 - outside)  # > 0 inside, input pixels
        noise = cv2.GaussianBlur(rng.normal(0, 1, (s, s)).astype(np.float32), (0, 0), rng.uniform(1.0, 3.0))
        noise *= 0.5 * params.mask_jitter / (noise.std() + 1e-6) * rng.uniform(0, 1)
        m = np.clip(signed + d + noise + 0.5, 0.0, 1.0)
    # Colour: gains, offset, contrast around the mean, channel order, grey, blur, noise.
    j = params.jitter
    if rng.random() < 0.5:
        img = img[:, :, rng.permutation(3)]
    if rng.random() < 0.15:
        img = np.repeat(img.mean(2, keepdims=True), 3, 2)
    mean = img.mean((0, 1))
    img = (img - mean) * (1 + j * rng.uniform(-1, 1)) + mean
    img = img * (1 + j * rng.uniform(-1, 1, 3)) + 60.0 * j * rng.uniform(-1, 1)
    if rng.random() < 0.3:
        img = cv2.GaussianBlur(np.ascontiguousarray(img), (0, 0), rng.uniform(0.3, 1.0))
    img = img + rng.normal(0, rng.uniform(0, 6), img.shape)
    return np.clip(img, 0, 255).astype(np.float32), m.astype(np.float32), xy


def targets(joints: np.ndarray, size: int, stride: int, sigma: float) -> np.ndarray:
    """Normalised Gaussian maps (N, 16, h, h) around (N, 16, 2) input-pixel joints, each summing to 1."""
    import numpy as np

    h = size // stride
    cells = np.clip((joints + 0.5) / stride - 0.5, 0, h - 1)
    g = np.arange(h, dtype=np.float64)
    gx = np.exp(-0.5 * ((g[None, None, :] - cells[..., 0:1]) / sigma) ** 2)  # (N, J, h)
    gy = np.exp(-0.5 * ((g[None, None, :] - cells[..., 1:2]) / sigma) ** 2)
    t = gy[..., :, None] * gx[..., None, :]
    return (t / t.sum((2, 3), keepdims=True)).astype(np.float32)


def make_batch(arrays: dict[str, Any], idx: np.ndarray, params: TrainKeypointsParams, rng) -> tuple[Any, Any]:
    """Augment samples `idx`: inputs (n, 4, s, s) float32 and target maps (n, 16, h, h) float32."""
    import numpy as np

    xs, js = [], []
    for i in idx:
        img, m, xy = augment(arrays["rgb"][i], arrays["mask"][i], arrays["joints"][i], params, rng)
        xs.append(np.concatenate([img.transpose(2, 0, 1) / 127.5 - 1.0, (2.0 * m - 1.0)[None]], 0))
        js.append(xy)
    return np.stack(xs).astype(np.float32), targets(np.stack(js), params.size, params.stride, params.sigma)


def heatmap_loss(logit, target):
    """Mean over maps of the cross-entropy of each (N, J, h, w) logit map's spatial softmax against `target`."""
    import torch

    n, J = logit.shape[:2]
    logp = torch.log_softmax(logit.float().reshape(n, J, -1), -1)
    return -(target.reshape(n, J, -1) * logp).sum(-1).mean()


def predict_batch(model, arrays: dict[str, Any], flip: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Joints (N, 16, 2) at 512 and confidences (N, 16) of the un-augmented samples of `arrays`."""
    import numpy as np

    from tasks.image.keypoint_net import cells_to_pixels, decode, probabilities

    cfg = model.config
    x = np.concatenate([arrays["rgb"].transpose(0, 3, 1, 2) / 127.5 - 1.0, (2.0 * arrays["mask"] - 1.0)[:, None]], 1)
    xy, conf = [], []
    for k in range(0, len(x), 32):
        for p in probabilities(model, x[k:k + 32].astype(np.float32), flip):
            a, c = decode(p)
            xy.append(cells_to_pixels(a, cfg["stride"], cfg["size"], PREPARED))
            conf.append(c)
    return np.clip(np.stack(xy), 0, PREPARED - 1), np.stack(conf)


def validate(model, arrays: dict[str, Any]) -> dict[str, Any]:
    """PCK@0.1 and mean error (pixels at 512) of `model` on the validation arrays."""
    import numpy as np

    model.eval()
    xy, conf = predict_batch(model, arrays)
    model.train()
    err = np.hypot(*(xy - arrays["joints512"]).transpose(2, 0, 1))  # (N, 16), pixels at 512
    ok = err <= 0.1 * arrays["height"][:, None]  # PCK@0.1, as tasks.evaluation.joint_scores.pck
    return {"pck": round(float(ok.mean()), 4), "mean_px": round(float(err.mean()), 3),
            "max_px": round(float(err.max()), 3), "confidence": round(float(conf.mean()), 4)}


@task(params=TrainKeypointsParams, inputs=("data",), outputs=("weights.pt", "metrics.json"),
      libraries=("torch", "numpy", "opencv-contrib-python-headless"))
def train_keypoints(ctx: TaskContext, params: TrainKeypointsParams, data: Path) -> None:
    """Train the keypoint network on the seed directories under `data`; write weights.pt and metrics.json."""

    import numpy as np
    import torch

    from tasks.common.torch_model import torch_threads
    from tasks.common.training import fit
    from tasks.image.keypoint_net import build, n_parameters

    t_start = time.perf_counter()
    if params.stride not in (2, 4, 8) or params.size % 16:
        raise InputError(f"params: stride {params.stride} / size {params.size}; expected stride 2, 4 or 8 and "
                         "size a multiple of 16")
    torch.set_num_threads(torch_threads())
    torch.manual_seed(params.seed)
    rng = np.random.default_rng(params.seed)
    samples = synth_samples(data)
    if len(samples) <= params.val_seeds:
        raise InputError(f"data: {data} holds {len(samples)} samples; expected more than val_seeds={params.val_seeds}")
    order = rng.permutation(len(samples))
    val_s = sorted(samples[i] for i in order[:params.val_seeds])
    train_s = [samples[i] for i in sorted(order[params.val_seeds:])]
    train_a = load_samples(train_s, params.size)
    val_a = load_samples(val_s, params.size) if val_s else None
    t_loaded = time.perf_counter()
    kinds = {k: int(v) for k, v in zip(*np.unique(train_a["kind"], return_counts=True))}
    print(f"train {len(train_s)} samples {kinds}, validate {len(val_s)}; loaded in {t_loaded - t_start:.1f} s",
          flush=True)

    model = build(size=params.size, stride=params.stride, width=params.width, joints=len(JOINT_NAMES))
    opt = torch.optim.AdamW(model.parameters(), lr=params.lr, weight_decay=params.weight_decay)
    n = len(train_s)

    def loss_at(step: int):
        x, t = make_batch(train_a, rng.integers(0, n, params.batch), params, rng)
        return heatmap_loss(model(torch.from_numpy(x)), torch.from_numpy(t))

    done = fit(model, opt, params.steps, params.warmup, params.eval_every, loss_at,
               (lambda: validate(model, val_a)) if val_a is not None else None,
               lambda sc: (-sc["mean_px"],), ctx.progress)
    train_seconds, val_seconds = done.train_seconds, done.val_seconds
    torch.save({"format": FORMAT, "config": model.config, "state_dict": done.state}, ctx.out / "weights.pt")
    doc = {
        "format": FORMAT, "config": model.config, "parameters": n_parameters(model),
        "train_samples": len(train_s), "train_kinds": kinds,
        "val_samples": [str(p.relative_to(data)) for p in val_s],
        "best_step": done.step, "val": done.scores, "curve": done.curve,
        "load_seconds": round(t_loaded - t_start, 2), "train_seconds": round(train_seconds, 2),
        "val_seconds": round(val_seconds, 2), "steps_per_second": round(params.steps / train_seconds, 4),
        "seconds": round(time.perf_counter() - t_start, 2), "threads": torch.get_num_threads(),
        "weights_bytes": (ctx.out / "weights.pt").stat().st_size,
    }
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
