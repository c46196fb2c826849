"""A small U-Net that segments the character in a photo of a drawing (issue 11), the learned
alternative to the classical tasks.image.segment.

Input: the photo shrunk so that its long side is `size` pixels (area averaging), padded by edge
replication to a multiple of 16; four channels: RGB divided by the paper's white (each channel's
90th percentile) and scaled to [-1, 1], plus a flat-fielded darkness (1 - darkest channel / its
local background, the background being a wide max-then-blur filter), which makes faint pencil and
shadowed paper look alike to the network. A five-stage encoder (stride 16 at the bottom, with
dilated convolutions there, so the receptive field covers the whole sheet and an outline's
inside can be told from the paper around it) and a decoder with skips back to the input size give
one logit map: the character's foreground (its silhouette and all its ink, paper holes between
limbs and body left out, as synth_photos' masks have it).

`segment_net` turns that into a mask the way the classical path does: the probability is
upsampled to the classical working size (long side <= WORK_SIZE, tasks.image.segment.shrink),
thresholded, the character kept with tasks.image.segment.pick_component (which also counts the
characters), holes smaller than HOLE_FILL of the mask filled (the network keeps the large paper
holes out on its own), and the edge moved to the outer edge of the outline stroke with
tasks.image.ink.snap_edge (the network's edge at `size` px is a few working pixels coarse).

Weights files are {"format": FORMAT, "config": {...}, "state_dict": {...}} as train_segment writes
them; the shipped ones are tasks/weights/segment_net.pt, pinned by SHIPPED_XXH3. torch, numpy and
OpenCV are imported inside functions only.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from tasks.image.segment import Segmentation

FORMAT = "spinup segmentation unet v1"
_EXPECTED = f"expected a weights.pt written by train_segment (format {FORMAT!r})"
SHIPPED = Path(__file__).resolve().parents[1] / "weights" / "segment_net.pt"
# xxh3-128 of the shipped weights: a task's cache key covers this module's source, so a retrained
# tasks/weights/segment_net.pt must come with its new digest here (make weights-segment writes it).
SHIPPED_XXH3 = "unset"
# The classical path's working size (tasks.image.segment.segment's default): masks are made there.
WORK_SIZE = 1000
# Foreground probability at or above which a working-size pixel is in the mask, 0..1.
THRESHOLD = 0.5
# Holes of the kept component smaller than this share of its area are filled (noise, not paper holes).
HOLE_FILL = 0.002
# snap_edge's reach at the working size, pixels.
SNAP_REACH = 2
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


def to_input(rgb: np.ndarray, size: int) -> tuple[np.ndarray, tuple[int, int]]:
    """Shrink (or enlarge) an (H, W, 3) uint8 photo to long side `size`: the padded (4, H16, W16) float32
    input and the (h, w) of the unpadded part."""
    import cv2
    import numpy as np

    h, w = net_size(rgb.shape[:2], size)
    interp = cv2.INTER_AREA if max(rgb.shape[:2]) > size else cv2.INTER_LINEAR
    small = cv2.resize(np.ascontiguousarray(rgb), (w, h), interpolation=interp)
    return pad16(features(small))


def load_model(path: Path):
    """Build the network stored in a weights file (or a train_segment output directory), in eval mode."""
    from tasks.common.torch_model import fold_batch_norms, load_network

    model, _ = load_network(Path(path), "weights", FORMAT, "spinup segmentation model", _EXPECTED, build)
    return fold_batch_norms(model)


@lru_cache(maxsize=4)
def _cached_model(path: str, mtime_ns: int, size_bytes: int):
    return load_model(Path(path))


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


def resolve_weights(weights: Path | str | None):
    """The model of a weights file or train_segment output directory (None: the shipped, checked weights)."""
    p = shipped_weights() if weights is None else Path(weights)
    if p.is_dir():
        p = p / "weights.pt"
    st = p.stat() if p.is_file() else None
    return _cached_model(str(p), st.st_mtime_ns, st.st_size) if st else load_model(p)


def mask_from_probability(small: np.ndarray, prob: np.ndarray, threshold: float = THRESHOLD,
                          reach: int = SNAP_REACH) -> tuple[np.ndarray, int]:
    """Turn an (h, w) probability at the network's size into the (H, W) bool mask of the (H, W, 3) uint8
    working-size photo `small`, and the number of characters seen."""
    import cv2
    import numpy as np

    from tasks.image.ink import snap_edge
    from tasks.image.segment import pick_component

    H, W = small.shape[:2]
    up = cv2.resize(prob.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
    fg = up >= threshold
    mask, count = pick_component(fg)
    if not mask.any():
        return mask, count
    # Fill small holes (noise); the network leaves paper holes between limbs and body out itself.
    n, lab, stats, _ = cv2.connectedComponentsWithStats((~mask).astype(np.uint8), connectivity=4)
    small_hole = np.zeros(n, bool)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    small_hole[1:] = stats[1:, cv2.CC_STAT_AREA] < HOLE_FILL * mask.sum()
    small_hole[edge] = False
    mask = mask | small_hole[lab]
    if reach > 0:
        mask = snap_edge(small.min(axis=2), mask, reach) & ~(fg & ~mask)  # never grows into a neighbour
        mask = pick_component(mask)[0] if mask.any() else mask
    return mask, count


def segment_net(rgb: np.ndarray, weights: Path | None = None, flip: bool = True, threshold: float = THRESHOLD,
                reach: int = SNAP_REACH) -> Segmentation:
    """Segment the character in an (H, W, 3) uint8 RGB photo of a drawing with the network.

    `weights`: a weights file or train_segment output directory (None: the shipped weights, checked
    against SHIPPED_XXH3); `flip`: average with the mirror image; `threshold`: foreground
    probability, 0..1; `reach`: snap_edge's reach at the working size, pixels (0: no snapping).
    Returns a tasks.image.segment.Segmentation at the photo's size."""
    import torch

    from tasks.common.raster import resize_mask
    from tasks.common.torch_model import torch_threads
    from tasks.image.segment import Segmentation, shrink

    torch.set_num_threads(min(torch.get_num_threads(), torch_threads()))
    model = resolve_weights(weights)
    small = shrink(rgb, WORK_SIZE)
    prob = probability(model, small, flip)
    mask, count = mask_from_probability(small, prob, threshold, reach)
    return Segmentation(resize_mask(mask, rgb.shape[:2]), count)


def shipped_weights() -> Path:
    """The shipped weights file, checked against SHIPPED_XXH3 (so that cache keys follow the weights)."""
    import xxhash

    from spinup.errors import SpinupError

    if not SHIPPED.is_file():
        raise SpinupError(f"segmentation weights {SHIPPED} are missing; expected the file make weights-segment writes")
    got = xxhash.xxh3_128_hexdigest(SHIPPED.read_bytes())
    if got != SHIPPED_XXH3:
        raise SpinupError(f"segmentation weights {SHIPPED} have xxh3 {got}, but segment_net.SHIPPED_XXH3 is "
                          f"{SHIPPED_XXH3}; expected both updated together (make weights-segment)")
    return SHIPPED


def write_shipped_digest() -> str:
    """Record the xxh3-128 of the shipped weights as SHIPPED_XXH3 in this module's source; returns it."""
    import re

    import xxhash

    digest = xxhash.xxh3_128_hexdigest(SHIPPED.read_bytes())
    src = Path(__file__)
    text = re.sub(r'^SHIPPED_XXH3 = "[^"]*"$', f'SHIPPED_XXH3 = "{digest}"', src.read_text(), count=1, flags=re.M)
    src.write_text(text)
    return digest


def describe(model) -> dict[str, Any]:
    """Config and parameter count of a model, for metrics files."""
    return {"config": dict(model.config), "parameters": n_parameters(model)}
