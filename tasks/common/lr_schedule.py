"""The learning-rate schedule the trainers share (contour detector, keypoints, segmentation net)."""

from __future__ import annotations


def warmup_cosine(opt, steps: int, warmup: float):
    """Return a LambdaLR of `opt`: linear warm-up over `warmup` of the `steps`, then a cosine decay to 0."""
    import math

    import torch

    warm = max(1, int(warmup * steps))

    def lr_at(step: int) -> float:
        if step < warm:
            return (step + 1) / warm
        return 0.5 * (1 + math.cos(math.pi * (step - warm) / max(1, steps - warm)))

    return torch.optim.lr_scheduler.LambdaLR(opt, lr_at)
