"""Read the samples a synth_bipeds task wrote: drawing, mask and contour label per seed."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def synth_samples(data: Path) -> list[Path]:
    """List the seed directories of a synth_bipeds or synth_photos output, or of every such output directly under `data`."""
    data = Path(data)
    chunks = [data] if (data / "index.json").is_file() else sorted(
        (d for d in data.iterdir() if (d / "index.json").is_file()), key=lambda d: (len(d.name), d.name))
    out = []
    for chunk in chunks:
        for seed in json.loads((chunk / "index.json").read_text())["seeds"]:
            out.append(chunk / f"{int(seed):06d}")
    return out


def read_sample(sample: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Read a synth sample's drawing (H, W, 3) uint8, mask (H, W) bool and contour label (H, W) bool."""
    from tasks.common.raster import read_gray, read_rgba

    rgb, _ = read_rgba(sample / "drawing.png", f"{sample}/drawing.png")
    return rgb, read_gray(sample / "mask.png", "mask") > 127, read_gray(sample / "contour.png", "contour") > 127
