"""A small heatmap network for the 16 AnimatedDrawings joints of a prepared drawing (issue 11).

Input: the prepared (R, R) drawing shrunk to `size`² (area averaging), RGB scaled to [-1, 1] plus the
mask as a fourth channel. A four-stage conv encoder (stride 16 at its bottom, whose receptive field
covers the whole character, so left and right can be told apart) and a two-step decoder with skips
give one logit map per joint at stride `stride` of the input. Each map is a spatial softmax: the
joint lies at the probability-weighted mean of a (2w+1)² window around its peak (sub-cell
refinement), and its confidence is the probability mass in that window (0..1: a sharp single peak
gives ~1, a smeared or split one much less). Prediction averages the maps of the image and of its
mirror (left/right channels swapped back).

Weights files are {"format": FORMAT, "config": {...}, "state_dict": {...}} as train_keypoints writes
them; the shipped ones are tasks/weights/keypoints.pt (pinned in tasks.common.shipped). torch is imported
inside functions only.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from tasks.common.joints import JOINT_NAMES

if TYPE_CHECKING:
    import numpy as np

FORMAT = "spinup keypoint heatmaps v1"
_EXPECTED = f"expected a weights.pt written by train_keypoints (format {FORMAT!r})"
# Mirror image of each joint: index of its left/right counterpart in JOINT_NAMES order.
FLIP_INDEX: tuple[int, ...] = tuple(
    JOINT_NAMES.index(n.replace("left_", "@").replace("right_", "left_").replace("@", "right_")) for n in JOINT_NAMES
)
# Half side of the refinement window around each heatmap's peak, cells.
WINDOW = 2


def build(size: int = 128, stride: int = 4, width: int = 16, joints: int = 16):
    """Build the network (torch nn.Module) for `size`² inputs and `size/stride`² heatmaps of `joints` maps."""
    import torch
    from torch import nn
    from torch.nn import functional as F

    if stride not in (2, 4, 8) or size % 16:
        raise ValueError(f"expected stride 2, 4 or 8 and size a multiple of 16, saw stride={stride}, size={size}")

    def block(cin: int, cout: int, s: int = 1, d: int = 1) -> nn.Sequential:
        return nn.Sequential(nn.Conv2d(cin, cout, 3, s, d, dilation=d, bias=False), nn.BatchNorm2d(cout),
                             nn.ReLU(inplace=True))

    w = width

    class KeypointNet(nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.config = {"size": size, "stride": stride, "width": width, "joints": joints}
            self.enc1 = nn.Sequential(block(4, w, 2), block(w, w))  # /2
            self.enc2 = nn.Sequential(block(w, 2 * w, 2), block(2 * w, 2 * w))  # /4
            self.enc3 = nn.Sequential(block(2 * w, 4 * w, 2), block(4 * w, 4 * w))  # /8
            self.enc4 = nn.Sequential(block(4 * w, 4 * w, 2), block(4 * w, 4 * w), block(4 * w, 4 * w, d=2))  # /16
            self.dec3 = nn.Sequential(block(8 * w, 2 * w), block(2 * w, 2 * w))  # /8
            self.dec2 = nn.Sequential(block(4 * w, 2 * w), block(2 * w, 2 * w))  # /4
            self.dec1 = nn.Sequential(block(3 * w, 2 * w))  # /2, only when stride == 2
            self.head = nn.Conv2d(2 * w, joints, 1)

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            e1 = self.enc1(x)
            e2 = self.enc2(e1)
            e3 = self.enc3(e2)
            e4 = self.enc4(e3)
            y = self.dec3(torch.cat([F.interpolate(e4, scale_factor=2.0, mode="nearest"), e3], 1))
            if stride == 8:
                return self.head(y)
            y = self.dec2(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), e2], 1))
            if stride == 2:
                y = self.dec1(torch.cat([F.interpolate(y, scale_factor=2.0, mode="nearest"), e1], 1))
            return self.head(y)

    return KeypointNet()


def n_parameters(model) -> int:
    """Number of trainable parameters that take part in the forward pass."""
    skip = () if model.config["stride"] == 2 else ("dec1.",)
    skip = skip + (("dec2.",) if model.config["stride"] == 8 else ())
    return int(sum(p.numel() for n, p in model.named_parameters() if not n.startswith(skip)))


def to_input(drawing: np.ndarray, mask: np.ndarray, size: int) -> np.ndarray:
    """Shrink an (R, R, 3) uint8 drawing and (R, R) bool/0..1 mask to the (4, size, size) float32 network input."""
    import cv2
    import numpy as np

    rgb = cv2.resize(np.ascontiguousarray(drawing), (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)
    m = cv2.resize(np.asarray(mask, np.float32), (size, size), interpolation=cv2.INTER_AREA)
    return np.concatenate([rgb.transpose(2, 0, 1) / 127.5 - 1.0, (2.0 * m - 1.0)[None]], 0).astype(np.float32)


def decode(prob: np.ndarray, window: int = WINDOW) -> tuple[np.ndarray, np.ndarray]:
    """Peaks of (J, h, w) per-joint probability maps (each sums to 1): (J, 2) x, y in cells and (J,) confidence."""
    import numpy as np

    J, h, w = prob.shape
    xy = np.zeros((J, 2))
    conf = np.zeros(J)
    for j in range(J):
        r, c = np.unravel_index(int(np.argmax(prob[j])), (h, w))
        r0, r1, c0, c1 = max(0, r - window), min(h, r + window + 1), max(0, c - window), min(w, c + window + 1)
        win = prob[j, r0:r1, c0:c1].astype(np.float64)
        mass = float(win.sum())
        ys, xs = np.mgrid[r0:r1, c0:c1]
        xy[j] = ((win * xs).sum() / mass, (win * ys).sum() / mass) if mass > 0 else (c, r)
        conf[j] = min(1.0, max(0.0, mass))
    return xy, conf


def cells_to_pixels(xy: np.ndarray, stride: int, size: int, resolution: int) -> np.ndarray:
    """Map heatmap cell coordinates to pixels of the (resolution)² image (pixel centres at integers)."""
    k = stride * resolution / size
    return (xy + 0.5) * k - 0.5


def pixels_to_cells(xy: np.ndarray, stride: int, size: int, resolution: int) -> np.ndarray:
    """Inverse of cells_to_pixels."""
    k = stride * resolution / size
    return (xy + 0.5) / k - 0.5


def load_model(path: Path):
    """Build the network stored in a weights file (or a train_keypoints output directory), in eval mode."""
    from tasks.common.torch_model import fold_batch_norms, load_network

    model, _ = load_network(Path(path), "weights", FORMAT, "spinup keypoint model", _EXPECTED, build)
    return fold_batch_norms(model)



def probabilities(model, x: np.ndarray, flip: bool = True) -> np.ndarray:
    """Per-joint probability maps (N, J, h, w) of a (N, 4, s, s) input batch; with `flip`, averaged with the mirror's."""
    import numpy as np
    import torch

    with torch.inference_mode():
        t = torch.from_numpy(np.ascontiguousarray(x, np.float32))
        logit = model(t).float()
        n, J, h, w = logit.shape
        prob = torch.softmax(logit.reshape(n, J, -1), -1).reshape(n, J, h, w)
        if flip:
            lf = model(torch.flip(t, dims=[3])).float()
            pf = torch.softmax(lf.reshape(n, J, -1), -1).reshape(n, J, h, w)
            pf = torch.flip(pf, dims=[3])[:, list(FLIP_INDEX)]
            prob = 0.5 * (prob + pf)
    return prob.numpy()


def predict_joints(drawing: np.ndarray, mask: np.ndarray, weights: Path | str, flip: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Estimate the 16 joints (JOINT_NAMES order) of an (R, R, 3) uint8 prepared drawing with its (R, R) bool mask.

    Returns (16, 2) float x, y pixels of the drawing and (16,) confidence in [0, 1]."""
    import numpy as np
    import torch

    from tasks.common.shipped import load_weights
    from tasks.common.torch_model import torch_threads

    torch.set_num_threads(min(torch.get_num_threads(), torch_threads()))
    model = load_weights(weights, load_model)
    cfg: dict[str, Any] = model.config
    R = int(drawing.shape[0])
    if drawing.shape[:2] != (R, R) or mask.shape != (R, R):
        raise ValueError(f"expected a square drawing and a mask of its size, saw {drawing.shape} and {mask.shape}")
    prob = probabilities(model, to_input(drawing, mask, cfg["size"])[None], flip)[0]
    xy, conf = decode(prob)
    px = cells_to_pixels(xy, cfg["stride"], cfg["size"], R)
    return np.clip(px, 0, R - 1), conf


# Joints whose confidence is below this are flagged (overlay: hollow red ring); measured on held-out
# synthetic characters (docs/prepare.md, "Joints: keypoint model").
LOW_CONFIDENCE = 0.3
# "auto" falls back to the skeleton heuristic when the network's mean confidence over the 16 joints
# is below this (a drawing far from anything it was trained on), or when torch or the weights are missing.
AUTO_MIN_CONFIDENCE = 0.15
# The heuristic has no measure of its own certainty: its joints are written with this confidence.
SKELETON_CONFIDENCE = 0.5


def estimate(drawing: np.ndarray, mask: np.ndarray, method: str, weights: Path | None
             ) -> tuple[np.ndarray, np.ndarray, str]:
    """Estimate the 16 joints of a prepared (R, R, 3) drawing and its (R, R) bool mask by `method`:
    "net" (this network with `weights`), "skeleton" (tasks.image.joint_estimate) or "auto" (the
    network unless its mean confidence is below AUTO_MIN_CONFIDENCE, or `weights` is None, or torch
    is missing). Every joint ends up on the mask.

    Returns (16, 2) x, y pixels, (16,) confidence in [0, 1] and the method used ("net" or "skeleton")."""
    import numpy as np

    from spinup.errors import SpinupError
    from tasks.image.joint_estimate import estimate_joints, snap_inside

    if method not in ("auto", "net", "skeleton"):
        raise ValueError(f"joints_model {method!r}; expected auto, net or skeleton")
    if method == "net" and weights is None:
        raise SpinupError("joints_model 'net' needs the keypoint weights tasks/weights/keypoints.pt; "
                          "expected the file make weights-keypoints writes")
    if method != "skeleton" and weights is not None:
        try:
            xy, conf = predict_joints(drawing, mask, weights)
        except ImportError:
            if method == "net":
                raise
        else:
            if method == "net" or conf.mean() >= AUTO_MIN_CONFIDENCE:
                return snap_inside(mask, xy), conf, "net"
    return estimate_joints(mask), np.full(len(JOINT_NAMES), SKELETON_CONFIDENCE), "skeleton"


def mark_low_confidence(rgb: np.ndarray, xy: np.ndarray, confidence: np.ndarray, radius: int,
                        low: float = LOW_CONFIDENCE) -> np.ndarray:
    """Circle each of (16, 2) joints whose confidence is below `low` with a hollow red ring on a copy of `rgb`."""
    import cv2

    out = rgb.copy()
    for (x, y), c in zip(xy, confidence):
        if c < low:
            p = (int(round(x)), int(round(y)))
            cv2.circle(out, p, 3 * radius, (255, 255, 255), 4, cv2.LINE_AA)
            cv2.circle(out, p, 3 * radius, (230, 0, 0), 2, cv2.LINE_AA)
    return out

