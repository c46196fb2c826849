"""Read, write, crop and draw 8-bit raster images; every array is RGB, never BGR.

Numpy and OpenCV are imported inside the functions so that importing a task stays cheap.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError

if TYPE_CHECKING:
    import numpy as np

_MAGIC = {b"\x89PNG\r\n\x1a\n": "PNG", b"\xff\xd8\xff": "JPEG"}
MAX_PIXELS = 40_000_000  # default decode limit (an 8000 x 5000 scan); SPINUP_MAX_PIXELS overrides it


def max_pixels() -> int:
    """Return the largest image (width x height) any task decodes: $SPINUP_MAX_PIXELS or MAX_PIXELS."""
    import os

    try:
        return max(1, int(os.environ.get("SPINUP_MAX_PIXELS") or MAX_PIXELS))
    except ValueError:
        return MAX_PIXELS


def header_size(data: bytes) -> tuple[int, int] | None:
    """Return (width, height) from a PNG's IHDR or a JPEG's SOF marker without decoding, or None."""
    if data.startswith(b"\x89PNG\r\n\x1a\n"):
        if len(data) >= 24 and data[12:16] == b"IHDR":
            return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")
        return None
    if data.startswith(b"\xff\xd8"):
        i = 2
        while i + 9 < len(data):
            if data[i] != 0xFF:
                return None
            marker = data[i + 1]
            if marker == 0xFF:  # fill byte
                i += 1
                continue
            if marker in (0x01, *range(0xD0, 0xD8)):  # standalone markers
                i += 2
                continue
            length = int.from_bytes(data[i + 2:i + 4], "big")
            if 0xC0 <= marker <= 0xCF and marker not in (0xC4, 0xC8, 0xCC):
                return int.from_bytes(data[i + 7:i + 9], "big"), int.from_bytes(data[i + 5:i + 7], "big")
            if length < 2:
                return None
            i += 2 + length
    return None


def check_pixels(data: bytes, role: str, path: Path) -> None:
    """Refuse an image whose header declares more than `max_pixels()` pixels, before it is decoded."""
    size = header_size(data)
    limit = max_pixels()
    if size is None:  # no size we can check: a decoder that resyncs past the damage could allocate anything
        raise InputError(f"{role}: {path} holds a damaged {_sniff(data) or 'image'} header (no readable size); "
                         "expected a PNG or JPEG image")
    if size[0] * size[1] > limit:
        w, h = size
        raise InputError(f"{role}: {path} is {w}x{h} pixels ({w * h / 1e6:.1f} MP), over the limit of "
                         f"{limit / 1e6:.1f} MP; set SPINUP_MAX_PIXELS to raise it, or scale the image down")


def _read_bytes(path: Path, role: str) -> bytes:
    """Return the bytes of `path`, or raise InputError naming `role`."""
    try:
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{role}: file {path} does not exist; expected a PNG or JPEG image") from None
    except OSError as e:
        raise InputError(f"{role}: cannot read {path} ({e.strerror or e}); expected a PNG or JPEG image") from None
    if not data:
        raise InputError(f"{role}: file {path} is empty; expected a PNG or JPEG image")
    return data


def _sniff(data: bytes) -> str | None:
    """Name the image format from its magic bytes (the store drops file suffixes)."""
    for magic, name in _MAGIC.items():
        if data.startswith(magic):
            return name
    return None


def _decode(data: bytes, role: str, path: Path) -> np.ndarray:
    """Decode image bytes to an (H, W[, C]) uint8 array in OpenCV channel order."""
    import cv2
    import numpy as np

    kind = _sniff(data)
    if kind is not None:
        check_pixels(data, role, path)
    # JPEG: IMREAD_COLOR applies the EXIF orientation phones write; PNG: keep alpha and bit depth.
    flags = cv2.IMREAD_COLOR if kind == "JPEG" else cv2.IMREAD_UNCHANGED
    img = cv2.imdecode(np.frombuffer(data, np.uint8), flags)
    if img is None or img.size == 0:
        seen = f"a damaged {kind} file" if kind else "data that is not an image"  # never echo its bytes
        raise InputError(f"{role}: {path} holds {seen}; expected a PNG or JPEG image")
    if img.dtype == np.uint16:
        img = (img >> 8).astype(np.uint8)
    elif img.dtype != np.uint8:
        raise InputError(f"{role}: {path} has {img.dtype} pixels; expected an 8- or 16-bit image")
    return img


def read_rgba(path: Path, role: str) -> tuple[np.ndarray, np.ndarray | None]:
    """Read an image file as (H, W, 3) uint8 RGB plus its (H, W) uint8 alpha, or None without one."""
    import cv2

    img = _decode(_read_bytes(path, role), role, path)
    if img.ndim == 2:
        return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB), None
    if img.shape[2] == 4:
        return cv2.cvtColor(img, cv2.COLOR_BGRA2RGB), img[:, :, 3].copy()
    if img.shape[2] == 2:  # grey + alpha PNGs decode as two channels
        return cv2.cvtColor(img[:, :, 0], cv2.COLOR_GRAY2RGB), img[:, :, 1].copy()
    return cv2.cvtColor(img[:, :, :3], cv2.COLOR_BGR2RGB), None


def read_gray(path: Path, role: str) -> np.ndarray:
    """Read an image file as (H, W) uint8 grey; a translucent RGBA file gives its alpha."""
    import cv2
    import numpy as np

    rgb, alpha = read_rgba(path, role)
    if alpha is not None and alpha.min() < 255:
        return alpha
    if np.array_equal(rgb[:, :, 0], rgb[:, :, 1]) and np.array_equal(rgb[:, :, 0], rgb[:, :, 2]):
        return rgb[:, :, 0].copy()
    return cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY)


def read_mask(path: Path, role: str, size: tuple[int, int] | None = None) -> np.ndarray:
    """Read a mask file as (H, W) bool (grey > 127); check its (W, H) `size` and that it is non-empty."""
    gray = read_gray(path, role)
    h, w = gray.shape
    if size is not None and (w, h) != tuple(size):
        raise InputError(
            f"{role}: mask is {w}x{h} but the drawing is {size[0]}x{size[1]}; expected the same size ({path})"
        )
    mask = gray > 127
    if not mask.any():
        raise InputError(
            f"{role}: mask {path} has no foreground pixel (all values <= 127); expected white (255) on the character"
        )
    return mask


def read_prepared(prepared: Path) -> tuple[np.ndarray, np.ndarray]:
    """Read the drawing.png and mask.png a prepare task wrote: (R, R, 3) uint8 RGB, (R, R) bool."""
    rgb, _ = read_rgba(Path(prepared) / "drawing.png", "prepared/drawing.png")
    h, w = rgb.shape[:2]
    return rgb, read_mask(Path(prepared) / "mask.png", "prepared/mask.png", (w, h))


def write_png(path: Path, img: np.ndarray) -> None:
    """Write an (H, W) grey, (H, W) bool or (H, W, 3) RGB uint8 array as a PNG with deterministic bytes."""
    import cv2
    import numpy as np

    if img.dtype == bool:
        img = img.astype(np.uint8) * 255
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_RGB2BGR)
    ok, buf = cv2.imencode(".png", np.ascontiguousarray(img), [cv2.IMWRITE_PNG_COMPRESSION, 6])
    if not ok:
        raise OSError(f"cannot encode {path} as PNG")
    Path(path).write_bytes(buf.tobytes())


def composite_over_white(rgb: np.ndarray, alpha: np.ndarray, background: tuple[int, int, int] = (255, 255, 255)
                         ) -> np.ndarray:
    """Blend (H, W, 3) uint8 RGB over white (or 8-bit RGB `background`) with (H, W) uint8 alpha; returns (H, W, 3) uint8."""
    import numpy as np

    a = alpha.astype(np.float32)[:, :, None] / 255.0
    out = rgb.astype(np.float32) * a + np.asarray(background, np.float32) * (1.0 - a)
    return np.clip(np.rint(out), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class SquareCrop:
    """A square window of a source image, mapped onto a `size`-pixel square.

    Coordinates put pixel centres at integers, so a source point p maps to p·scale + offset.
    """

    x0: int  # left column of the window in the source, pixels (may be negative: padding)
    y0: int  # top row of the window in the source, pixels (may be negative: padding)
    side: int  # side of the window in the source, pixels
    size: int  # side of the output image, pixels

    @property
    def scale(self) -> float:
        return self.size / self.side

    @property
    def offset(self) -> tuple[float, float]:
        s = self.scale
        return ((0.5 - self.x0) * s - 0.5, (0.5 - self.y0) * s - 0.5)

    def apply(self, xy: np.ndarray) -> np.ndarray:
        """Map (N, 2) source x, y to output pixels; returns (N, 2) float64."""
        import numpy as np

        return np.asarray(xy, np.float64) * self.scale + np.asarray(self.offset)

    def invert(self, xy: np.ndarray) -> np.ndarray:
        """Map (N, 2) output x, y back to source pixels; returns (N, 2) float64."""
        import numpy as np

        return (np.asarray(xy, np.float64) - np.asarray(self.offset)) / self.scale


def square_crop(box: tuple[int, int, int, int], margin: float, size: int) -> SquareCrop:
    """Centre a square on `box` (x0, y0, x1, y1 exclusive) padded by `margin` × its longer side."""
    x0, y0, x1, y1 = box
    w, h = x1 - x0, y1 - y0
    pad = int(round(margin * max(w, h)))
    side = max(w, h) + 2 * pad
    return SquareCrop(x0 - (side - w) // 2, y0 - (side - h) // 2, side, size)


def cut_square(img: np.ndarray, crop: SquareCrop, fill: int) -> np.ndarray:
    """Cut `crop`'s window out of (H, W[, C]) `img`, padding outside it with `fill`; returns (side, side[, C])."""
    import numpy as np

    h, w = img.shape[:2]
    out = np.full((crop.side, crop.side) + img.shape[2:], fill, img.dtype)
    sx0, sy0 = max(crop.x0, 0), max(crop.y0, 0)
    sx1, sy1 = min(crop.x0 + crop.side, w), min(crop.y0 + crop.side, h)
    if sx1 > sx0 and sy1 > sy0:
        out[sy0 - crop.y0 : sy1 - crop.y0, sx0 - crop.x0 : sx1 - crop.x0] = img[sy0:sy1, sx0:sx1]
    return out


def resize_color(img: np.ndarray, size: int) -> np.ndarray:
    """Resize a square (S, S, 3) uint8 image to (size, size, 3): area averaging down, bilinear up."""
    import cv2

    if img.shape[0] == size:
        return img.copy()
    interp = cv2.INTER_AREA if img.shape[0] > size else cv2.INTER_LINEAR
    return cv2.resize(img, (size, size), interpolation=interp)


def resize_mask(mask: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """Resize an (H, W) bool mask to `shape` (rows, cols) by averaging and thresholding at one half."""
    import cv2
    import numpy as np

    h, w = shape
    if mask.shape == (h, w):
        return mask.copy()
    src = mask.astype(np.uint8) * 255
    interp = cv2.INTER_AREA if mask.shape[0] > h else cv2.INTER_LINEAR
    return cv2.resize(src, (w, h), interpolation=interp) > 127


def mask_box(mask: np.ndarray) -> tuple[int, int, int, int]:
    """Return the bounding box (x0, y0, x1, y1 exclusive) of an (H, W) bool mask's foreground."""
    import numpy as np

    ys, xs = np.nonzero(mask)
    return int(xs.min()), int(ys.min()), int(xs.max()) + 1, int(ys.max()) + 1


def outline(mask: np.ndarray) -> list:
    """Return the outer and hole contours of an (H, W) bool mask as OpenCV point arrays."""
    import cv2
    import numpy as np

    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
    return list(contours)


def tint(rgb: np.ndarray, mask: np.ndarray, color: tuple[int, int, int], alpha: float = 0.5) -> np.ndarray:
    """Blend `color` into (H, W, 3) uint8 `rgb` where (H, W) bool `mask` is set; returns a copy."""
    import numpy as np

    out = rgb.copy()
    c = np.asarray(color, np.float32)
    out[mask] = np.clip(np.rint(out[mask] * (1 - alpha) + c * alpha), 0, 255).astype(np.uint8)
    return out


def draw_outline(rgb: np.ndarray, mask: np.ndarray, color: tuple[int, int, int], width: int = 1) -> np.ndarray:
    """Draw the outline of (H, W) bool `mask` onto a copy of (H, W, 3) uint8 `rgb`."""
    import cv2

    out = rgb.copy()
    cv2.drawContours(out, outline(mask), -1, color, width, lineType=cv2.LINE_8)
    return out
