"""Score contour removal on a real drawing, where no ground truth exists (paper §3.1 evaluation).

Outline strokes sit in a band along the silhouette. The score is the fraction of that band's
pixels that still have the stroke's colour after inpainting: the drawing itself scores high, a
method that removed its outline scores near the fraction of stroke-coloured texture in the band.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import draw_outline, read_gray, read_prepared, read_rgba, write_png

if TYPE_CHECKING:
    import numpy as np

REFERENCE_SIDE = 512


class ScoreContourRemovalParams(Params):
    """Lengths are pixels of a 512-pixel image, scaled with the prepared image's side."""

    band: float = Field(8.0, gt=0, le=100, description="width of the silhouette band scored, pixels")
    stroke_quantile: float = Field(
        0.25, gt=0, lt=1, description="the darkest fraction of the band taken as the stroke's colour, fraction")
    tolerance: float = Field(20.0, gt=0, le=100, description="CIELAB distance still counted as stroke colour, ΔE")


def silhouette_band(mask: np.ndarray, width: float) -> np.ndarray:
    """Return the (H, W) bool pixels of `mask` within `width` pixels of its boundary."""
    import cv2
    import numpy as np

    depth = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    return mask & (depth <= width)


def stroke_ink(drawing: np.ndarray, images: dict[str, np.ndarray], mask: np.ndarray, width: float,
               quantile: float, tolerance: float) -> dict[str, float]:
    """Return, per (H, W, 3) uint8 image, the fraction of band pixels within `tolerance` ΔE of the stroke colour."""
    import cv2
    import numpy as np

    band = silhouette_band(mask, width)
    if not band.any():
        return {k: 0.0 for k in images}
    lab0 = cv2.cvtColor(drawing, cv2.COLOR_RGB2LAB).astype(np.float32)[band]
    dark = lab0[:, 0] <= np.quantile(lab0[:, 0], quantile)
    stroke = np.median(lab0[dark], axis=0)
    out = {}
    for name, img in images.items():
        lab = cv2.cvtColor(img, cv2.COLOR_RGB2LAB).astype(np.float32)[band]
        out[name] = float((np.linalg.norm(lab - stroke, axis=1) <= tolerance).mean())
    return out


def _panel(rgb: np.ndarray, mask: np.ndarray, m_c: np.ndarray, result: np.ndarray) -> np.ndarray:
    import numpy as np

    shown = rgb.copy()
    shown[m_c] = (255, 0, 255)
    return np.concatenate([draw_outline(shown, mask, (0, 160, 255), 1), result], axis=1)


@task(
    params=ScoreContourRemovalParams,
    inputs=("prepared", "baseline", "learned"),
    outputs=("score.json", "overlay.png"),
    libraries=("numpy", "opencv-contrib-python-headless"),
)
def score_contour_removal(ctx: TaskContext, params: ScoreContourRemovalParams, prepared: Path, baseline: Path,
                          learned: Path) -> None:
    """Write both methods' ink scores and an overlay: drawing | baseline M_c, result | learned M_c, result."""
    import numpy as np

    rgb, mask = read_prepared(prepared)
    scale = mask.shape[0] / REFERENCE_SIDE
    results, masks = {}, {}
    for name, d in (("baseline", baseline), ("ffc", learned)):
        results[name] = read_rgba(d / "inpainted.png", f"{name}/inpainted.png")[0]
        masks[name] = (read_gray(d / "inpaint_mask.png", f"{name}/inpaint_mask.png") > 127) & mask
    ink = stroke_ink(rgb, {"drawing": rgb, **results}, mask, params.band * scale, params.stroke_quantile,
                     params.tolerance)
    band = silhouette_band(mask, params.band * scale)
    doc = {"ink": ink, "contour_fraction": {k: float(m.sum() / max(mask.sum(), 1)) for k, m in masks.items()},
           "band_pixels": int(band.sum())}
    (ctx.out / "score.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    panels = [rgb] + [_panel(rgb, mask, masks[k], results[k]) for k in ("baseline", "ffc")]
    write_png(ctx.out / "overlay.png", np.concatenate(panels, axis=1))
