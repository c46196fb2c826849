"""Remove the contour lines of a drawing by fast-marching inpainting (paper §3.1).

M_inpaint = M_c ∪ (1 − M); I' = FastMarching(I, M_inpaint) (Telea 2004); I_inpaint = I'·M + I·(1 − M).
Inpainting the background together with the contour makes the contour's pixels fill from the
character's interior only, never from the paper around it.

Stick parts (issue 12): where a part of the mask is no wider than `stick` stroke widths (stick arms
and legs, antennae), the stroke *is* the part. Inpainting it from the paper would make the limb
vanish, so its pixels are left out of M_inpaint and keep their ink as the part's colour.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import draw_outline, read_gray, read_prepared, tint, write_png

if TYPE_CHECKING:
    import numpy as np

REFERENCE_SIDE = 512  # pixel lengths below are given at this image side and scaled with it


class InpaintParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    dilate: float = Field(0.0, ge=0, le=50, description="growth of M_c that covers the strokes' soft edges (0: the "
                          "detector's footprint already does, measured in docs/contour-removal.md), pixels")
    radius: float = Field(5.0, gt=0, le=50, description="Telea neighbourhood radius, pixels")
    stick: float = Field(2.0, ge=0, le=10, description="parts of the mask no wider than this many stroke widths "
                         "keep their ink instead of being inpainted (0 = off), ratio")


def stroke_width(contour: np.ndarray) -> float:
    """Typical width of the (H, W) bool contour strokes, pixels: footprint area over centre-line length."""
    import cv2
    import numpy as np

    if not contour.any():
        return 0.0
    centre = cv2.ximgproc.thinning(contour.astype(np.uint8) * 255) > 0
    return float(contour.sum() / max(int(centre.sum()), 1))


def stick_parts(mask: np.ndarray, contour: np.ndarray, stick: float, grow: float = 2.0) -> np.ndarray:
    """(H, W) bool pixels of `mask` in parts that are strokes and nothing else (stick limbs, antennae).

    The part's interior is what is left of the mask without the contour strokes (grown by `grow`
    pixels, the inpainting's dilation, to drop their soft edges), kept only where a
    disc one stroke width across fits (an opening: the paper slivers a mask leaves beside a stick
    arm are no interior). Mask pixels farther than `stick` stroke widths from any interior belong to
    a part no wider than about `stick` strokes: the stroke is the part."""
    import cv2
    import numpy as np

    w = stroke_width(contour)
    if w <= 0 or stick <= 0:
        return np.zeros_like(mask)
    r = max(int(np.ceil(w / 2)), 1)
    g = max(int(round(grow)), 0)
    ring = cv2.dilate(contour.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * g + 1,) * 2)) > 0
    disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    core = cv2.morphologyEx((mask & ~ring).astype(np.uint8), cv2.MORPH_OPEN, disc) > 0
    if not core.any():
        return mask.copy()
    far = cv2.distanceTransform((~core).astype(np.uint8), cv2.DIST_L2, 5)
    return mask & (far > stick * w)


def inpaint_mask(mask: np.ndarray, contour: np.ndarray, dilate: float, keep: np.ndarray | None = None) -> np.ndarray:
    """M_inpaint: (H, W) bool `contour` grown by `dilate` pixels, less the `keep` pixels (stick parts),
    united with the background of `mask`."""
    import cv2

    r = int(round(dilate))
    grown = contour
    if r > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        grown = cv2.dilate(contour.astype("uint8"), disc) > 0
    if keep is not None:
        grown = grown & ~keep
    return grown | ~mask


def remove_contours(
    rgb: np.ndarray, mask: np.ndarray, contour: np.ndarray, dilate: float = 0.0, radius: float = 5.0,
    stick: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Inpaint the (H, W) bool `contour` of an (H, W, 3) uint8 drawing with (H, W) bool `mask`; parts
    no wider than `stick` stroke widths keep their ink (0 = none do).

    Returns I_inpaint, (H, W, 3) uint8, and M_inpaint, (H, W) bool."""
    import cv2
    import numpy as np

    keep = stick_parts(mask, contour, stick, dilate) if stick > 0 else None
    m_in = inpaint_mask(mask, contour, dilate, keep)
    if m_in.all():  # nothing known to fill from: keep the drawing
        return rgb.copy(), m_in
    filled = cv2.inpaint(np.ascontiguousarray(rgb), m_in.astype(np.uint8) * 255, float(radius), cv2.INPAINT_TELEA)
    return np.where(mask[:, :, None], filled, rgb), m_in


def inpaint_overlay(rgb: np.ndarray, result: np.ndarray, mask: np.ndarray, m_in: np.ndarray) -> np.ndarray:
    """Put before (inpainted region tinted) and after side by side; (H, 2W, 3) uint8."""
    import numpy as np

    before = draw_outline(tint(rgb, m_in & mask, (255, 0, 255), 0.5), mask, (0, 160, 255), 1)
    return np.concatenate([before, result], axis=1)


def read_contour(path: Path, size: tuple[int, int]) -> np.ndarray:
    """Read a contour mask (0/255, may be empty: a drawing without outlines) of (W, H) `size`; (H, W) bool."""
    gray = read_gray(path, "contour/contour_mask.png")
    if gray.shape != (size[1], size[0]):
        h, w = gray.shape
        raise InputError(
            f"contour/contour_mask.png: mask is {w}x{h} but the drawing is {size[0]}x{size[1]}; expected the same size"
        )
    return gray > 127


@task(
    params=InpaintParams, inputs=("prepared",), optional=("contour",),
    outputs=("inpainted.png", "inpaint_mask.png", "overlay.png"),
    libraries=("numpy", "opencv-contrib-python-headless"),
)
def inpaint(ctx: TaskContext, params: InpaintParams, prepared: Path, contour: Path | None = None) -> None:
    """Write the contour-free drawing I_inpaint, its mask M_inpaint (0/255) and an overlay into ctx.out.

    Without `contour` no line is removed: the drawing goes on with its outlines (the paper's ab1)."""
    import numpy as np

    rgb, mask = read_prepared(prepared)
    h, w = mask.shape
    mc = read_contour(Path(contour) / "contour_mask.png", (w, h)) if contour is not None else np.zeros_like(mask)
    k = max(h, w) / REFERENCE_SIDE
    result, m_in = remove_contours(rgb, mask, mc, params.dilate * k, params.radius * k, params.stick)
    write_png(ctx.out / "inpainted.png", result)
    write_png(ctx.out / "inpaint_mask.png", m_in)
    write_png(ctx.out / "overlay.png", inpaint_overlay(rgb, result, mask, m_in))
