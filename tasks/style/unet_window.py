"""Run a trained style U-Net on the character's window of each frame, 1.9-2.4x faster than the training graph.

tasks.style.style_net's graph (replicate padding before every stride-1 conv, nearest upsampling,
concat) is what training runs; here the same fused weights run as a leaner graph that computes the
same sums:
- **zero-padded convs** (oneDNN pads inside the conv; replicate padding was a copy of every feature
  map, a quarter of the time). The window reaches the net's receptive radius beyond every pixel it
  keeps, so no padded value reaches a kept pixel and the padding mode cannot matter there.
- **except at the frame's border**: a window that would run past the frame is cut at it and padded
  there as the training graph pads a full frame (replicate before stride-1 convs, zeros before
  stride-2 ones), so pixels near the border get exactly the training graph's sums too (running the
  window on past the frame instead, as if the paper went on, changed char2's rest frame, which
  touches the border, by 0.01 dB in the regression suite).
- **nearest 2x upsampling + concat + 3x3 conv = a 3x3 conv of the skip plus four 2x2 convs of the
  low-resolution map** (one per output phase: the 3x3 taps that land on the same low-resolution pixel
  are summed; the four phases in one conv), without the upsampled map, the concat, or 5/9 of their
  multiply-adds.
The sums run in another order, so outputs differ from the reference graph's by ~3e-6 (one 8-bit
level on at most ~4e-5 of the pixels). RIC nets depend on the frame's centre and run on full frames
through tasks.style.style_training.infer.

Shapes: guidance x (B, C, H, W) float32 as style_training.infer takes it; window_passes yields
(b, 3, h, w) float32 windows of the output, stylize_window returns (B, H, W, 3) uint8 frames.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np


def _conv(seq) -> tuple[Any, Any, int, bool]:
    """(weight, bias or None, stride, relu) of a fused ConvNorm (conv → Identity → ReLU?)."""
    from torch import nn

    conv = seq[0]
    return conv.weight.detach(), None if conv.bias is None else conv.bias.detach(), conv.stride[0], \
        any(isinstance(m, nn.ReLU) for m in seq)


def phase_kernels(w):  # -> torch.Tensor (4 · C_out, C_in, 2, 2)
    """Split a (C_out, C_in, 3, 3) kernel applied after nearest 2x upsampling into four 2x2 kernels on the
    low-resolution map, stacked in phase order (a, b) = (0, 0), (0, 1), (1, 0), (1, 1): output pixel
    (2i + a, 2j + b) reads low-resolution rows i - 1 + a, i + a and cols j - 1 + b, j + b."""
    import torch

    def fold(k, axis: int, a: int):  # the two low-res taps along `axis` of output phase `a`
        t = [k.select(axis, i) for i in range(3)]
        return torch.stack([t[0], t[1] + t[2]] if a == 0 else [t[0] + t[1], t[2]], axis)

    return torch.cat([fold(fold(w, 2, a), 3, b) for a in (0, 1) for b in (0, 1)], 0).contiguous()


class WindowUNet:
    """The sub-pixel form of a fused, plain (ric = "none") style U-Net; call on (B, C, H, W). With `replicate`
    its stride-1 convs pad by replication (the training graph's padding, for windows cut at the frame's
    border), else by zeros."""

    def __init__(self, model, replicate: bool = False):
        from torch import nn

        self.replicate = bool(replicate)
        cfg = model.config
        if cfg.get("ric", "none") != "none":
            raise ValueError("WindowUNet: RIC nets depend on the frame's centre; run them on full frames")
        self.residual = bool(model.residual)
        self.stem, self.down1, self.down2 = _conv(model.stem), _conv(model.down1), _conv(model.down2)
        self.proj = None if isinstance(model.proj, nn.Identity) else _conv(model.proj)
        self.blocks = [(_conv(b.body[0]), _conv(b.body[1])) for b in model.blocks]
        self.ups = []
        for up, low in ((model.up1, int(cfg["widths"][3])), (model.up2, int(cfg["widths"][4]))):
            w, b, _, relu = _conv(up)
            self.ups.append((phase_kernels(w[:, :low]), (w[:, low:].contiguous(), b, 1, relu)))
        self.outer = _conv(model.outer)
        self.smooth = [_conv(s) for s in model.smooth]
        self.head = (model.head.weight.detach(), model.head.bias.detach())

    def pad(self, x, k: int):
        """x padded by `k` on every side by replication (replicate mode; else nothing: the conv pads zeros)."""
        import torch.nn.functional as F

        return F.pad(x, (k, k, k, k), mode="replicate") if self.replicate and k else x

    def conv(self, x, p, relu: bool | None = None):
        import torch.nn.functional as F

        w, b, stride, r = p
        k = w.shape[-1] // 2
        inner = k if stride > 1 or not self.replicate else 0  # stride-2 convs pad zeros in the training graph too
        y = F.conv2d(self.pad(x, k) if stride == 1 else x, w.to(x.dtype), None if b is None else b.to(x.dtype),
                     stride, inner)
        return F.relu_(y) if (r if relu is None else relu) else y

    def up(self, z, skip, spec):
        """relu(conv3x3(concat(nearest_up2(z), skip))) as conv3x3(skip) + the four phases' 2x2 convs of z."""
        import torch.nn.functional as F

        phases, skip_conv = spec
        y = self.conv(skip, skip_conv, relu=False)
        # one conv for the four phases: z padded by 1 (replicating z's border replicates the upsampled
        # map's), a 2x2 kernel gives (h + 1, w + 1); phase (a, b) starts at (a, b)
        p = F.conv2d(self.pad(z, 1), phases.to(z.dtype), None, 1, 0 if self.replicate else 1)
        h, w, c = z.shape[2], z.shape[3], y.shape[1]
        for k, (a, b) in enumerate(((0, 0), (0, 1), (1, 0), (1, 1))):
            y[:, :, a::2, b::2] += p[:, k * c:(k + 1) * c, a:a + h, b:b + w]
        return F.relu_(y) if skip_conv[3] else y

    def __call__(self, x):
        import torch
        import torch.nn.functional as F

        s0 = self.conv(x, self.stem)
        s1 = self.conv(s0, self.down1)
        z = self.conv(s1, self.down2)
        if self.proj is not None:
            z = self.conv(z, self.proj)
        for first, second in self.blocks:
            z = z + self.conv(self.conv(z, first), second)
        z = self.up(self.up(z, s1, self.ups[0]), s0, self.ups[1])
        z = self.conv(z, self.outer)
        for s in self.smooth:
            z = self.conv(z, s)
        y = F.conv2d(z, self.head[0].to(z.dtype), self.head[1].to(z.dtype))
        if self.residual:
            return torch.clamp(x[:, :3].to(y.dtype) + y, -1.0, 1.0)
        return torch.tanh(y)


def window_input(xb: np.ndarray, y0: int, y1: int, x0: int, x1: int) -> np.ndarray:
    """Rows y0:y1, cols x0:x1 of (B, C, H, W) frames, which may run past the frame: beyond it RGB (channels
    0-2) repeats the border pixel and the other channels are 0. Returns (B, C, y1-y0, x1-x0) float32."""
    import numpy as np

    h, w = xb.shape[2:]
    inner = xb[:, :, max(y0, 0):min(y1, h), max(x0, 0):min(x1, w)]
    pad = ((0, 0), (0, 0), (max(0, -y0), max(0, y1 - h)), (max(0, -x0), max(0, x1 - w)))
    if not any(p for pair in pad for p in pair):
        return np.ascontiguousarray(inner, np.float32)
    return np.concatenate([np.pad(inner[:, :3], pad, mode="edge"), np.pad(inner[:, 3:], pad)], 1).astype(np.float32)


def window_passes(model, x: np.ndarray, batch: int = 2, bf16: bool = False, crop: int = 0):
    """Run a fused plain U-Net on a window around the box of the masks (channel 3) of each `batch` frames of
    (B, C, H, W) float32 `x`; yields (i, (y0, y1, x0, x1), y) with y the (b, 3, y1 - y0, x1 - x0) float32
    output on the window's part inside the frame, for frames i:i+b (batches without mask are skipped).
    On the box grown by `crop` pixels the output is the full frame's; from there to the window's edge (the
    net's receptive radius) the padding reaches in, as it did when the old crop ran the training graph."""
    import torch

    from tasks.common.torch_model import torch_threads
    from tasks.style.style_net import receptive_radius
    from tasks.style.style_training import mask_window

    nets = {}
    n, _, h, w = x.shape
    m, radius = getattr(model, "multiple", 4), receptive_radius(model.config)
    dev = next(model.parameters()).device
    torch.set_num_threads(torch_threads())
    with torch.inference_mode(), torch.autocast(device_type=dev.type, dtype=torch.bfloat16, enabled=bf16):
        for i in range(0, n, max(1, batch)):
            xb = x[i:i + batch]
            # the masks' box grown by the net's reach, starting on its 4-pixel grid, cut at the frame's border
            y0, y1, x0, x1 = mask_window(xb[:, 3] > 0.5, radius + crop, m)
            if y1 <= y0:
                continue
            cut = y0 == 0 or x0 == 0 or y1 == h or x1 == w
            if cut not in nets:
                nets[cut] = WindowUNet(model, replicate=cut)
            # on the grid, past the frame if need be, filled there as the training graph pads
            t = torch.from_numpy(window_input(xb, y0, y0 - (y0 - y1) // m * m, x0, x0 - (x0 - x1) // m * m)).to(dev)
            y = nets[cut](t.contiguous(memory_format=torch.channels_last))[:, :, :y1 - y0, :x1 - x0]
            yield i, (y0, y1, x0, x1), y.float().cpu().numpy()


def stylize_window(model, x: np.ndarray, base: np.ndarray, batch: int = 2, bf16: bool = False,
                   crop: int = 0) -> np.ndarray:
    """Return (B, H, W, 3) uint8: `base` (B, H, W, 3) uint8, the RGB of guidance `x` (B, C, H, W), with the
    net's output on each batch's window (window_passes). RIC nets run on full frames (style_training.infer)."""
    from tasks.style.style_training import infer, to_uint8

    if model.config.get("ric", "none") != "none":
        return to_uint8(infer(model, x, batch=batch, bf16=bf16))
    out = base.copy()
    for i, (y0, y1, x0, x1), y in window_passes(model, x, batch, bf16, crop):
        out[i:i + len(y), y0:y1, x0:x1] = to_uint8(y)
    return out
