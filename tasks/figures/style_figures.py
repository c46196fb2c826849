"""Paper Fig. ab1 (§4.3): stylised results with and without contour removal."""

from __future__ import annotations

from pathlib import Path

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, stack, write_figure
from tasks.figures.teaser import pick_frames


class ContourAblationParams(Params):
    """Layout of the ab1 figure."""

    height: int = Field(180, ge=32, le=1024, description="height of one panel, pixels")
    frames: int = Field(3, ge=1, le=8, description="frames taken evenly from each clip, count")
    characters: tuple[str, ...] = Field((), description="row labels, names")


@task(params=ContourAblationParams, inputs=("prepared", "without", "with_removal"),
      outputs=("ab1_contour_removal.png", "ab1_contour_removal.md"), libraries=("numpy", "opencv-contrib-python-headless"))
def fig_contour_ablation(ctx: TaskContext, params: ContourAblationParams, prepared: Path, without: Path,
                         with_removal: Path) -> None:
    """Write ab1_contour_removal.png: per character, frames of one clip without (top) and with (bottom) removal."""
    h, rows = params.height, []
    for k, (p, wo, wi) in enumerate(zip(*(members(x) for x in (prepared, without, with_removal)))):
        name = params.characters[k] if k < len(params.characters) else ""
        drawing = panel(read_rgb(p / "drawing.png"), "drawing", h)
        rows.append(row([drawing] + [panel(read_rgb(f), "w/o contour removal" if i == 0 else "", h)
                                     for i, f in enumerate(pick_frames(wo, params.frames))], name))
        rows.append(row([drawing] + [panel(read_rgb(f), "w/ contour removal" if i == 0 else "", h)
                                     for i, f in enumerate(pick_frames(wi, params.frames))], name))
    write_figure(ctx.out, "ab1_contour_removal", stack(rows, "ab1: without vs with contour removal"),
                 caption("the paper's `fig:ab1` (w/o vs w/ contour removal).",
                         "Without removal the drawing's outlines are baked into the texture: when the character turns, "
                         "the old outline sits inside the body and the stylisation paints it there. With removal the "
                         "outline is re-drawn by U_outline along the current silhouette.",
                         f"drawings {', '.join(params.characters)}; the same motion and camera both ways."))
