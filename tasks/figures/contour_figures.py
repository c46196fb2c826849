"""Paper Figs. on lines (§3.1): kinds of lines on a drawing, and contour removal learned vs classical."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, stack, write_figure

if TYPE_CHECKING:
    import numpy as np

RED, BLUE = (220, 30, 30), (30, 90, 230)


class LinesParams(Params):
    """Layout and the ink threshold of the line figures."""

    height: int = Field(200, ge=32, le=1024, description="height of one panel, pixels")
    ink: int = Field(110, ge=1, le=254, description="pixels whose darkest channel is below this are ink, 8-bit level")
    characters: tuple[str, ...] = Field((), description="row labels of the real drawings, names")


def paint(rgb: np.ndarray, where: np.ndarray, color: tuple[int, int, int]) -> np.ndarray:
    """Fade (H, W, 3) `rgb` to a light ghost and paint the (H, W) bool `where` in `color`."""
    import numpy as np

    out = (255 - (255 - rgb.astype(np.float32)) * 0.25).astype(np.uint8)
    out[where] = color
    return out


def line_kinds(rgb: np.ndarray, mask: np.ndarray, contour: np.ndarray, ink: int) -> tuple[np.ndarray, np.ndarray]:
    """Split a drawing's ink into contour lines and interior strokes; two (H, W, 3) uint8 panels."""
    inked = (rgb.min(axis=2) < ink) & mask
    return paint(rgb, contour & mask, RED), paint(rgb, inked & ~contour, BLUE)


def _gray(path: Path) -> np.ndarray:
    from tasks.common.raster import read_gray

    return read_gray(path, path.name) > 127


@task(params=LinesParams, inputs=("synth", "prepared", "contour"), outputs=("line_kinds.png", "line_kinds.md"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def fig_line_kinds(ctx: TaskContext, params: LinesParams, synth: Path, prepared: Path, contour: Path) -> None:
    """Write line_kinds.png: synthetic drawings with their true line labels, real ones with the detected split."""
    from tasks.common.raster import read_prepared
    from tasks.synth.samples import read_sample, synth_samples

    h, rows = params.height, []
    for sample in synth_samples(synth)[:2]:
        rgb, mask, truth = read_sample(sample)
        c, i = line_kinds(rgb, mask, truth, params.ink)
        rows.append(row([panel(rgb, "drawing", h), panel(c, "contour lines (label)", h),
                         panel(i, "interior strokes (label)", h)], f"synth {sample.name}"))
    for k, (prep, cont) in enumerate(zip(members(prepared), members(contour))):
        rgb, mask = read_prepared(prep)
        c, i = line_kinds(rgb, mask, _gray(cont / "contour_mask.png"), params.ink)
        name = params.characters[k] if k < len(params.characters) else ""
        rows.append(row([panel(rgb, "drawing", h), panel(c, "contour lines (detected)", h),
                         panel(i, "kept as texture", h)], name))
    write_figure(ctx.out, "line_kinds", stack(rows, "Kinds of lines: view-dependent contours (red) vs interior strokes (blue)"),
                 caption("the paper's `fig:lines` (a drawing with diverse types of strokes, §3.1).",
                         "Silhouette and occlusion contours (red) depend on the view and are removed before 3D; "
                         "interior strokes (blue: eyes, mouths, seams) are texture and must stay. Top rows: synthetic "
                         "bipeds with exact labels; lower rows: real drawings split by the learned detector.",
                         f"synth_bipeds seeds; real drawings {', '.join(params.characters)}."))


class ContourRemovalParams(Params):
    """Layout of the contour-removal figure."""

    height: int = Field(200, ge=32, le=1024, description="height of one panel, pixels")
    characters: tuple[str, ...] = Field((), description="row labels, names")


@task(params=ContourRemovalParams, inputs=("prepared", "learned", "learned_inpainted", "classical", "classical_inpainted"),
      outputs=("contour_removal.png", "contour_removal.md"), libraries=("numpy", "opencv-contrib-python-headless"))
def fig_contour_removal(ctx: TaskContext, params: ContourRemovalParams, prepared: Path, learned: Path,
                        learned_inpainted: Path, classical: Path, classical_inpainted: Path) -> None:
    """Write contour_removal.png: drawing | learned M_c | inpainted | classical M_c | inpainted, per drawing."""
    from tasks.common.raster import read_prepared

    h, rows = params.height, []
    for k, (p, lc, li, cc, ci) in enumerate(zip(*(members(x) for x in (prepared, learned, learned_inpainted,
                                                                       classical, classical_inpainted)))):
        rgb, mask = read_prepared(p)
        rows.append(row([panel(rgb, "drawing I", h),
                         panel(paint(rgb, _gray(lc / "contour_mask.png") & mask, RED), "learned M_c", h),
                         panel(read_rgb(li / "inpainted.png"), "learned: inpainted", h),
                         panel(paint(rgb, _gray(cc / "contour_mask.png") & mask, RED), "classical M_c", h),
                         panel(read_rgb(ci / "inpainted.png"), "classical: inpainted", h)],
                        params.characters[k] if k < len(params.characters) else ""))
    write_figure(ctx.out, "contour_removal", stack(rows, "Contour removal: FFC-ResNet detector vs classical baseline"),
                 caption("the paper's `fig:contour_removal` (the process of contour removal, §3.1).",
                         "Detected contour mask M_c (red) and the Telea-inpainted result I_inpaint, for the learned "
                         "FFC-ResNet detector (trained here on synthetic bipeds) and for the classical dark-band "
                         "detector.", f"drawings {', '.join(params.characters)}."))
