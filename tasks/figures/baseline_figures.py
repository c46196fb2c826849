"""Paper Fig. comparison_2d (§4.2): ours vs the 2D ARAP animation of AnimatedDrawings (Smith et al.)."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, stack, write_figure
from tasks.figures.teaser import pick_frames

if TYPE_CHECKING:
    import numpy as np


class ArapComparisonParams(Params):
    """Layout of the 2D-baseline comparison; labels name the rows and the clip."""

    height: int = Field(150, ge=32, le=1024, description="height of one panel, pixels")
    frames: int = Field(3, ge=1, le=8, description="time steps taken evenly from the clip, count")
    characters: tuple[str, ...] = Field((), description="row labels, names")
    motion: str = Field("", description="the motion shown, name")


def target_skeleton(arap: Path, frame: int) -> np.ndarray:
    """Draw the motion's joints at `frame`, projected by the front camera, as a stick figure; (S, S, 3) uint8."""
    import json

    import cv2
    import numpy as np

    from tasks.common.joints import PARENTS

    size = int(json.loads((Path(arap) / "frames.json").read_text(encoding="utf-8"))["size"])
    with np.load(Path(arap) / "arap.npz") as z:
        names, xy = [str(n) for n in z["handle_names"]], z["targets"][frame]
    img = np.full((size, size, 3), 255, np.uint8)
    at = dict(zip(names, xy))
    for n, p in PARENTS.items():
        p = "root" if p == "hip" else p  # hip sits on root and is no handle
        if n in at and p in at:
            cv2.line(img, tuple(int(v) for v in at[n]), tuple(int(v) for v in at[p]), (60, 60, 60), 4, cv2.LINE_AA)
    for n, q in at.items():
        color = (40, 80, 255) if n.startswith("right") else (255, 40, 40) if n.startswith("left") else (230, 180, 0)
        cv2.circle(img, tuple(int(v) for v in q), 7, color, -1, cv2.LINE_AA)
    return img


@task(params=ArapComparisonParams, inputs=("prepared", "arap", "front"), optional=("orbit",),
      outputs=("comparison_2d.png", "comparison_2d.md"), libraries=("numpy", "opencv-contrib-python-headless"))
def fig_arap_comparison(ctx: TaskContext, params: ArapComparisonParams, prepared: Path, arap: Path, front: Path,
                        orbit: Path | None = None) -> None:
    """Write comparison_2d.png: per character, the target motion, the 2D ARAP baseline and ours at the same times."""
    h, rows = params.height, []
    orbits = members(orbit) if orbit is not None else []
    for k, (p, a, f) in enumerate(zip(members(prepared), members(arap), members(front))):
        picked = pick_frames(a, params.frames)
        groups = [("motion (front)", [target_skeleton(a, int(x.stem)) for x in picked]),
                  ("2D ARAP", [read_rgb(x) for x in picked]),
                  ("ours, front", [read_rgb(x) for x in pick_frames(f, params.frames)])]
        if k < len(orbits):
            groups.append(("ours, orbit", [read_rgb(x) for x in pick_frames(orbits[k], params.frames)]))
        panels = [panel(read_rgb(p / "drawing.png"), "drawing", h)]
        for label, imgs in groups:
            panels += [panel(img, label if i == 0 else "", h) for i, img in enumerate(imgs)]
        rows.append(row(panels, params.characters[k] if k < len(params.characters) else ""))
    clip = f"motion {params.motion}" if params.motion else "the same motion"
    write_figure(ctx.out, "comparison_2d", stack(rows, "Ours vs 2D ARAP (AnimatedDrawings-style), same motion and time steps"),
                 caption("the paper's `fig:comparison_2d` (DrawingSpinUp vs Smith et al. [AnimatedDrawings], §4.2 "
                         "Comparison to State-of-the-Art Methods).",
                         "Per character and time step: the target motion (the retargeted 3D joints, projected by "
                         "the front camera), the 2D baseline (the drawing itself, triangulated and deformed by "
                         "as-rigid-as-possible with handles at the drawing's joints moved to those projected "
                         "joints, task arap_2d), then our stylised frames from the front and from the orbiting "
                         "camera. The 2D method only shows planar motion of the limbs: a turn or tilt of the body "
                         "or head, and every side view, is out of its reach (its orbit view is its front frame), "
                         "and when a limb crosses the body it paints the flat drawing over itself. The paper's "
                         "figure uses a front-left view for the motion and ours; here the orbit stands in for it.",
                         f"characters {', '.join(params.characters)}; {clip}, front and orbit cameras. The baseline "
                         "is rebuilt here from the paper's description of Smith et al. (AnimatedDrawings' own code "
                         "is not used): its mesh, handles and layering (parts ordered by the depth of the nearest "
                         "retargeted 3D bone) are this project's choices."))
