"""Patch-based few-shot training of the stylisation U-Nets (paper §3.4, after Texler et al. 2020) and inference.

Arrays (H × W = the keyframe, R × R for a render):

    guidance x   (C, H, W) float32: RGB in [-1, 1], mask {0, 1}, pos (x, y) in [0, 1]  (texture_input)
    target y     (3, H, W) float32 RGB in [-1, 1]                                         (to_signed)
    centres      (N, 2) int64 (row, col) of the pixels a training patch may centre on

One keyframe pair is all the data. Training draws `batch` random `patch`² windows whose centres lie
in the mask dilated by a 7×7 max filter, and minimises w_l1·L1 + w_adv·LSGAN + w_perc·perceptual.
A fraction of `tile`² tiles of the keyframe is held out: no training patch overlaps them, and the
L1 of the eval-mode network on patches inside them is the early-stopping signal (the best state by
that loss is kept; training stops after `patience` evaluations without improvement).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np

TRAIN_DEFAULTS: dict[str, Any] = dict(
    steps=1500, batch=40, patch=32, lr=4e-4, beta1=0.9, beta2=0.999, weight_decay=1e-5,
    w_l1=4.0, w_adv=0.0, w_perc=0.0, perceptual="none", disc_width=12, disc_layers=2,
    eval_every=50, patience=6, min_delta=1e-3, holdout=0.06, tile=64, val_patches=64,
    rot90=False, bf16=False, seed=0,
)


def to_signed(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 → (3, H, W) float32 in [-1, 1]."""
    import numpy as np

    return (np.asarray(rgb, np.float32).transpose(2, 0, 1) / 127.5 - 1.0).astype(np.float32)


def to_uint8(y: np.ndarray) -> np.ndarray:
    """(3, H, W) or (B, 3, H, W) float in [-1, 1] → (H, W, 3) / (B, H, W, 3) uint8."""
    import numpy as np

    y = np.asarray(y, np.float32)
    out = np.clip(np.rint((y + 1.0) * 127.5), 0, 255).astype(np.uint8)
    return np.moveaxis(out, -3, -1)


def texture_input(color: np.ndarray, mask: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """U_texture guidance (F, G_mask, G_pos): (H, W, 3) uint8, (H, W) bool, (H, W, 2) [0, 1] → (6, H, W) float32."""
    import numpy as np

    if color.shape[:2] != mask.shape or pos.shape[:2] != mask.shape:
        raise InputError(f"guidance: color {color.shape}, mask {mask.shape}, pos {pos.shape}; expected one H × W")
    return np.concatenate([to_signed(color), mask[None].astype(np.float32),
                           np.asarray(pos, np.float32).transpose(2, 0, 1)], 0)


def overlay_edges(rgb: np.ndarray, edge: np.ndarray) -> np.ndarray:
    """O' + G_edge: the (H, W, 3) uint8 image with the (H, W) bool edge pixels drawn black."""
    import numpy as np

    return np.where(edge[..., None], np.uint8(0), rgb).astype(np.uint8)


def outline_input(texture: np.ndarray, edge: np.ndarray, mask: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """U_outline guidance (O' + G_edge, G_mask, G_pos) → (6, H, W) float32; `texture` = O' (H, W, 3) uint8."""
    return texture_input(overlay_edges(texture, edge), mask, pos)


def patch_centres(mask: np.ndarray, dilate: int = 7) -> np.ndarray:
    """(N, 2) (row, col) of the pixels of `mask` dilated by a `dilate`² max filter."""
    import numpy as np
    from scipy.ndimage import maximum_filter

    grown = maximum_filter(mask.astype(np.uint8), size=dilate) > 0
    return np.argwhere(grown).astype(np.int64)


def split_holdout(centres: np.ndarray, shape: tuple[int, int], patch: int, tile: int, fraction: float,
                  rng) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hold out `fraction` of the `tile`² tiles that hold centres; returns (train centres, val centres, held mask).

    A training centre's patch never touches a held-out tile; a validation centre's patch lies inside one."""
    import numpy as np

    h, w = shape
    held = np.zeros((h, w), bool)
    if fraction <= 0:
        return centres, centres[:0], held
    ty, tx = centres[:, 0] // tile, centres[:, 1] // tile
    tiles = np.unique(ty * 100000 + tx)
    k = max(1, int(round(fraction * len(tiles))))
    if k >= len(tiles):
        raise InputError(f"keyframe: {len(tiles)} tiles of {tile} px hold the mask; expected more than the {k} held out")
    pick = rng.choice(tiles, size=k, replace=False)
    for t in pick:
        r, c = divmod(int(t), 100000)
        held[r * tile:(r + 1) * tile, c * tile:(c + 1) * tile] = True
    half = patch // 2
    y0 = np.clip(centres[:, 0] - half, 0, h - patch)
    x0 = np.clip(centres[:, 1] - half, 0, w - patch)
    integ = np.pad(held.astype(np.int64).cumsum(0).cumsum(1), ((1, 0), (1, 0)))
    inside = integ[y0 + patch, x0 + patch] - integ[y0, x0 + patch] - integ[y0 + patch, x0] + integ[y0, x0]
    return centres[inside == 0], centres[inside == patch * patch], held


def gather(x, y, centres: np.ndarray, patch: int):
    """Cut (B, C, p, p) guidance and (B, 3, p, p) target patches (torch tensors) around `centres`."""
    import numpy as np
    import torch

    _, h, w = x.shape
    half = patch // 2
    y0 = torch.from_numpy(np.clip(centres[:, 0] - half, 0, h - patch))
    x0 = torch.from_numpy(np.clip(centres[:, 1] - half, 0, w - patch))
    ar = torch.arange(patch)
    rows = (y0[:, None] + ar)[:, :, None].expand(-1, patch, patch)
    cols = (x0[:, None] + ar)[:, None, :].expand(-1, patch, patch)
    return x[:, rows, cols].permute(1, 0, 2, 3), y[:, rows, cols].permute(1, 0, 2, 3)


def _null_progress(items: Iterable, total: int | None = None, label: str = "") -> Iterator:
    return iter(items)


def train_patches(net_config: dict, x: np.ndarray, y: np.ndarray, centres: np.ndarray, settings: dict,
                  progress: Callable[..., Iterable] = _null_progress, vgg_state: dict | None = None,
                  log: Callable[[dict], None] | None = None, init: dict | None = None) -> tuple[Any, dict]:
    """Train a style U-Net on one keyframe pair; returns (best model in eval mode, report dict).

    `init`: a state dict of the same config to start from (a style prior); with it, 0 steps keep it as is.

    x (C, H, W) guidance, y (3, H, W) target (float32, see module doc), centres (N, 2) from
    patch_centres; `settings` overrides TRAIN_DEFAULTS; `progress(iterable, total, label)` as
    TaskContext.progress. Threads: tasks.common.torch_model.torch_threads(); device: tasks.style.style_net.pick_device()."""
    import copy

    import numpy as np
    import torch

    from tasks.common.torch_model import n_parameters, torch_threads
    from tasks.style.style_net import build, discriminator, perceptual_features, pick_device

    s = {**TRAIN_DEFAULTS, **settings}
    unknown = set(settings) - set(TRAIN_DEFAULTS)
    if unknown:
        raise ValueError(f"unknown training settings {sorted(unknown)}")
    t_start = time.perf_counter()
    torch.set_num_threads(torch_threads())
    torch.manual_seed(s["seed"])
    rng = np.random.default_rng(s["seed"])
    device = pick_device()
    h, w = x.shape[1:]
    p = int(s["patch"])
    if h < p or w < p:
        raise InputError(f"keyframe: {w}x{h} pixels; expected at least the {p}-pixel training patch")
    if p % 4:
        raise InputError(f"patch {p} px; expected a multiple of 4 (two downsamples)")
    train_c, val_c, held = split_holdout(centres, (h, w), p, int(s["tile"]), float(s["holdout"]), rng)
    if len(train_c) == 0:
        raise InputError("keyframe: no patch centre left for training; expected a non-empty mask")
    if int(s["steps"]) == 0 and init is None:
        raise InputError("steps = 0 without a style prior; expected at least one step, or prior weights to keep")
    if len(val_c):
        val_c = val_c[rng.choice(len(val_c), size=min(len(val_c), int(s["val_patches"])), replace=False)]
    xt = torch.from_numpy(np.ascontiguousarray(x, np.float32))
    yt = torch.from_numpy(np.ascontiguousarray(y, np.float32))
    cl = torch.channels_last

    model = build(**net_config)
    if init is not None:
        model.load_state_dict(init)
    model = model.to(device=device, memory_format=cl)
    opt = torch.optim.Adam(model.parameters(), lr=s["lr"], betas=(s["beta1"], s["beta2"]), weight_decay=s["weight_decay"])
    disc = d_opt = None
    if s["w_adv"] > 0:
        disc = discriminator(s["disc_width"], s["disc_layers"]).to(device=device, memory_format=cl)
        d_opt = torch.optim.Adam(disc.parameters(), lr=s["lr"], betas=(s["beta1"], s["beta2"]),
                                 weight_decay=s["weight_decay"])
    feats = perceptual_features(s["perceptual"], s["seed"], vgg_state) if s["w_perc"] > 0 else None
    if feats is not None:
        feats = feats.to(device=device, memory_format=cl)
    amp = dict(device_type="cuda" if device == "cuda" else "cpu", dtype=torch.bfloat16, enabled=bool(s["bf16"]))

    if len(val_c):
        vx, vy = gather(xt, yt, val_c, p)
        vx, vy = vx.to(device).contiguous(memory_format=cl), vy.to(device)

    def val_loss() -> float:
        model.eval()
        with torch.inference_mode():
            out = torch.cat([model(vx[i:i + 64]).float() for i in range(0, len(vx), 64)])
        model.train()
        return float((out - vy).abs().mean())

    curve: list[dict] = []
    best = {"loss": math.inf, "step": 0, "state": None}
    if init is not None and len(val_c):  # the prior itself is the state to beat
        best.update(loss=val_loss(), state=copy.deepcopy(model.state_dict()))
    bad = 0
    window: dict[str, list[float]] = {"l1": [], "adv": [], "perc": [], "d": []}
    t_train = time.perf_counter()
    val_seconds = 0.0
    steps_done = 0
    stopped = "steps"
    for step in progress(range(int(s["steps"])), total=int(s["steps"]), label="train"):
        idx = rng.integers(len(train_c), size=int(s["batch"]))
        bx, by = gather(xt, yt, train_c[idx], p)
        if s["rot90"]:
            k = int(rng.integers(4))
            bx, by = torch.rot90(bx, k, (2, 3)), torch.rot90(by, k, (2, 3))
        bx, by = bx.to(device).contiguous(memory_format=cl), by.to(device).contiguous(memory_format=cl)
        with torch.autocast(**amp):
            out = model(bx)
        out = out.float()
        loss_l1 = (out - by).abs().mean()
        loss = s["w_l1"] * loss_l1
        window["l1"].append(float(loss_l1.detach()))
        if feats is not None:
            with torch.autocast(**amp):
                fo, ft = feats(out), feats(by)
            lp = sum((a.float() - b.float()).abs().mean() for a, b in zip(fo, ft)) / len(fo)
            loss = loss + s["w_perc"] * lp
            window["perc"].append(float(lp.detach()))
        if disc is not None:
            with torch.autocast(**amp):
                g_adv = ((disc(out).float() - 1) ** 2).mean()
            loss = loss + s["w_adv"] * g_adv
            window["adv"].append(float(g_adv.detach()))
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        if disc is not None:
            with torch.autocast(**amp):
                d_loss = 0.5 * (((disc(by).float() - 1) ** 2).mean() + (disc(out.detach()).float() ** 2).mean())
            d_opt.zero_grad(set_to_none=True)
            d_loss.backward()
            d_opt.step()
            window["d"].append(float(d_loss.detach()))
        steps_done = step + 1
        if steps_done % int(s["eval_every"]) == 0 or steps_done == int(s["steps"]):
            point: dict[str, Any] = {"step": steps_done, "seconds": round(time.perf_counter() - t_train, 2)}
            point.update({k: round(sum(v) / len(v), 5) for k, v in window.items() if v})
            window = {k: [] for k in window}
            if len(val_c):
                t_val = time.perf_counter()
                vl = val_loss()
                val_seconds += time.perf_counter() - t_val
                point["val_l1"] = round(vl, 5)
                if vl < best["loss"] - s["min_delta"]:
                    best.update(loss=vl, step=steps_done, state=copy.deepcopy(model.state_dict()))
                    bad = 0
                else:
                    bad += 1
            curve.append(point)
            if log is not None:
                log(point)
            if len(val_c) and bad >= int(s["patience"]):
                stopped = "early"
                break
    train_seconds = time.perf_counter() - t_train - val_seconds
    if best["state"] is not None:
        model.load_state_dict(best["state"])
    else:
        best["step"] = steps_done
    model.eval()
    report = {
        "config": model.config, "settings": s, "parameters": n_parameters(model), "device": device,
        "threads": torch.get_num_threads(), "train_centres": int(len(train_c)), "val_patches": int(len(val_c)),
        "held_out_fraction_of_mask": round(float(held[tuple(centres.T)].mean()) if len(centres) else 0.0, 4),
        "steps": steps_done, "stopped": stopped, "from_prior": init is not None, "best_step": best["step"],
        "best_val_l1": None if best["state"] is None else round(best["loss"], 5),
        "train_seconds": round(train_seconds, 2), "val_seconds": round(val_seconds, 2),
        "steps_per_second": round(steps_done / max(train_seconds, 1e-9), 3),
        "seconds": round(time.perf_counter() - t_start, 2), "curve": curve,
    }
    model.held_out = held  # (H, W) bool: the tiles no training patch saw (for scoring)
    return model, report


def prepare_for_inference(model):
    """Fuse batch norms into the convs and move to channels-last on the picked device; returns the model."""
    import torch

    from tasks.style.style_net import fuse_for_inference, pick_device

    model = fuse_for_inference(model)
    return model.to(device=pick_device(), memory_format=torch.channels_last)


def infer(model, x: np.ndarray, batch: int = 2, bf16: bool = False, crop: int | None = None) -> np.ndarray:
    """Run a (fused, eval) U-Net on full frames: (B, C, H, W) or (C, H, W) float32 → (B, 3, H, W) / (3, H, W) float32.

    Frames are padded to a multiple of 4 (RGB by edge replication, mask and pos by zeros) and sent
    `batch` at a time; bf16 autocast runs ~2× faster than fp32 at ~0.4/255 error on CPUs with AMX, 7-10×
    slower on CPUs without native bf16 (AVX2 only). With `crop` (pixels) a batch runs only on the box
    of its masks (channel 3) grown by the net's receptive radius plus `crop`, on the 4-pixel grid:
    inside the box the output is the full frame's (a plain conv net sees nothing farther); outside it
    is the input RGB. RIC nets depend on the frame's centre, so they always run on full frames."""
    import numpy as np
    import torch

    from tasks.common.torch_model import torch_threads
    from tasks.style.style_net import receptive_radius

    single = x.ndim == 3
    xs = x[None] if single else x
    n, c, h, w = xs.shape
    m = getattr(model, "multiple", 4)
    cfg = getattr(model, "config", {})
    reach = None if crop is None or cfg.get("ric", "none") != "none" else receptive_radius(cfg) + int(crop)
    dev = next(model.parameters()).device
    torch.set_num_threads(torch_threads())
    out = np.clip(xs[:, :3], -1.0, 1.0).astype(np.float32)
    with torch.inference_mode(), torch.autocast(device_type=dev.type, dtype=torch.bfloat16, enabled=bf16):
        for i in range(0, n, max(1, batch)):
            xb = xs[i:i + batch]
            y0, y1, x0, x1 = mask_window(xb[:, 3] > 0.5, reach, m)
            if y1 <= y0:
                continue  # no mask in these frames: nothing the crop would keep
            win = xb[:, :, y0:y1, x0:x1]
            ph, pw = -win.shape[2] % m, -win.shape[3] % m
            if ph or pw:
                rgb = np.pad(win[:, :3], ((0, 0), (0, 0), (0, ph), (0, pw)), mode="edge")
                rest = np.pad(win[:, 3:], ((0, 0), (0, 0), (0, ph), (0, pw)))
                win = np.concatenate([rgb, rest], 1)
            t = torch.from_numpy(np.ascontiguousarray(win, np.float32)).to(dev)
            y = model(t.contiguous(memory_format=torch.channels_last)).float().cpu().numpy()
            out[i:i + batch, :, y0:y1, x0:x1] = y[:, :, :y1 - y0, :x1 - x0]
    return out[0] if single else out


def mask_window(masks: np.ndarray, reach: int | None, m: int) -> tuple[int, int, int, int]:
    """Rows y0:y1 and cols x0:x1 of (B, H, W) masks' box grown by `reach` (None: the whole frame), starts on
    the `m` grid; an empty box when `reach` is set and no mask pixel is on."""
    import numpy as np

    h, w = masks.shape[1:]
    if reach is None:
        return 0, h, 0, w
    any_ = masks.any(0)
    rows, cols = np.flatnonzero(any_.any(1)), np.flatnonzero(any_.any(0))
    if not len(rows):
        return 0, 0, 0, 0
    y0, x0 = max(0, rows[0] - reach) // m * m, max(0, cols[0] - reach) // m * m
    return int(y0), int(min(h, rows[-1] + 1 + reach)), int(x0), int(min(w, cols[-1] + 1 + reach))


def save_weights(path, model, **extra: Any) -> None:
    """Write {"format", "config", "state_dict" (fp32, un-fused), **extra} to `path` (a weights.pt)."""
    import torch

    from tasks.style.style_net import FORMAT

    state = {k: v.detach().float().cpu().clone() if v.is_floating_point() else v.detach().cpu().clone()
             for k, v in model.state_dict().items()}
    torch.save({"format": FORMAT, "config": model.config, "state_dict": state, **extra}, path)


def load_weights(path, role: str):  # -> torch.nn.Module (fused, eval, channels-last, on the picked device)
    """Load a weights.pt (or a directory holding one) written by save_weights; InputError (one line) otherwise."""
    from tasks.common.torch_model import load_network
    from tasks.style.style_net import FORMAT, build

    expected = f"expected a weights.pt written by train_texture / train_outline (format {FORMAT!r})"
    model, _ = load_network(path, role, FORMAT, "spinup style U-Net", expected, build)
    return prepare_for_inference(model)


def prior_state(path, config: dict, role: str) -> dict:
    """The state dict of style prior weights `path` (a weights.pt or a directory holding one) for a net of
    `config`; InputError (one line) when the prior was trained for another shape."""
    from tasks.common.torch_model import load_network
    from tasks.style.style_net import FORMAT, build

    expected = f"expected a weights.pt written by train_style_prior (format {FORMAT!r})"
    model, doc = load_network(path, role, FORMAT, "spinup style U-Net", expected, build)
    want = {k: list(v) if isinstance(v, tuple) else v for k, v in build(**config).config.items()}
    got = {k: list(v) if isinstance(v, tuple) else v for k, v in doc["config"].items()}
    if want != got:
        diff = sorted(k for k in set(want) | set(got) if want.get(k) != got.get(k))
        raise InputError(f"{role}: the prior's net differs in {', '.join(diff)} "
                         f"({', '.join(f'{k}={got.get(k)}' for k in diff)}); expected the net these params describe "
                         f"({', '.join(f'{k}={want.get(k)}' for k in diff)}), or options.style_prior = \"none\"")
    return model.state_dict()


def read_vgg(path) -> dict:
    """Read a torchvision VGG19 state dict from a local file (or the only *.pt / *.pth in a directory)."""
    from pathlib import Path

    import torch

    path = Path(path)
    if path.is_dir():
        files = sorted([*path.glob("*.pt"), *path.glob("*.pth")])
        if len(files) != 1:
            raise InputError(f"vgg: directory {path} holds {len(files)} .pt/.pth files; expected exactly one")
        path = files[0]
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001
        raise InputError(f"vgg: {path} cannot be read as a torch file ({type(e).__name__}); expected VGG19 weights") from None
    if not isinstance(state, dict):
        raise InputError(f"vgg: {path} holds a {type(state).__name__}; expected a VGG19 state dict")
    return state
