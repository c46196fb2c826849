"""The training loop the learned models share (contour detector, keypoints, segmentation net).

AdamW-style optimiser given by the caller, linear warm-up then cosine decay, a validation every
`eval_every` steps whose best checkpoint is kept in fp16, and a curve of loss, learning rate and
validation scores (one JSON line per point in the task log).
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any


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


def half_state(model) -> dict:
    """Copy the model's state dict with floating tensors in fp16 (halves the shipped file)."""
    return {k: (v.detach().half() if v.is_floating_point() else v.detach()).clone()
            for k, v in model.state_dict().items()}


@dataclass
class Fitted:
    """What `fit` returns: the kept fp16 state, its step and validation scores, the curve, timings."""

    state: dict
    step: int
    scores: dict[str, Any] | None
    curve: list[dict[str, Any]] = field(default_factory=list)
    train_seconds: float = 0.0
    val_seconds: float = 0.0


def fit(model, opt, steps: int, warmup: float, eval_every: int, loss_at: Callable[[int], Any],
        validate: Callable[[], dict[str, Any]] | None = None, rank: Callable[[dict], tuple] | None = None,
        progress: Callable[..., Iterable[int]] | None = None) -> Fitted:
    """Run `steps` optimiser steps on `loss_at(step)`; every `eval_every` steps (and at the end) record
    a curve point and, with `validate`, keep the state whose `rank(scores)` is highest (else the last)."""
    sched = warmup_cosine(opt, steps, warmup)
    out = Fitted(state={}, step=-1, scores=None)
    best_key: tuple | None = None
    window: list[float] = []
    t_train = time.perf_counter()
    for step in (progress(range(steps), label="train") if progress else range(steps)):
        loss = loss_at(step)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        window.append(loss.item())
        if (step + 1) % eval_every and step + 1 != steps:
            continue
        point: dict[str, Any] = {"step": step + 1, "loss": round(sum(window) / len(window), 5),
                                 "lr": opt.param_groups[0]["lr"], "seconds": round(time.perf_counter() - t_train, 2)}
        window = []
        if validate is not None:
            t_val = time.perf_counter()
            sc = validate()
            out.val_seconds += time.perf_counter() - t_val
            point.update({f"val_{k}": v for k, v in sc.items()})
            key = rank(sc) if rank else ()
            if best_key is None or key > best_key:
                best_key = key
                out.state, out.step, out.scores = half_state(model), step + 1, sc
        out.curve.append(point)
        print(json.dumps(point), flush=True)
    out.train_seconds = time.perf_counter() - t_train - out.val_seconds
    if not out.state:  # no validation set: keep the last weights
        out.state, out.step = half_state(model), steps
    return out
