"""Segment the character in a photo of a drawing with a small U-Net: the learned candidate beside the
classical tasks.image.segment (measured in docs/prepare.md, "Segmentation: learned net": it wins on
faint pencil and phone photos, the classical path on bold drawings' edges).

The network and its input live in tasks.image.segment_unet: the photo shrunk to a long side of
`size` (512) px, RGB over the paper's white plus a flat-fielded darkness channel, a U-Net folded
2x2 into channels with dilated convolutions at stride 16, one foreground logit per input pixel
(the character's silhouette and all its ink, paper holes between limbs and body left out, as
synth_photos' masks have it).

`segment_net` turns the probability into a mask the way the classical path works: upsampled to
the classical working size (long side <= WORK_SIZE, tasks.image.segment.shrink), thresholded with
hysteresis (THRESHOLD, LOW_THRESHOLD), the character kept with tasks.image.segment.pick_component
(which also counts the characters), holes filled when tiny (HOLE_FILL) or when the network leaned
towards foreground there (HOLE_PROB; other paper holes it leaves out itself), and the edge moved to
the outer edge of the outline stroke with tasks.image.ink.snap_edge (SNAP_REACH; the network's edge
at 512 px is a couple of working pixels coarse). tasks.image.segment_auto makes it one candidate of
seg_method "auto"; `choose` is the two-way pick the training evaluation (eval_segment) reports.

Weights files are {"format": FORMAT, "config": {...}, "state_dict": {...}} as train_segment writes
them; the shipped ones are tasks/weights/segment_net.pt, pinned in tasks.common.shipped. torch, numpy and
OpenCV are imported inside functions only.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from tasks.common.shipped import load_weights, shipped
from tasks.image.segment_unet import FORMAT, build, n_parameters, net_size, pad16, probability, to_input  # noqa: F401  (re-exported)

if TYPE_CHECKING:
    import numpy as np

    from tasks.image.segment import Segmentation

_EXPECTED = f"expected a weights.pt written by train_segment (format {FORMAT!r})"
# The classical path's working size (tasks.image.segment.segment's default): masks are made there.
WORK_SIZE = 1000
# Foreground probability at or above which a working-size pixel is in the mask, 0..1 ...
THRESHOLD = 0.5
# ... and, in a region connected to such pixels, this lower one (hysteresis: thin faint limbs, whose
# probability at the network's size is smeared below THRESHOLD, stay attached), 0..1.
LOW_THRESHOLD = 0.3
# Holes of the kept component smaller than this share of its area are filled (noise, not paper) ...
HOLE_FILL = 0.002
# ... and so are holes where the network's mean probability is at least this (an outline's inside it
# was unsure of; the paper between an arm and the body it puts near 0), 0..1.
HOLE_PROB = 0.2
# choose keeps the classical mask when it overlaps the network's at least this much, IoU 0..1 ...
AGREE_IOU = 0.6
# ... or when the classical mask's area is within this range of the network's, ratio.
AGREE_AREA = (0.6, 1.6)
# snap_edge's reach at the working size, pixels.
SNAP_REACH = 2


def load_model(path: Path):
    """Build the network stored in a weights file (or a train_segment output directory), in eval mode."""
    from tasks.common.torch_model import fold_batch_norms, load_network

    model, _ = load_network(Path(path), "weights", FORMAT, "spinup segmentation model", _EXPECTED, build)
    return fold_batch_norms(model)



def resolve_weights(weights: Path | str | None):
    """The model of a weights file or train_segment output directory (None: the shipped, checked weights)."""
    return load_weights(shipped("segment_net.pt") if weights is None else weights, load_model)


def mask_from_probability(small: np.ndarray, prob: np.ndarray, threshold: float = THRESHOLD,
                          reach: int = SNAP_REACH, low: float = LOW_THRESHOLD, hole_prob: float = HOLE_PROB
                          ) -> tuple[np.ndarray, int]:
    """Turn an (h, w) probability at the network's size into the (H, W) bool mask of the (H, W, 3) uint8
    working-size photo `small`, and the number of characters seen."""
    import cv2
    import numpy as np

    from tasks.image.ink import snap_edge
    from tasks.image.segment import pick_component

    H, W = small.shape[:2]
    up = cv2.resize(prob.astype(np.float32), (W, H), interpolation=cv2.INTER_LINEAR)
    fg = up >= min(low, threshold)
    if low < threshold:  # keep the low regions that hold a confident pixel
        n, lab = cv2.connectedComponents(fg.astype(np.uint8), connectivity=8)
        sure = np.zeros(n, bool)
        sure[np.unique(lab[up >= threshold])] = True
        sure[0] = False
        fg = sure[lab]
    mask, count = pick_component(fg)
    if not mask.any():
        return mask, count
    # Fill small holes (noise); the network leaves paper holes between limbs and body out itself.
    n, lab, stats, _ = cv2.connectedComponentsWithStats((~mask).astype(np.uint8), connectivity=4)
    small_hole = np.zeros(n, bool)
    edge = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    small_hole[1:] = stats[1:, cv2.CC_STAT_AREA] < HOLE_FILL * mask.sum()
    if hole_prob <= 1.0:
        mean = np.bincount(lab.ravel(), weights=up.ravel(), minlength=n) / np.maximum(stats[:, cv2.CC_STAT_AREA], 1)
        small_hole |= mean >= hole_prob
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
    against its digest in tasks.common.shipped); `flip`: average with the mirror image; `threshold`: foreground
    probability, 0..1; `reach`: snap_edge's reach at the working size, pixels (0: no snapping).
    Returns a tasks.image.segment.Segmentation at the photo's size."""
    import torch

    from tasks.common.raster import resize_mask
    from tasks.common.torch_model import torch_threads
    from tasks.image.segment import Segmentation, shrink
    from tasks.image.sheet import find_sheet, inner_sheet

    torch.set_num_threads(min(torch.get_num_threads(), torch_threads()))
    model = resolve_weights(weights)
    small = shrink(rgb, WORK_SIZE)
    prob = probability(model, rgb, flip)  # from the full photo: faint strokes are widened before it shrinks
    sheet = find_sheet(small)
    if not sheet.all():  # the table beside the sheet is never the character (the net sometimes thinks so)
        prob = prob * (resize_mask(inner_sheet(sheet), prob.shape) > 0)
    mask, count = mask_from_probability(small, prob, threshold, reach)
    return Segmentation(resize_mask(mask, rgb.shape[:2]), count)


def choose(classical: Segmentation, net: Segmentation, agree: float = AGREE_IOU) -> tuple[Segmentation, str]:
    """Pick between the classical and the network's segmentation of one photo: the network's only when
    the two masks overlap by IoU < `agree` and the classical mask's area is outside AGREE_AREA times the
    network's (the classical path's failures flood the paper or lose whole regions); else the
    classical one, whose edge is the ink's own."""
    union = int((classical.mask | net.mask).sum())
    overlap = float((classical.mask & net.mask).sum() / union) if union else 1.0
    ratio = float(classical.mask.sum()) / max(float(net.mask.sum()), 1.0)
    lost_or_flooded = not (AGREE_AREA[0] <= ratio <= AGREE_AREA[1])
    return (net, "net") if overlap < agree and lost_or_flooded else (classical, "classical")
