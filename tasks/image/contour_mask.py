"""Learned contour-line mask M_c of a prepared drawing: FFC-ResNet inference (paper §3.1).

Outputs match contour_mask_baseline's (contour_mask.png 0/255, overlay.png), so either task can
feed inpaint. The weights file is what train_contour writes: {"format", "config", "state_dict"}.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import read_prepared, write_png
from tasks.image.contour_mask_baseline import contour_overlay
from tasks.image.ffc_resnet import FORMAT

if TYPE_CHECKING:
    import numpy as np

EXPECTED = f"expected a weights.pt written by train_contour (format {FORMAT!r})"


class ContourMaskParams(Params):
    """Inference settings of the learned contour detector."""

    threshold: float = Field(0.5, gt=0, lt=1, description="contour probability above which a pixel is contour, 0..1")


def load_model(path: Path):  # -> torch.nn.Module
    """Build the FFC-ResNet stored in a weights file, fused and channels-last for CPU inference."""
    import torch

    from tasks.common.torch_model import load_network
    from tasks.image.ffc_resnet import build, fuse_for_inference

    model, _ = load_network(path, "weights", FORMAT, "spinup FFC contour model", EXPECTED, build)
    return fuse_for_inference(model).to(memory_format=torch.channels_last)


def predict(model, rgb: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """Contour probability of an (H, W, 3) uint8 drawing with (H, W) bool mask; (H, W) float32, 0 outside the mask."""
    import numpy as np
    import torch

    from tasks.common.torch_model import torch_threads
    from tasks.image.ffc_resnet import to_input

    torch.set_num_threads(torch_threads())
    h, w = mask.shape
    m = model.multiple
    ph, pw = -h % m, -w % m
    # Pad with the border's paper colour and an empty mask: the net sees more paper, nothing new.
    rgb_p = np.pad(rgb, ((0, ph), (0, pw), (0, 0)), mode="edge")
    mask_p = np.pad(mask, ((0, ph), (0, pw)))
    x = to_input(torch.from_numpy(rgb_p).permute(2, 0, 1)[None], torch.from_numpy(mask_p)[None, None])
    with torch.inference_mode():
        logit = model(x.contiguous(memory_format=torch.channels_last))
    prob = torch.sigmoid(logit)[0, 0, :h, :w].float().numpy()
    return np.where(mask, prob, 0.0).astype(np.float32)


@task(
    params=ContourMaskParams,
    inputs=("prepared", "weights"),
    outputs=("contour_mask.png", "overlay.png"),
    libraries=("torch", "numpy", "opencv-contrib-python-headless"),
)
def contour_mask(ctx: TaskContext, params: ContourMaskParams, prepared: Path, weights: Path) -> None:
    """Write the learned contour mask M_c (0/255, inside the mask) of a prepared drawing and an overlay into ctx.out."""
    rgb, mask = read_prepared(prepared)
    model = load_model(weights)
    mc = (predict(model, rgb, mask) >= params.threshold) & mask
    write_png(ctx.out / "contour_mask.png", mc)
    write_png(ctx.out / "overlay.png", contour_overlay(rgb, mask, mc))
