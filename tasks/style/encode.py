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
    mp4: bool = Field(True, description="write animation.mp4 (H.264, yuv420p: plays in browsers)")
    png: bool = Field(True, description="write the PNG sequence png/{i:04d}.png")
    strip: bool = Field(True, description="also write strip.gif: drawing | unstylized | stylized")
    gif_size: int | None = Field(None, ge=32, le=2048, description="height of the GIF and of each strip panel, "
                                 "pixels (default: the rendered frames' side, as the MP4 and PNGs are; smaller "
                                 "makes smaller files)")
    background: tuple[int, int, int] = Field((255, 255, 255), description="background colour, 8-bit RGB")


def write_mp4(path: Path, frames: list, fps: float) -> None:
    """Write (H, W, 3) uint8 frames as a browser-playable MP4 (H.264, yuv420p; odd sides are cropped)."""
    import imageio_ffmpeg
    import numpy as np

    h, w = frames[0].shape[:2]
    h, w = h - h % 2, w - w % 2  # yuv420p needs even sides
    # bitexact + no metadata: the same frames give the same bytes (early cut-off downstream). "veryfast":
    # 0.6 s instead of 1.1 s ("medium") for a 24-frame 640² clip here, 47.1 against 47.6 dB PSNR, same size.
    writer = imageio_ffmpeg.write_frames(
        str(path), (w, h), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p", quality=None,
        macro_block_size=1, ffmpeg_log_level="error",
        output_params=["-crf", "18", "-preset", "veryfast", "-threads", "1", "-movflags", "+faststart",
                       "-fflags", "+bitexact", "-flags:v", "+bitexact", "-map_metadata", "-1"])
    writer.send(None)
    for f in frames:
        writer.send(np.ascontiguousarray(f[:h, :w]))
    writer.close()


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

    from tasks.common.frames import read_color, read_index, resize_to_height, write_fast_png, write_gif
    from tasks.common.raster import composite_over_white, read_prepared

    doc = json.loads((Path(stylized) / "stylized.json").read_text(encoding="utf-8"))
    n, fps = int(doc["count"]), float(doc["fps"])
    if n < 1:
        raise InputError("encode: stylized.json lists 0 frames, expected at least one")
    clip = [_on_background(Path(stylized) / "frames" / f"{i:04d}_stylized.png", params.background)
            for i in ctx.progress(range(n), label="read")]
    written = []
    if params.png:
        (ctx.out / "png").mkdir()
        for i, f in enumerate(clip):
            write_fast_png(ctx.out / "png" / f"{i:04d}.png", f)
        written.append("png/")
    if params.gif:
        write_gif(ctx.out / "animation.gif", clip, fps, params.gif_size)
        written.append("animation.gif")
    if params.mp4:
        write_mp4(ctx.out / "animation.mp4", clip, fps)
        written.append("animation.mp4")
    if params.strip:
        side = max(read_index(frames)["size"], clip[0].shape[0])
        small = params.gif_size or clip[0].shape[0]
        drawing = resize_to_height(panel(read_prepared(prepared)[0], side), small)
        strip = []
        for i, f in enumerate(clip):
            color, mask = read_color(frames, i)
            plain = composite_over_white(color, mask.astype(np.uint8) * 255, params.background)
            strip.append(np.concatenate([drawing, resize_to_height(panel(plain, side), small),
                                         resize_to_height(panel(f, side), small)], 1))
        write_gif(ctx.out / "strip.gif", strip, fps)  # its panels are already `small` high
        written.append("strip.gif")
    (ctx.out / "encode.json").write_text(json.dumps({"frames": n, "fps": fps, "files": written}, indent=2) + "\n")


def _on_background(path: Path, background: tuple[int, int, int]) -> np.ndarray:
    """(S, S, 3) uint8 stylised frame over the background colour (as it is when the PNG has no alpha)."""
    from tasks.common.raster import composite_over_white, read_rgba

    rgb, alpha = read_rgba(path, "stylized frame")
    return rgb if alpha is None else composite_over_white(rgb, alpha, background)
