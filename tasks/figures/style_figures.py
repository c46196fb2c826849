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


class FailureParams(Params):
    """Layout of the failure-case figure."""

    height: int = Field(180, ge=32, le=1024, description="height of one panel, pixels")
    frames: int = Field(3, ge=1, le=8, description="frames taken evenly from each clip, count")
    characters: tuple[str, ...] = Field((), description="row labels, names")
    low: float = Field(0.007, gt=0, description="the too-low sobel_threshold shown, fraction of the side per pixel")


def _edges(render: Path, encode: Path, n: int) -> list[Path]:
    """Return the edge maps G_edge of the frames `pick_frames` takes from `encode`."""
    return [Path(render) / f"{int(f.stem):04d}_edge.png" for f in pick_frames(encode, n)]


@task(params=FailureParams, inputs=("normal_render", "normal", "low_render", "low"),
      outputs=("failure_edge_threshold.png", "failure_edge_threshold.md"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def fig_failure(ctx: TaskContext, params: FailureParams, normal_render: Path, normal: Path, low_render: Path,
                low: Path) -> None:
    """Write failure_edge_threshold.png: G_edge and stylised frames at the default and a too-low edge threshold."""
    h, rows = params.height, []
    for k, (nr, n, lr, lo) in enumerate(zip(*(members(x) for x in (normal_render, normal, low_render, low)))):
        name = params.characters[k] if k < len(params.characters) else ""
        for label, r, e in (("default", nr, n), (f"{params.low:g}", lr, lo)):
            edges = [panel(255 - read_rgb(f), f"edges: {label}" if i == 0 else "", h)
                     for i, f in enumerate(_edges(r, e, params.frames))]
            frames = [panel(read_rgb(f), "stylised" if i == 0 else "", h) for i, f in enumerate(pick_frames(e, params.frames))]
            rows.append(row(edges + frames, name))
    write_figure(ctx.out, "failure_edge_threshold", stack(rows, "Failure case: too low an edge threshold"),
                 caption("the paper's `fig:failure` (failure cases; the edge-threshold artefacts it lists as a limitation).",
                         "The edge map G_edge tells U_outline where to draw outlines. The nets are trained at the "
                         "default threshold; rendering the clip with a threshold three times lower marks the small "
                         "bumps and creases of the surface as edges too, and U_outline draws strokes across the body.",
                         f"drawings {', '.join(params.characters)}; the same clip at both thresholds."))
