"""Stylisation networks of paper §3.4: RIC convolution, the Futschik/Texler U-Net, a PatchGAN, perceptual features.

Arrays and tensors (B = batch, C = channels, H × W = image):

    generator input   (B, C_in, H, W) float: RGB in [-1, 1], mask in {0, 1}, pos (x, y) in [0, 1]
    generator output  (B, 3, H, W) float RGB in [-1, 1]; H, W must divide by `multiple` (4)
    discriminator     (B, 3, h, w) RGB → (B, 1, h/4 - 1, w/4 - 1) LSGAN scores
    perceptual        (B, 3, h, w) RGB in [-1, 1] → list of feature maps

U-Net (Futschik et al. 2019 as Texler et al. 2020 train it; `widths` = (stem, down1, down2, res, up1, up2)):
stem conv k_outer → two downsamples (stride-2 conv, or 2×2 max-pool + conv for RIC nets) → `blocks`
residual blocks → two (nearest ×2 upsample, concat skip, conv) → conv k_outer → `smoothers` 3×3 convs →
1×1 conv + tanh. Batch norm, ReLU, no conv biases. The authors' "paper" net is widths (32, 64, 128,
128, 128, 64), 7 blocks, k_outer 7; our default is far narrower (see tasks/style/train_texture.py).

RIC convolution (Mo et al. 2024, as DrawingSpinUp runs it): a 3×3 deformable convolution with fixed
offsets. Its centre tap stays on the output pixel; the 8 outer taps lie on the unit circle at angles
θ + k·π/4, θ = atan2(y - cy, x - cx) the polar angle of the output pixel about the feature map's
centre. Rotating the input by a multiple of 90° about the centre rotates the output the same way
(exactly, as bilinear sampling commutes with those rotations). Sampling is one grid_sample per layer
with one fixed offset field per feature-map size, followed by a 1×1 convolution over (C_in × 9)
(rank 0), or an exact/low-rank rewrite as one plain conv plus a per-pixel weighted sum (rank J).
`ric` = "all" puts RIC convs everywhere but the head (the authors' U_texture), "inner" only below
full resolution, "none" nowhere. On this CPU a RIC layer costs ~20-30× a oneDNN 3×3 conv (the tap
gather is memory-bound), so the RIC generator trains ~30× and infers ~10× slower than the plain one.

Importing this module must not load torch: the torch classes are defined on first use by `_nn()`.
"""

from __future__ import annotations

import functools
import os
from types import SimpleNamespace
from typing import Any

from spinup.errors import InputError

FORMAT = "spinup-style-unet-1"  # the "format" key of the weights files train_texture / train_outline write
DEFAULTS: dict[str, Any] = dict(in_channels=6, widths=(16, 32, 64, 64, 64, 32), blocks=4, k_outer=3, smoothers=2,
                                ric="none", ric_rank=0, norm="batch", residual=False)
PAPER: dict[str, Any] = dict(widths=(32, 64, 128, 128, 128, 64), blocks=7, k_outer=7, smoothers=2)
RIC_MODES = ("none", "inner", "all")  # where the generator uses RIC convs: nowhere, below full resolution, everywhere
_TAP_ORDER = (5, 8, 7, 6, 3, 0, 1, 2)  # 3×3 kernel slot (row-major) of outer tap k at angle k·π/4, y down


def pick_device(value: str | None = None) -> str:
    """Return "cuda" or "cpu" from SPINUP_DEVICE (auto | cpu | cuda; auto: cuda when present). Not a task param."""
    v = (value if value is not None else os.environ.get("SPINUP_DEVICE", "auto")).strip().lower() or "auto"
    if v not in ("auto", "cpu", "cuda"):
        raise InputError(f"SPINUP_DEVICE={v!r}; expected auto, cpu or cuda")
    import torch

    if v == "cuda" and not torch.cuda.is_available():
        raise InputError("SPINUP_DEVICE=cuda but torch sees no CUDA device; expected auto or cpu here")
    if v == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    return v


@functools.cache
def bf16_native() -> bool:
    """Return whether this CPU computes bfloat16 natively (AMX or avx512_bf16); torch emulates it otherwise."""
    import torch

    try:
        return bool(torch.ops.mkldnn._is_mkldnn_bf16_supported())
    except (AttributeError, RuntimeError):
        return False


def warn_bf16(warn, bf16: bool) -> None:
    """Call `warn(message)` when bf16 autocast is asked for on a CPU that only emulates it."""
    if bf16 and pick_device() == "cpu" and not bf16_native():
        warn("bf16 = true on a CPU without native bfloat16 (no AMX / avx512_bf16): the network passes run "
             "7-10x slower than fp32 here; expected bf16 = false on this machine")


def ric_grid(h: int, w: int):  # -> torch.Tensor (1, 9·h, w, 2)
    """grid_sample grid (align_corners=True) of the 9 RIC taps of every pixel of an h × w map.

    Rows [k·h, (k+1)·h) hold tap k in 3×3 row-major kernel order (slot 4 = the centre itself)."""
    import math

    import torch

    yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    theta = torch.atan2(yy - (h - 1) / 2, xx - (w - 1) / 2)
    taps = [None] * 9
    taps[4] = (xx, yy)
    for k, slot in enumerate(_TAP_ORDER):
        a = theta + k * math.pi / 4
        taps[slot] = (xx + torch.cos(a), yy + torch.sin(a))
    gx = torch.cat([t[0] for t in taps], 0) * (2 / max(w - 1, 1)) - 1
    gy = torch.cat([t[1] for t in taps], 0) * (2 / max(h - 1, 1)) - 1
    return torch.stack([gx, gy], -1)[None].float()


def _tap_matrix(theta):  # -> torch.Tensor (N, 9, 9) float64
    """Bilinear weights of each RIC tap slot (rows, 3×3 row-major) over the 3×3 neighbours (cols), per angle."""
    import math

    import torch

    a = torch.zeros(theta.numel(), 9, 9, dtype=torch.float64)
    a[:, 4, 4] = 1.0
    for k, slot in enumerate(_TAP_ORDER):
        ang = theta.reshape(-1).double() + k * math.pi / 4
        dx, dy = torch.cos(ang), torch.sin(ang)
        for r in range(3):
            for c in range(3):
                a[:, slot, 3 * r + c] = torch.relu(1 - (dy - (r - 1)).abs()) * torch.relu(1 - (dx - (c - 1)).abs())
    return a


@functools.cache
def ric_basis(rank: int):  # -> torch.Tensor (rank, 9, 9) float32
    """Top-`rank` orthonormal basis of the RIC tap matrices A(θ) over θ ∈ [0, 2π) (SVD of 2880 angles)."""
    import math

    import torch

    theta = torch.arange(2880, dtype=torch.float64) * (2 * math.pi / 2880)
    _, _, vh = torch.linalg.svd(_tap_matrix(theta).reshape(-1, 81), full_matrices=False)
    return vh[:rank].reshape(rank, 9, 9).float()


def ric_coefficients(h: int, w: int, rank: int):  # -> torch.Tensor (rank, h, w) float32
    """Per-pixel coefficients c_j of A(θ(p)) on ric_basis(rank) for an h × w map."""
    import torch

    yy, xx = torch.meshgrid(torch.arange(h, dtype=torch.float64), torch.arange(w, dtype=torch.float64), indexing="ij")
    theta = torch.atan2(yy - (h - 1) / 2, xx - (w - 1) / 2)
    basis = ric_basis(rank).double().reshape(rank, 81)
    return (_tap_matrix(theta).reshape(-1, 81) @ basis.T).T.reshape(rank, h, w).float()


@functools.cache
def _nn() -> SimpleNamespace:
    """Define the torch modules (once); returns them as a namespace."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    class RICConv2d(nn.Module):
        """RIC 3×3 convolution, stride 1: (B, C_in, H, W) → (B, C_out, H, W); weight (C_out, C_in, 3, 3) like a conv.

        rank 0: sample the 9 taps with grid_sample, then a 1×1 conv over C_in·9 (the definition).
        rank J > 0: the per-pixel tap matrix A(θ) (9 taps × 3×3 neighbours, bilinear) is written as
        Σ_j c_j(θ) B_j on the top-J singular basis B_j of A over all θ; the layer is then one plain 3×3
        conv with J·C_out outputs (weights B_j·W) and a per-pixel sum weighted by c_j. J = 15 is exact
        (A has rank 15); J = 8 keeps 99.8 % of A's energy; any J ending on a gap of the spectrum (8, 13,
        15) keeps 90° rotation equivariance exactly."""

        def __init__(self, cin: int, cout: int, bias: bool = False, rank: int = 0):
            super().__init__()
            self.weight = nn.Parameter(torch.empty(cout, cin, 3, 3))
            nn.init.kaiming_uniform_(self.weight, a=5 ** 0.5)
            self.bias = nn.Parameter(torch.zeros(cout)) if bias else None
            self.rank = int(rank)
            self._cache: dict[tuple, torch.Tensor] = {}

        def fixed(self, what: str, h: int, w: int, device, dtype) -> torch.Tensor:
            key = (what, h, w, str(device), dtype)
            if key not in self._cache:
                t = ric_grid(h, w) if what == "grid" else ric_coefficients(h, w, self.rank)
                self._cache[key] = t.to(device=device, dtype=dtype)
            return self._cache[key]

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            b, c, h, w = x.shape
            co = self.weight.shape[0]
            if self.rank <= 0:
                g = self.fixed("grid", h, w, x.device, x.dtype).expand(b, -1, -1, -1)
                taps = F.grid_sample(x, g, mode="bilinear", padding_mode="border", align_corners=True)
                taps = taps.view(b, c * 9, h, w)  # channel c·9 + slot: the layout of weight.view(C_out, C_in·9)
                wt = self.weight.reshape(co, c * 9, 1, 1)
                y = F.conv2d(taps, wt.to(taps.dtype))
            else:
                basis = ric_basis(self.rank).to(device=x.device, dtype=self.weight.dtype)  # (J, 9 slots, 9 nbrs)
                wb = torch.einsum("jsm,ocs->jocm", basis, self.weight.reshape(co, c, 9)).reshape(-1, c, 3, 3)
                z = F.conv2d(F.pad(x, (1, 1, 1, 1), mode="replicate"), wb.to(x.dtype))
                coef = self.fixed("coef", h, w, x.device, z.dtype)  # (J, H, W)
                y = torch.einsum("bjohw,jhw->bohw", z.view(b, self.rank, co, h, w), coef)
            if self.bias is not None:
                y = y + self.bias.to(y.dtype).view(1, -1, 1, 1)
            return y

    def conv(cin: int, cout: int, k: int, ric: int | None, stride: int = 1) -> nn.Module:
        """RIC conv of rank `ric` for 3×3 stride-1 layers when `ric` is not None, a plain conv otherwise."""
        if ric is not None and k == 3 and stride == 1:
            return RICConv2d(cin, cout, rank=ric)
        return nn.Conv2d(cin, cout, k, stride, k // 2, bias=False, padding_mode="replicate" if stride == 1 else "zeros")

    class ConvNorm(nn.Sequential):
        """conv (RIC or plain) → batch norm (or nothing) → ReLU (optional)."""

        def __init__(self, cin: int, cout: int, k: int, ric: int | None, norm: str, relu: bool = True, stride: int = 1):
            layers: list[nn.Module] = [conv(cin, cout, k, ric, stride)]
            layers.append(nn.BatchNorm2d(cout) if norm == "batch" else nn.Identity())
            if relu:
                layers.append(nn.ReLU(inplace=True))
            super().__init__(*layers)

    class ResBlock(nn.Module):
        """x + BN(conv(ReLU(BN(conv(x))))): (B, C, H, W) → same."""

        def __init__(self, ch: int, ric: int | None, norm: str):
            super().__init__()
            self.body = nn.Sequential(ConvNorm(ch, ch, 3, ric, norm), ConvNorm(ch, ch, 3, ric, norm, relu=False))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return x + self.body(x)

    class StyleUNet(nn.Module):
        """(B, C_in, H, W) guidance → (B, 3, H, W) RGB in [-1, 1]; H, W divisible by 4."""

        def __init__(self, in_channels: int, widths: tuple, blocks: int, k_outer: int, smoothers: int, ric: bool,
                     norm: str, residual: bool, ric_rank: int):
            super().__init__()
            if ric not in RIC_MODES:
                raise ValueError(f"ric must be one of {RIC_MODES}, got {ric!r}")
            rr = ric != "none"  # max-pool downsampling and 3×3 outer convs
            inner = int(ric_rank) if rr else None  # RIC at 1/2 and 1/4 resolution
            ric = inner if ric == "all" else None  # RIC at full resolution too
            s, d1, d2, r, u1, u2 = (int(v) for v in widths)
            ko = 3 if rr else k_outer  # the RIC generator is 3×3 throughout
            self.residual = residual
            self.stem = ConvNorm(in_channels, s, ko, ric, norm)
            if rr:  # downsample by max-pooling, every conv stride 1
                self.down1 = nn.Sequential(nn.MaxPool2d(2), ConvNorm(s, d1, 3, inner, norm))
                self.down2 = nn.Sequential(nn.MaxPool2d(2), ConvNorm(d1, d2, 3, inner, norm))
            else:
                self.down1 = ConvNorm(s, d1, 3, ric, norm, stride=2)
                self.down2 = ConvNorm(d1, d2, 3, ric, norm, stride=2)
            self.proj = ConvNorm(d2, r, 1, None, norm) if r != d2 else nn.Identity()
            self.blocks = nn.Sequential(*[ResBlock(r, inner, norm) for _ in range(blocks)])
            self.up1 = ConvNorm(r + d1, u1, 3, inner, norm)
            self.up2 = ConvNorm(u1 + s, u2, 3, ric, norm)
            self.outer = ConvNorm(u2, u2, ko, ric, norm)
            self.smooth = nn.Sequential(*[ConvNorm(u2, u2, 3, ric, norm) for _ in range(smoothers)])
            self.head = nn.Conv2d(u2, 3, 1, bias=True)  # the last conv: never RIC

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            s0 = self.stem(x)
            s1 = self.down1(s0)
            z = self.blocks(self.proj(self.down2(s1)))
            z = self.up1(torch.cat([F.interpolate(z, scale_factor=2.0, mode="nearest"), s1], 1))
            z = self.up2(torch.cat([F.interpolate(z, scale_factor=2.0, mode="nearest"), s0], 1))
            y = self.head(self.smooth(self.outer(z)))
            if self.residual:  # predict a change of the input colour (channels 0..2)
                return torch.clamp(x[:, :3].to(y.dtype) + y, -1.0, 1.0)
            return torch.tanh(y)

    class PatchGAN(nn.Module):
        """Small LSGAN PatchGAN (instance norm, `width` filters, `layers` stride-2 convs): (B, 3, h, w) → (B, 1, h', w')."""

        def __init__(self, width: int = 12, layers: int = 2):
            super().__init__()
            mods: list[nn.Module] = [nn.Conv2d(3, width, 4, 2, 1), nn.LeakyReLU(0.2, True)]
            ch = width
            for _ in range(layers - 1):
                mods += [nn.Conv2d(ch, ch * 2, 4, 2, 1), nn.InstanceNorm2d(ch * 2), nn.LeakyReLU(0.2, True)]
                ch *= 2
            mods.append(nn.Conv2d(ch, 1, 4, 1, 1))
            self.net = nn.Sequential(*mods)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.net(x)

    class Features(nn.Module):
        """VGG19's first layers (conv1_1, relu1_2, conv2_1 = torchvision features[0], [3], [5]): RGB [-1, 1] → 3 maps.

        Weights are fixed: random (Kaiming, seeded) or loaded from a torchvision VGG19 state dict."""

        MEAN = (0.485, 0.456, 0.406)
        STD = (0.229, 0.224, 0.225)

        def __init__(self, state: dict | None = None, seed: int = 0, widths: tuple = (64, 64, 128)):
            super().__init__()
            a, b, c = widths
            self.c1, self.c2, self.c3 = nn.Conv2d(3, a, 3, 1, 1), nn.Conv2d(a, b, 3, 1, 1), nn.Conv2d(b, c, 3, 1, 1)
            if state is None:
                gen = torch.Generator().manual_seed(int(seed))
                for m in (self.c1, self.c2, self.c3):
                    fan_in = m.weight[0].numel()
                    with torch.no_grad():
                        m.weight.copy_(torch.randn(m.weight.shape, generator=gen) * (2.0 / fan_in) ** 0.5)
                        m.bias.zero_()
            else:
                self.load_vgg(state)
            self.register_buffer("mean", torch.tensor(self.MEAN).view(1, 3, 1, 1))
            self.register_buffer("std", torch.tensor(self.STD).view(1, 3, 1, 1))
            self.requires_grad_(False)
            self.eval()

        def load_vgg(self, state: dict) -> None:
            for name, idx in (("c1", 0), ("c2", 2), ("c3", 5)):
                for part in ("weight", "bias"):
                    key = next((k for k in (f"features.{idx}.{part}", f"{idx}.{part}") if k in state), None)
                    if key is None:
                        raise InputError(f"vgg: state dict lacks features.{idx}.{part}; expected torchvision VGG19 weights")
                    t = getattr(self, name)
                    if tuple(state[key].shape) != tuple(getattr(t, part).shape):
                        raise InputError(f"vgg: {key} has shape {tuple(state[key].shape)}, expected "
                                         f"{tuple(getattr(t, part).shape)} (torchvision VGG19)")
                    getattr(t, part).data.copy_(state[key].float())

        def forward(self, x: torch.Tensor) -> list[torch.Tensor]:
            x = ((x + 1) / 2 - self.mean) / self.std
            f0 = self.c1(x)
            f1 = F.relu(self.c2(F.relu(f0)))
            f2 = self.c3(F.max_pool2d(f1, 2))
            return [f0, f1, f2]

    return SimpleNamespace(RICConv2d=RICConv2d, StyleUNet=StyleUNet, PatchGAN=PatchGAN, Features=Features,
                           ConvNorm=ConvNorm)


def build(**config: Any):  # -> torch.nn.Module
    """Build an untrained U-Net from config keys (see DEFAULTS); the module carries `.config` and `.multiple`."""
    unknown = set(config) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown style U-Net config keys {sorted(unknown)}")
    cfg = {**DEFAULTS, **config}
    cfg["widths"] = tuple(int(v) for v in cfg["widths"])
    if len(cfg["widths"]) != 6:
        raise ValueError(f"widths needs 6 entries (stem, down1, down2, res, up1, up2), got {cfg['widths']}")
    model = _nn().StyleUNet(**cfg)
    model.config = {**cfg, "widths": list(cfg["widths"])}
    model.multiple = 4
    return model


def receptive_radius(config: dict) -> int:
    """Pixels from an output pixel to the farthest input pixel it depends on, for a build() config (+4 for the
    nearest-neighbour upsampling's offset)."""
    cfg = {**DEFAULTS, **config}
    ko = 3 if cfg["ric"] != "none" else int(cfg["k_outer"])
    full = 2 * (ko // 2) + 1 + 1 + int(cfg["smoothers"])  # stem, down1's conv, up2, outer, smoothers
    half = 1 + 1 + (1 if cfg["ric"] != "none" else 0)  # down2's conv, up1 (+ down1's conv after max-pool)
    quarter = 2 * int(cfg["blocks"]) + (1 if cfg["ric"] != "none" else 0)
    return full + 2 * half + 4 * quarter + 4


def ric_conv(cin: int, cout: int, rank: int = 0):  # -> torch.nn.Module
    """One RIC 3×3 convolution without bias: (B, cin, H, W) → (B, cout, H, W); rank 0 = grid_sample (see RICConv2d)."""
    return _nn().RICConv2d(cin, cout, rank=rank)


def discriminator(width: int = 12, layers: int = 2):  # -> torch.nn.Module
    """The PatchGAN discriminator (authors: 12 filters, 2 layers, instance norm)."""
    return _nn().PatchGAN(width, layers)


def perceptual_features(kind: str, seed: int = 0, state: dict | None = None):  # -> torch.nn.Module | None
    """Fixed feature extractor for the perceptual loss: kind "none" → None, "random" → seeded random
    VGG-shaped layers, "vgg" → VGG19 layers from `state` (a torchvision state dict read from a local file)."""
    if kind == "none":
        return None
    if kind == "random":
        return _nn().Features(None, seed)
    if kind == "vgg":
        if state is None:
            raise InputError("perceptual=vgg needs a VGG19 weights file (input 'vgg'); none was given")
        return _nn().Features(state)
    raise ValueError(f"unknown perceptual kind {kind!r}")


def fuse_for_inference(model):
    """Fold each eval-mode (conv or RIC conv) → batch norm pair of `model` into the conv; returns it in eval mode."""
    from tasks.common.torch_model import fold_batch_norms

    return fold_batch_norms(model, (_nn().RICConv2d,))
