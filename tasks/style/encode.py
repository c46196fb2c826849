"""encode: write a stylised clip as GIF, MP4 and a PNG sequence, with an optional comparison strip.

Frames come from `stylize` (frames/{i:04d}_stylized.png, RGBA) and are composited over the
background colour. The strip puts the drawing, the unstylised render and the stylised frame side
by side (drawing | unstylized | stylized) so the style transfer can be judged at a glance.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np


class EncodeParams(Params):
    """Which files the clip is written as."""

    gif: bool = Field(True, description="write animation.gif")
    mp4: bool = Field(True, description="write animation.mp4 (MPEG-4 part 2, OpenCV's encoder)")
    png: bool = Field(True, description="write the PNG sequence png/{i:04d}.png")
    strip: bool = Field(True, description="also write strip.gif: drawing | unstylized | stylized")
    gif_size: int = Field(320, ge=32, le=2048, description="side of each GIF panel, pixels")
    background: tuple[int, int, int] = Field((255, 255, 255), description="background colour, 8-bit RGB")


def composite(rgba: np.ndarray, background: tuple[int, int, int]) -> np.ndarray:
    """(S, S, 3) uint8 of (S, S, 4) uint8 `rgba` over a flat background colour."""
    import numpy as np

    a = rgba[..., 3:4].astype(np.float32) / 255
    return np.rint(rgba[..., :3] * a + np.asarray(background, np.float32) * (1 - a)).astype(np.uint8)


def write_mp4(path: Path, frames: list, fps: float) -> None:
    """Write (H, W, 3) uint8 frames (even sides) as an MP4 file."""
    import cv2

    h, w = frames[0].shape[:2]
    vw = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (w - w % 2, h - h % 2))
    if not vw.isOpened():
        raise OSError("encode: OpenCV cannot open an MP4 writer")
    for f in frames:
        vw.write(cv2.cvtColor(f[: h - h % 2, : w - w % 2], cv2.COLOR_RGB2BGR))
    vw.release()


def panel(img: np.ndarray, side: int) -> np.ndarray:
    """Centre (H, W, 3) `img` on a white square canvas of `side` (padding or cropping)."""
    import numpy as np

    out = np.full((side, side, 3), 255, np.uint8)
    h, w = img.shape[:2]
    y0, x0 = (side - h) // 2, (side - w) // 2
    sy, sx = max(0, -y0), max(0, -x0)
    dy, dx = max(0, y0), max(0, x0)
    hh, ww = min(h - sy, side - dy), min(w - sx, side - dx)
    out[dy:dy + hh, dx:dx + ww] = img[sy:sy + hh, sx:sx + ww]
    return out


@task(params=EncodeParams, inputs=("stylized", "frames", "prepared"), outputs=("encode.json",),
      libraries=("numpy", "opencv-contrib-python-headless", "pillow"))
def encode(ctx: TaskContext, params: EncodeParams, stylized: Path, frames: Path, prepared: Path) -> None:
    """Write the stylised frames as GIF / MP4 / PNGs, and the comparison strip."""
    import numpy as np

    from tasks.common.frames import read_frame, read_index, write_gif
    from tasks.common.raster import read_prepared, write_png

    doc = json.loads((Path(stylized) / "stylized.json").read_text(encoding="utf-8"))
    n, fps = int(doc["count"]), float(doc["fps"])
    if n < 1:
        raise InputError("encode: stylized.json lists 0 frames, expected at least one")
    clip = [composite(_rgba(Path(stylized) / "frames" / f"{i:04d}_stylized.png"), params.background)
            for i in ctx.progress(range(n), label="read")]
    written = []
    if params.png:
        (ctx.out / "png").mkdir()
        for i, f in enumerate(clip):
            write_png(ctx.out / "png" / f"{i:04d}.png", f)
        written.append("png/")
    if params.gif:
        write_gif(ctx.out / "animation.gif", clip, fps, params.gif_size)
        written.append("animation.gif")
    if params.mp4:
        write_mp4(ctx.out / "animation.mp4", clip, fps)
        written.append("animation.mp4")
    if params.strip:
        side = max(read_index(frames)["size"], clip[0].shape[0])
        drawing = panel(read_prepared(prepared)[0], side)
        strip = []
        for i, f in enumerate(clip):
            raw = read_frame(frames, i)
            plain = composite(np.dstack([raw.color, raw.mask.astype(np.uint8) * 255]), params.background)
            strip.append(np.concatenate([drawing, panel(plain, side), panel(f, side)], 1))
        write_gif(ctx.out / "strip.gif", strip, fps, params.gif_size)
        written.append("strip.gif")
    (ctx.out / "encode.json").write_text(json.dumps({"frames": n, "fps": fps, "files": written}, indent=2) + "\n")


def _rgba(path: Path) -> np.ndarray:
    """(S, S, 4) uint8 RGBA of a stylised frame (opaque when the PNG has no alpha)."""
    import numpy as np

    from tasks.common.raster import read_rgba

    rgb, alpha = read_rgba(path, "stylized frame")
    return np.dstack([rgb, alpha if alpha is not None else np.full(rgb.shape[:2], 255, np.uint8)])
