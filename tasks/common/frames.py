"""Read and write rendered frame sequences: the layout every render, stylize and encode stage shares.

A frame directory (the output of `render`, or the `frames/` of a keyframe) holds, for frame i:

    {i:04d}_color.png   RGBA uint8: unlit vertex colour F (sRGB), alpha = mask G_mask (0/255)
    {i:04d}_pos.png     RGB uint16: positional hint G_pos = rest-pose (x / R, y / R) of the surface
                        point (world frame of tasks.common.mesh_io, so y is up); B = 1 + its rest-pose
                        z / R + 1/2 in 65534 steps inside the mask (65535 where unknown), 0 outside
    {i:04d}_edge.png    grey uint8: edge map G_edge, 0/255
    {i:04d}_depth.png   grey uint16: depth, 0 = background, larger = nearer the camera
    frames.json         {"format": FRAMES_FORMAT, "count": N, "size": R, "fps": f, ...}
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np

FRAMES_FORMAT = "spinup.frames/1"
_U16 = 65535


@dataclass(frozen=True)
class Frame:
    """One rendered frame: (R, R, 3) uint8 color, (R, R) bool mask, (R, R, 2) float32 pos in [0, 1],
    (R, R) bool edge, (R, R) float32 depth (0 = background, larger = nearer; units of the render),
    (R, R) float32 rest_z in [0, 1] (rest-pose z / R + 1/2; None when not rendered, 1 when read back so)."""

    color: np.ndarray
    mask: np.ndarray
    pos: np.ndarray
    edge: np.ndarray
    depth: np.ndarray
    rest_z: np.ndarray | None = None


def canvas_side(side: int, margin: float) -> int:
    """Side of the rendered canvas, pixels: the drawing's side times the margin, rounded to even."""
    return 2 * round(side * margin / 2)


def rest_points(frame: Frame) -> np.ndarray:
    """Return the (R, R, 3) float64 rest-pose position of each pixel's surface point, units of R
    (z is 0 for frames rendered without it, so front and back then coincide)."""
    import numpy as np

    z = np.zeros(frame.mask.shape) if frame.rest_z is None else frame.rest_z.astype(np.float64) - 0.5
    return np.dstack([frame.pos.astype(np.float64), np.where(frame.mask, z, 0.0)])


def frame_name(i: int, what: str) -> str:
    """File name of frame i's `what` layer (color, pos, edge, depth)."""
    return f"{i:04d}_{what}.png"


def write_frame(out: Path, i: int, frame: Frame, depth_scale: float) -> None:
    """Write frame i under `out`; depth is stored as round(depth * depth_scale) in uint16."""
    import cv2
    import numpy as np

    out = Path(out)
    m = frame.mask.astype(np.uint8) * 255
    rgba = np.dstack([frame.color, m])
    pos = np.zeros(frame.mask.shape + (3,), np.uint16)
    pos[..., :2] = np.clip(np.rint(frame.pos * _U16), 0, _U16).astype(np.uint16)
    if frame.rest_z is None:
        pos[..., 2] = np.where(frame.mask, _U16, 0)
    else:
        z = 1 + np.rint(np.clip(frame.rest_z, 0, 1) * (_U16 - 1))
        pos[..., 2] = np.where(frame.mask, z, 0).astype(np.uint16)
    depth = np.clip(np.rint(frame.depth * depth_scale), 0, _U16).astype(np.uint16)
    for what, img in (("color", cv2.cvtColor(rgba, cv2.COLOR_RGBA2BGRA)),
                      ("pos", np.ascontiguousarray(pos[..., ::-1])),
                      ("edge", frame.edge.astype(np.uint8) * 255), ("depth", depth)):
        ok, buf = cv2.imencode(".png", np.ascontiguousarray(img), [cv2.IMWRITE_PNG_COMPRESSION, 1])
        if not ok:
            raise OSError(f"cannot encode frame {i} {what}")
        (out / frame_name(i, what)).write_bytes(buf.tobytes())


def _read(path: Path, flags: int) -> np.ndarray:
    import cv2

    img = cv2.imread(str(path), flags)
    if img is None:
        raise InputError(f"frames: cannot read {path.name}: missing or not a PNG, expected a frame written by render")
    return img


def read_frame(directory: Path, i: int, depth_scale: float | None = None) -> Frame:
    """Read frame i from a frame directory; depth divided by depth_scale (frames.json's by default)."""
    import cv2
    import numpy as np

    d = Path(directory)
    if depth_scale is None:
        depth_scale = float(read_index(d).get("depth_scale", 1.0))
    color, mask = read_color(d, i)
    pos = _read(d / frame_name(i, "pos"), cv2.IMREAD_UNCHANGED)[..., ::-1]
    edge = _read(d / frame_name(i, "edge"), cv2.IMREAD_GRAYSCALE)
    depth = _read(d / frame_name(i, "depth"), cv2.IMREAD_UNCHANGED)
    rest_z = np.clip(pos[..., 2].astype(np.float32) - 1, 0, None) / (_U16 - 1)
    return Frame(color=color, mask=mask, pos=(pos[..., :2].astype(np.float32) / _U16), edge=edge > 127,
                 depth=depth.astype(np.float32) / depth_scale, rest_z=rest_z)


def read_color(directory: Path, i: int) -> tuple[np.ndarray, np.ndarray]:
    """Read only frame i's colour F (S, S, 3) uint8 and mask (S, S) bool."""
    import cv2
    import numpy as np

    bgra = _read(Path(directory) / frame_name(i, "color"), cv2.IMREAD_UNCHANGED)
    if bgra.ndim != 3 or bgra.shape[2] != 4:
        raise InputError(f"frames: {frame_name(i, 'color')} has shape {bgra.shape}, expected RGBA")
    return np.ascontiguousarray(bgra[..., 2::-1]), bgra[..., 3] > 127


def write_index(out: Path, count: int, size: int, fps: float, **extra) -> None:
    """Write frames.json for `count` frames of side `size` at `fps` frames per second."""
    doc = {"format": FRAMES_FORMAT, "count": int(count), "size": int(size), "fps": float(fps), **extra}
    (Path(out) / "frames.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")


def read_index(directory: Path) -> dict:
    """Read and check a frame directory's frames.json."""
    path = Path(directory) / "frames.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise InputError(f"frames: cannot read {path.name} ({exc.__class__.__name__}), expected a render output") from None
    if doc.get("format") != FRAMES_FORMAT:
        raise InputError(f"frames: frames.json format {doc.get('format')!r}, expected {FRAMES_FORMAT!r}")
    return doc


def on_white(frame: Frame) -> np.ndarray:
    """(S, S, 3) uint8 colour of a frame over a white background."""
    import numpy as np

    from tasks.common.raster import composite_over_white

    return composite_over_white(frame.color, frame.mask.astype(np.uint8) * 255)


def write_gif(path: Path, frames: list, fps: float, size: int | None = None) -> None:
    """Write (H, W, 3) uint8 frames as a looping GIF (optionally resized to height `size`).

    One 256-colour palette serves the whole clip (median cut over up to 8 frames spread through it,
    no dithering): a colour keeps its index from frame to frame, so flat areas do not shimmer."""
    import numpy as np
    from PIL import Image

    frames = [resize_to_height(f, size) for f in frames] if size else list(frames)
    pick = np.linspace(0, len(frames) - 1, min(len(frames), 8)).round().astype(int)
    mosaic = Image.fromarray(np.concatenate([frames[i] for i in pick], 0))
    palette = mosaic.quantize(256, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    ims = [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    ims[0].save(path, save_all=True, append_images=ims[1:], duration=max(20, round(1000 / fps)), loop=0,
                optimize=False)


def resize_to_height(img: np.ndarray, size: int) -> np.ndarray:
    """(H, W, C) uint8 → (size, round(W·size/H), C): area averaging when shrinking, Lanczos when growing."""
    import cv2

    h, w = img.shape[:2]
    if h == size:
        return img
    interp = cv2.INTER_AREA if size < h else cv2.INTER_LANCZOS4
    return cv2.resize(img, (max(1, round(w * size / h)), size), interpolation=interp)


def write_fast_png(path: Path, img: np.ndarray) -> None:
    """Write an (H, W, 3) RGB or (H, W, 4) RGBA uint8 array as a level-1 PNG with deterministic bytes.

    Level 1 is 3.5x faster than level 6 for ~20 % more bytes; the clip stages write ~100 frames per clip.
    `tasks.common.raster.write_png` (level 6, RGB or grey) stays a function of its own: the training tasks
    reach it (their previews), so giving it a level argument would retrain every character.
    """
    import cv2
    import numpy as np

    code = cv2.COLOR_RGB2BGR if img.shape[-1] == 3 else cv2.COLOR_RGBA2BGRA
    ok, buf = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(img), code), [cv2.IMWRITE_PNG_COMPRESSION, 1])
    if not ok:
        raise OSError(f"cannot encode {Path(path).name} as PNG")
    Path(path).write_bytes(buf.tobytes())
