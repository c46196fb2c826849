"""Get the networks ready to run: load a weights file, fold batch norms for inference, size torch's threads.

What every torch stage shares. A weights file is {"format", "config", "state_dict"} as
train_contour, train_texture and train_outline write it. Bad files raise InputError with one line:
what was seen, what was expected.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from spinup.errors import InputError


def torch_threads() -> int:
    """CPU threads for torch: SPINUP_THREADS when set (not a task param: results do not depend on it), else every core.

    On a shared 2-core machine two processes with 2 threads each slow torch's small ops ~20-40×
    (every parallel region waits for a descheduled thread); `spinup make -j N` sets cores/N."""
    v = os.environ.get("SPINUP_THREADS", "").strip()
    if v:
        try:
            n = int(v)
        except ValueError:
            raise InputError(f"SPINUP_THREADS={v!r}; expected a positive integer") from None
        if n < 1:
            raise InputError(f"SPINUP_THREADS={v!r}; expected a positive integer")
        return n
    return os.cpu_count() or 1


def load_network(path: Path, role: str, fmt: str, what: str, expected: str, build: Callable[..., Any]
                 ) -> tuple[Any, dict]:
    """Read a weights file (or a directory holding weights.pt) of format `fmt` and build its network.

    `what` names the model in errors ("spinup FFC contour model"); returns (module, document)."""
    import torch

    path = Path(path)
    if path.is_dir():  # a training task's output directory rather than its weights.pt
        path = path / "weights.pt"
    if not path.is_file():
        raise InputError(f"{role}: file {path} does not exist; {expected}")
    try:
        doc = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # noqa: BLE001  (pickle, zip and torch errors alike mean "not a weights file")
        why = str(e).splitlines()[0][:120] if str(e) else type(e).__name__
        raise InputError(f"{role}: {path} cannot be read as a torch file ({why}); {expected}") from None
    got = doc.get("format") if isinstance(doc, dict) else None
    if got != fmt or not isinstance(doc.get("config"), dict) or not isinstance(doc.get("state_dict"), dict):
        raise InputError(f"{role}: {path} is not a {what} (format {got!r}); {expected}")
    try:
        model = build(**doc["config"])
        model.load_state_dict({k: v.float() if v.is_floating_point() else v for k, v in doc["state_dict"].items()})
    except (TypeError, ValueError, RuntimeError) as e:
        why = str(e).replace("\n", " ")[:160]
        raise InputError(f"{role}: {path} does not match its config ({why}); {expected}") from None
    return model, doc


def n_parameters(model) -> int:
    """Count the model's trainable parameters."""
    return sum(p.numel() for p in model.parameters() if p.requires_grad)


def fold_batch_norms(model, convs: tuple[type, ...] = ()):
    """Fold each conv → BatchNorm2d pair of an nn.Sequential in `model` into the conv; returns it in eval mode.

    Conv2d and ConvTranspose2d fold, and any `convs` types with a (C_out, ...) `weight` and `bias` (the
    RIC conv); a norm after something else (e.g. a sum of convs) stays. Changes `model` in place."""
    import torch
    from torch import nn
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    model.eval()
    with torch.no_grad():
        for seq in [m for m in model.modules() if isinstance(m, nn.Sequential)]:
            for i in range(len(seq) - 1):
                conv, bn = seq[i], seq[i + 1]
                if isinstance(conv, (nn.Conv2d, nn.ConvTranspose2d, *convs)) and isinstance(bn, nn.BatchNorm2d):
                    seq[i] = fuse_conv_bn_eval(conv, bn, transpose=isinstance(conv, nn.ConvTranspose2d))
                    seq[i + 1] = nn.Identity()
    return model
