"""Remove the contour lines of a drawing by fast-marching inpainting (paper §3.1).

M_inpaint = M_c ∪ (1 − M); I' = FastMarching(I, M_inpaint) (Telea 2004); I_inpaint = I'·M + I·(1 − M).
Inpainting the background together with the contour makes the contour's pixels fill from the
character's interior only, never from the paper around it.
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

    dilate: float = Field(2.0, ge=0, le=50, description="growth of M_c that covers the strokes' soft edges, pixels")
    radius: float = Field(5.0, gt=0, le=50, description="Telea neighbourhood radius, pixels")


def inpaint_mask(mask: np.ndarray, contour: np.ndarray, dilate: float) -> np.ndarray:
    """M_inpaint: (H, W) bool `contour` grown by `dilate` pixels, united with the background of `mask`."""
    import cv2
    import numpy as np

    r = int(round(dilate))
    grown = contour
    if r > 0:
        disc = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
        grown = cv2.dilate(contour.astype(np.uint8), disc) > 0
    return grown | ~mask


def remove_contours(
    rgb: np.ndarray, mask: np.ndarray, contour: np.ndarray, dilate: float = 2.0, radius: float = 5.0
) -> tuple[np.ndarray, np.ndarray]:
    """Inpaint the (H, W) bool `contour` of an (H, W, 3) uint8 drawing with (H, W) bool `mask`.

    Returns I_inpaint, (H, W, 3) uint8, and M_inpaint, (H, W) bool."""
    import cv2
    import numpy as np

    m_in = inpaint_mask(mask, contour, dilate)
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
    result, m_in = remove_contours(rgb, mask, mc, params.dilate * k, params.radius * k)
    write_png(ctx.out / "inpainted.png", result)
    write_png(ctx.out / "inpaint_mask.png", m_in)
    write_png(ctx.out / "overlay.png", inpaint_overlay(rgb, result, mask, m_in))
