"""The segmentation U-Net of tasks.image.segment_net (issue 11): the network and its input, nothing else.

Kept apart from the inference and post-processing (tasks.image.segment_net) so that tuning those
does not change train_segment's cache key. torch, numpy and OpenCV are imported inside functions only.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

FORMAT = "spinup segmentation unet v1"
# Paper white: this percentile of each channel (of the image shrunk to the network's size), levels.
WHITE_PERCENTILE = 90.0
# Side of the max filter that estimates the paper's local brightness, fraction of the long side.
BACKGROUND_FRAC = 0.06


def build(size: int = 256, width: int = 16):
    """Build the U-Net (torch nn.Module) for inputs whose long side is `size` (any multiple of 16 works)."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    if size % 16:
        raise ValueError(f"expected size a multiple of 16, saw size={size}")

    def block(cin: int, cout: int, s: int = 1, d: int = 1) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, s, d, dilation=d, bias=False), nn.BatchNorm2d(cout),
                             nn.ReLU(inplace=True))

    w = width

    class SegmentNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.config = {"size": size, "width": width}
            # The input is folded 2x2 into channels (pixel unshuffle): the network runs at half the input
            # size and its head unfolds four logits per cell back to the input size.
            self.enc1 = nn.Sequential(block(16, w), block(w, w))  # /2
            self.enc2 = nn.Sequential(block(w, 2 * w, 2), block(2 * w, 2 * w))  # /4
            self.enc3 = nn.Sequential(block(2 * w, 4 * w, 2), block(4 * w, 4 * w))  # /8
            self.enc4 = nn.Sequential(block(4 * w, 6 * w, 2), block(6 * w, 6 * w, d=2), block(6 * w, 6 * w, d=4),
                                      block(6 * w, 6 * w, d=2))  # /16
            self.dec3 = nn.Sequential(block(10 * w, 4 * w))  # /8
            self.dec2 = nn.Sequential(block(6 * w, 2 * w))  # /4
            self.dec1 = nn.Sequential(block(3 * w, w), block(w, w))  # /2
            self.head = nn.Conv2d(w, 4, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            e1 = self.enc1(F.pixel_unshuffle(x, 2))
            e2 = self.enc2(e1)
            e3 = self.enc3(e2)
            e4 = self.enc4(e3)

            def up(a: torch.Tensor, skip: torch.Tensor) -> torch.Tensor:
                return torch.cat([F.interpolate(a, size=skip.shape[2:], mode="bilinear", align_corners=False),
                                  skip], 1)

            y = self.dec3(up(e4, e3))
            y = self.dec2(up(y, e2))
            y = self.dec1(up(y, e1))
            return F.pixel_shuffle(self.head(y), 2)

    return SegmentNet()


def n_parameters(model) -> int:
    """Number of trainable parameters."""
    return int(sum(p.numel() for p in model.parameters()))


def net_size(shape: tuple[int, int], size: int) -> tuple[int, int]:
    """(h, w) of an (H, W) image shrunk so that its long side is `size` pixels."""
    h, w = shape
    s = size / max(h, w)
    return max(1, round(h * s)), max(1, round(w * s))


def features(small: np.ndarray) -> np.ndarray:
    """The (4, h, w) float32 network input of an (h, w, 3) uint8 image already at the network's size."""
    import cv2
    import numpy as np

    img = small.astype(np.float32)
    step = max(1, int(np.sqrt(img.shape[0] * img.shape[1] / 20000)))  # a subsample is enough
    white = np.maximum(np.percentile(img[::step, ::step].reshape(-1, 3), WHITE_PERCENTILE, axis=0), 16.0)
    rgb = np.clip(img / white, 0.0, 1.2) * 2.0 - 1.0
    dark = img.min(axis=2)
    k = max(3, int(round(BACKGROUND_FRAC * max(dark.shape))) | 1)
    bg = cv2.dilate(dark, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k)))
    bg = cv2.GaussianBlur(bg, (0, 0), k / 2.0)
    ink = np.clip(1.0 - dark / np.maximum(bg, 16.0), 0.0, 1.0) * 4.0 - 1.0
    return np.concatenate([rgb.transpose(2, 0, 1), ink[None]], 0).astype(np.float32)


def pad16(x: np.ndarray) -> tuple[np.ndarray, tuple[int, int]]:
    """Pad a (C, h, w) array by edge replication at the bottom and right to multiples of 16."""
    import numpy as np

    h, w = x.shape[1:]
    H, W = -(-h // 16) * 16, -(-w // 16) * 16
    return np.pad(x, ((0, 0), (0, H - h), (0, W - w)), mode="edge"), (h, w)


# A photo shrunk more than 2 x KEEP_STROKES-fold to the network's size has its dark strokes widened first
# (a min filter of shrink / KEEP_STROKES pixels): training photos are shrunk about 1.25-fold, where a
# faint 1-px line still shows; a 2000-px phone photo is shrunk 4-fold, where it would not.
KEEP_STROKES = 1.5


def to_input(rgb: np.ndarray, size: int) -> tuple[np.ndarray, tuple[int, int]]:
    """Shrink (or enlarge) an (H, W, 3) uint8 photo to long side `size`: the padded (4, H16, W16) float32
    input and the (h, w) of the unpadded part."""
    import cv2
    import numpy as np

    h, w = net_size(rgb.shape[:2], size)
    interp = cv2.INTER_AREA if max(rgb.shape[:2]) > size else cv2.INTER_LINEAR
    rgb = np.ascontiguousarray(rgb)
    k = int(max(rgb.shape[:2]) / size / KEEP_STROKES)
    if k >= 2:  # widen dark strokes first, so a 1-px line keeps its contrast when the photo shrinks k-fold
        rgb = cv2.erode(rgb, np.ones((k, k), np.uint8))
    small = cv2.resize(rgb, (w, h), interpolation=interp)
    return pad16(features(small))


def probability(model, rgb: np.ndarray, flip: bool = True) -> np.ndarray:
    """The (h, w) float32 foreground probability of an (H, W, 3) uint8 photo at the network's size (long side
    model.config["size"]); with `flip`, averaged with the mirror image's."""
    import torch

    x, (h, w) = to_input(rgb, model.config["size"])
    with torch.inference_mode():
        t = torch.from_numpy(x[None])
        logit = model(t)
        if flip:
            logit = 0.5 * (logit + torch.flip(model(torch.flip(t, dims=[3])), dims=[3]))
        p = torch.sigmoid(logit.float())[0, 0, :h, :w]
    return p.numpy()
