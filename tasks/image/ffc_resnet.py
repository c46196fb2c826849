"""FFC-ResNet: LaMa's generator (Suvorov et al. 2022) as a contour-line segmenter (paper §3.1).

Input (B, 4, H, W): RGB scaled to [-1, 1] and the mask in {0, 1}; output (B, 1, H, W) logits of
the contour mask M_c. A 7×7 stem, `downsamples` stride-2 convs, `blocks` residual blocks of fast
Fourier convolutions, as many stride-2 transposed convs back up, and a 7×7 head. Each FFC splits
its channels into a local part (3×3 convs) and a global part whose spectral transform mixes every
pixel with every other (1×1 conv on the real and imaginary parts of rfft2), so one block already
sees the whole drawing: whether a dark stroke is an outline depends on where it lies on the figure.
An optional skip from the stem into the head keeps the stroke edges sharp at full resolution.

Importing tasks must not load torch, so the torch modules are defined on first use by `_nn()`.
"""

from __future__ import annotations

import functools
from types import SimpleNamespace
from typing import Any

FORMAT = "spinup-ffc-contour-1"  # the "format" key of a weights file this module can load
DEFAULTS: dict[str, Any] = dict(width=16, blocks=4, downsamples=3, ratio=0.75, max_width=128, skip=True,
                                in_channels=4)


@functools.cache
def _nn() -> SimpleNamespace:
    """Define the torch modules (once); returns them as a namespace."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    def conv_bn(cin: int, cout: int, k: int, stride: int = 1, pad: str = "zeros", relu: bool = True) -> nn.Sequential:
        """Conv (no bias) + batch norm (+ ReLU); the norm folds into the conv for inference."""
        layers: list[nn.Module] = [nn.Conv2d(cin, cout, k, stride, k // 2, bias=False, padding_mode=pad),
                                   nn.BatchNorm2d(cout)]
        if relu:
            layers.append(nn.ReLU(inplace=True))
        return nn.Sequential(*layers)

    class FourierUnit(nn.Module):
        """Global mixing: rfft2 → 1×1 conv + BN + ReLU on stacked (real, imag) → irfft2; (B, C, H, W) → same."""

        def __init__(self, channels: int):
            super().__init__()
            self.conv = conv_bn(2 * channels, 2 * channels, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            h, w = x.shape[-2:]
            spec = torch.fft.rfft2(x.float(), norm="ortho")  # fp32 whatever the caller's dtype
            z = self.conv(torch.cat([spec.real, spec.imag], dim=1))
            re, im = z.chunk(2, dim=1)
            return torch.fft.irfft2(torch.complex(re.float(), im.float()), s=(h, w), norm="ortho").to(x.dtype)

    class SpectralTransform(nn.Module):
        """LaMa's spectral branch: 1×1 reduce to half, x + FourierUnit(x), 1×1 expand; (B, Cin, H, W) → (B, Cout, H, W)."""

        def __init__(self, cin: int, cout: int):
            super().__init__()
            mid = max(1, cout // 2)
            self.reduce = conv_bn(cin, mid, 1)
            self.fu = FourierUnit(mid)
            self.expand = nn.Conv2d(mid, cout, 1, bias=False)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            x = self.reduce(x)
            return self.expand(x + self.fu(x))

    class FFC(nn.Module):
        """Fast Fourier convolution on a (local, global) split: out_l = l2l(x_l) + g2l(x_g), out_g = l2g(x_l) + spectral(x_g)."""

        def __init__(self, channels: int, ratio: float):
            super().__init__()
            self.cg = cg = int(round(channels * ratio))
            self.cl = cl = channels - cg
            pad = "reflect"  # as LaMa: zero padding would draw false edges along the image border
            self.l2l = nn.Conv2d(cl, cl, 3, padding=1, bias=False, padding_mode=pad) if cl else None
            self.g2l = nn.Conv2d(cg, cl, 3, padding=1, bias=False, padding_mode=pad) if cl and cg else None
            self.l2g = nn.Conv2d(cl, cg, 3, padding=1, bias=False, padding_mode=pad) if cl and cg else None
            self.g2g = SpectralTransform(cg, cg) if cg else None
            self.bn_l = nn.BatchNorm2d(cl) if cl else None
            self.bn_g = nn.BatchNorm2d(cg) if cg else None

        def forward(self, xl: torch.Tensor, xg: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
            yl, yg = xl, xg
            if self.cl:
                yl = self.l2l(xl)
                if self.g2l is not None:
                    yl = yl + self.g2l(xg)
                yl = F.relu(self.bn_l(yl), inplace=True)
            if self.cg:
                yg = self.g2g(xg)
                if self.l2g is not None:
                    yg = yg + self.l2g(xl)
                yg = F.relu(self.bn_g(yg), inplace=True)
            return yl, yg

    class FFCBlock(nn.Module):
        """Residual block of two FFCs on a (local, global) channel split."""

        def __init__(self, channels: int, ratio: float):
            super().__init__()
            self.a = FFC(channels, ratio)
            self.b = FFC(channels, ratio)

        def forward(self, x: tuple[torch.Tensor, torch.Tensor]) -> tuple[torch.Tensor, torch.Tensor]:
            xl, xg = x
            yl, yg = self.b(*self.a(xl, xg))
            return xl + yl, xg + yg

    class FFCResNet(nn.Module):
        """(B, 4, H, W) drawing + mask → (B, 1, H, W) contour logits; H, W divisible by 2^downsamples."""

        def __init__(self, width: int, blocks: int, downsamples: int, ratio: float, max_width: int, skip: bool,
                     in_channels: int):
            super().__init__()
            self.stem = conv_bn(in_channels, width, 7, pad="reflect")
            widths = [min(width * 2**i, max_width) for i in range(downsamples + 1)]
            self.down = nn.Sequential(*[conv_bn(widths[i], widths[i + 1], 3, stride=2) for i in range(downsamples)])
            self.split = widths[-1] - int(round(widths[-1] * ratio))  # local channels come first
            self.blocks = nn.Sequential(*[FFCBlock(widths[-1], ratio) for _ in range(blocks)])
            ups: list[nn.Module] = []
            for i in range(downsamples, 0, -1):
                ups += [nn.ConvTranspose2d(widths[i], widths[i - 1], 3, 2, 1, output_padding=1, bias=False),
                        nn.BatchNorm2d(widths[i - 1]), nn.ReLU(inplace=True)]
            self.up = nn.Sequential(*ups)
            self.skip = skip
            self.head = nn.Sequential(conv_bn(2 * width if skip else width, width, 3, pad="reflect"),
                                      nn.Conv2d(width, 1, 7, padding=3, padding_mode="reflect"))

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            s = self.stem(x)
            z = self.down(s)
            zl, zg = self.blocks((z[:, : self.split], z[:, self.split :]))
            y = self.up(torch.cat([zl, zg], dim=1))
            if self.skip:
                y = torch.cat([y, s], dim=1)
            return self.head(y)

    return SimpleNamespace(FFCResNet=FFCResNet, FourierUnit=FourierUnit, FFC=FFC)


def build(**config: Any):  # -> torch.nn.Module
    """Build an untrained FFC-ResNet from config keys (see DEFAULTS); the module carries `.config` and `.multiple`."""
    unknown = set(config) - set(DEFAULTS)
    if unknown:
        raise ValueError(f"unknown FFC-ResNet config keys {sorted(unknown)}")
    cfg = {**DEFAULTS, **config}
    model = _nn().FFCResNet(**cfg)
    model.config = cfg
    model.multiple = 2 ** cfg["downsamples"]
    return model


def fuse_for_inference(model):
    """Fold every Conv→BN pair of `model` (set to eval) into the conv; BN after a sum of convs stays. Returns it."""
    from tasks.common.torch_model import fold_batch_norms

    return fold_batch_norms(model)


def to_input(rgb, mask):
    """Stack (B, 3, H, W) RGB in 0..255 and (B, 1, H, W) mask in {0, 1} into the (B, 4, H, W) float input."""
    import torch

    return torch.cat([rgb.float() / 127.5 - 1.0, mask.float()], dim=1)
