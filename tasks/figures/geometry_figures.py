"""Paper Figs. on geometry (§3.2): thinning handles and mesh stages, and the cut/thin ablation (ab2)."""

from __future__ import annotations

from pathlib import Path

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, side_view, stack, write_figure


class MeshStagesParams(Params):
    """Layout of the mesh-stages figure."""

    height: int = Field(180, ge=32, le=1024, description="height of one panel, pixels")
    characters: tuple[str, ...] = Field((), description="row labels, names")


@task(params=MeshStagesParams, inputs=("thin", "coarse", "cut", "colorize"),
      outputs=("mesh_stages.png", "mesh_stages.md"), libraries=("numpy", "opencv-contrib-python-headless"))
def fig_mesh_stages(ctx: TaskContext, params: MeshStagesParams, thin: Path, coarse: Path, cut: Path,
                    colorize: Path) -> None:
    """Write mesh_stages.png: thinning handles, then coarse, cut, thinned (front | side) and coloured meshes."""
    h, rows = params.height, []
    for k, (t, co, cu, cl) in enumerate(zip(*(members(x) for x in (thin, coarse, cut, colorize)))):
        rows.append(row([panel(read_rgb(t / "handles.png"), "handles M_fix / S_mov", h),
                         panel(read_rgb(co / "preview.png"), "coarse (front | side)", h),
                         panel(read_rgb(cu / "preview.png"), "cut", h),
                         panel(read_rgb(t / "preview.png"), "cut + thinned", h),
                         panel(side_view(read_rgb(cl / "turntable.png"), (0, 1, 2)), "coloured", h)],
                        params.characters[k] if k < len(params.characters) else ""))
    write_figure(ctx.out, "mesh_stages", stack(rows, "Geometry: thinning handles and the mesh after each stage"),
                 caption("the paper's `fig:thin` (handling vertex locations) and `fig:mesh_processing` "
                         "(results of different processing stages, §3.2).",
                         "Handles of the skeleton-based thinning (fixed parts M_fix, moving skeleton S_mov), then the "
                         "coarse shape, after front-view cutting, after thinning, and with vertex colours.",
                         f"drawings {', '.join(params.characters)}."))


class GeometryAblationParams(Params):
    """Layout of the ab2 figure: rows of three colorize outputs (no-cut-no-thin, only-cut, cut-and-thin)."""

    height: int = Field(160, ge=32, le=1024, description="height of one panel, pixels")
    rows: tuple[str, ...] = Field((), description="row labels (character and coarse shape), names")


@task(params=GeometryAblationParams, inputs=("variants",), outputs=("ab2_cut_thin.png", "ab2_cut_thin.md"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def fig_geometry_ablation(ctx: TaskContext, params: GeometryAblationParams, variants: Path) -> None:
    """Write ab2_cut_thin.png: front and side of each row's three variants."""
    h, rows = params.height, []
    found = members(variants)
    for k in range(len(found) // 3):
        panels = [panel(side_view(read_rgb(found[3 * k + j] / "turntable.png"), (0, 2)), name, h)
                  for j, name in enumerate(("no-cut-no-thin", "only-cut", "cut-and-thin"))]
        rows.append(row(panels, params.rows[k] if k < len(params.rows) else ""))
    write_figure(ctx.out, "ab2_cut_thin", stack(rows, "ab2: no-cut-no-thin / only-cut / cut-and-thin (front | side)"),
                 caption("the paper's `fig:ab2` (no-cut-no-thin, only-cut, cut-and-thin).",
                         "Each row: one character and one coarse shape, coloured, from the front and the side. On the "
                         "default inflated shape the three look nearly alike (inflation already matches the "
                         "silhouette and gives tubes of thickness 2D); on a deliberately wrong coarse shape "
                         "(blurred, grown and too deep, standing in for a multi-view reconstruction's errors) "
                         "cutting restores the silhouette and thinning the limbs' thickness.",
                         f"rows {', '.join(params.rows)}."))
