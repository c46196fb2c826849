"""Classical contour-line mask: dark strokes along the silhouette (ablation baseline for paper §3.1).

The paper predicts the contour mask M_c with a learned network because hand-made rules like this
one fail on amateur drawings: strokes of the character's own colour, interior lines that touch the
outline, shading. Kept as the fallback and the baseline the learned model must beat.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import draw_outline, read_prepared, tint, write_png

if TYPE_CHECKING:
    import numpy as np

REFERENCE_SIDE = 512  # pixel lengths below are given at this image side and scaled with it


class ContourMaskBaselineParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    band: float = Field(20.0, gt=0, le=200, description="depth inside the silhouette searched for strokes, pixels")
    edge: float = Field(6.0, ge=0, le=100, description="how close to the silhouette a stroke must come, pixels")
    darkness: float = Field(
        40.0, gt=0, le=255, description="how much darker than the interior's median grey a stroke is, 8-bit levels"
    )
    min_area: float = Field(20.0, ge=0, description="smaller dark specks are noise, not strokes, square pixels")


def interior_grey(gray: np.ndarray, depth: np.ndarray, mask: np.ndarray, band: float) -> float:
    """Median grey level of the mask deeper than `band` pixels (of the whole mask if it is thinner)."""
    import numpy as np

    deep = mask & (depth > band)
    return float(np.median(gray[deep if deep.any() else mask]))


def contour_mask(
    rgb: np.ndarray, mask: np.ndarray, band: float = 20.0, edge: float = 6.0, darkness: float = 40.0,
    min_area: float = 20.0,
) -> np.ndarray:
    """Mark dark strokes along the silhouette of an (H, W, 3) uint8 drawing and (H, W) bool mask; (H, W) bool.

    A pixel is contour when it lies within `band` pixels inside the silhouette, is `darkness`
    levels darker than the interior's median grey, and belongs to a dark stroke (8-connected, at
    least `min_area` pixels) that comes within `edge` pixels of the silhouette. The thin rim
    between such a stroke and the silhouette (paper colour left by a dilated mask) is added too,
    so that inpainting does not pull the paper's colour into the character.
    """
    import cv2
    import numpy as np

    depth = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    gray = cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY).astype(np.float32)
    ref = interior_grey(gray, depth, mask, band)
    dark = mask & (depth <= band) & (gray <= ref - darkness)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(dark.astype(np.uint8), connectivity=8)
    near = np.zeros(n, bool)
    near[np.unique(lab[dark & (depth <= edge)])] = True
    near &= stats[:, cv2.CC_STAT_AREA] >= min_area
    near[0] = False
    strokes = near[lab]
    reach = max(1, int(np.ceil(edge)))
    grown = cv2.dilate(strokes.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * reach + 1,) * 2)) > 0
    rim = mask & (depth <= edge) & grown
    return strokes | rim


def contour_overlay(rgb: np.ndarray, mask: np.ndarray, contour: np.ndarray) -> np.ndarray:
    """Show (H, W) bool `contour` tinted red and the mask outlined on the (H, W, 3) drawing."""
    return draw_outline(tint(rgb, contour, (255, 0, 0), 0.65), mask, (0, 160, 255), 1)


@task(
    params=ContourMaskBaselineParams,
    inputs=("prepared",),
    outputs=("contour_mask.png", "overlay.png"),
    libraries=("numpy", "opencv-contrib-python-headless"),
)
def contour_mask_baseline(ctx: TaskContext, params: ContourMaskBaselineParams, prepared: Path) -> None:
    """Write the classical contour mask M_c (0/255) of a prepared drawing and an overlay into ctx.out."""
    rgb, mask = read_prepared(prepared)
    k = max(mask.shape) / REFERENCE_SIDE
    mc = contour_mask(rgb, mask, params.band * k, params.edge * k, params.darkness, params.min_area * k * k)
    write_png(ctx.out / "contour_mask.png", mc)
    write_png(ctx.out / "overlay.png", contour_overlay(rgb, mask, mc))
