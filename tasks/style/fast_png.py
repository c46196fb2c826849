"""Write stylised frames as PNGs at zlib level 1: 3.5x faster than level 6 for ~20 % more bytes.

`tasks.common.raster.write_png` (level 6, RGB or grey) is in nearly every task's code, so changing
it would re-key the whole pipeline; the clip stages, which write ~100 frames per clip, use this one.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def write_fast_png(path: Path, img: np.ndarray) -> None:
    """Write an (H, W, 3) RGB or (H, W, 4) RGBA uint8 array as a level-1 PNG with deterministic bytes."""
    import cv2
    import numpy as np

    code = cv2.COLOR_RGB2BGR if img.shape[-1] == 3 else cv2.COLOR_RGBA2BGRA
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(img), code), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise OSError(f"cannot encode {Path(path).name} as PNG")
    Path(path).write_bytes(buf.tobytes())
