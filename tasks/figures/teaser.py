"""Paper Fig. 1 (teaser): each drawing beside stylised frames of several motions and views."""

from __future__ import annotations

from pathlib import Path

from spinup.task import Field, Params, TaskContext, task
from tasks.figures.captions import caption
from tasks.figures.compose import members, panel, read_rgb, row, spread, stack, write_figure


class TeaserParams(Params):
    """Layout of the teaser; labels name the rows and each character's clips in input order."""

    height: int = Field(160, ge=32, le=1024, description="height of one panel, pixels")
    frames: int = Field(3, ge=1, le=12, description="frames taken evenly from each clip, count")
    characters: tuple[str, ...] = Field((), description="row labels: the characters, names")
    clips: tuple[str, ...] = Field((), description="labels of each character's clips (motion/camera), names")


def pick_frames(encode: Path, n: int) -> list[Path]:
    """Return `n` evenly spaced frame PNGs of an encode output (png/0000.png, ...)."""
    frames = sorted((Path(encode) / "png").glob("*.png"))
    return [frames[i] for i in spread(len(frames), n)] if frames else []


@task(params=TeaserParams, inputs=("prepared", "clips"), outputs=("teaser.png", "teaser.md"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def fig_teaser(ctx: TaskContext, params: TeaserParams, prepared: Path, clips: Path) -> None:
    """Write teaser.png: per character, the drawing then `frames` frames of each of its clips."""
    preps, encs = members(prepared), members(clips)
    per = max(1, len(encs) // max(1, len(preps)))
    rows = []
    for i, prep in enumerate(preps):
        panels = [panel(read_rgb(prep / "drawing.png"), "drawing", params.height)]
        for j, enc in enumerate(encs[i * per:(i + 1) * per]):
            name = params.clips[j] if j < len(params.clips) else f"clip {j}"
            for k, f in enumerate(pick_frames(enc, params.frames)):
                panels.append(panel(read_rgb(f), name if k == 0 else "", params.height))
        rows.append(row(panels, params.characters[i] if i < len(params.characters) else ""))
    write_figure(ctx.out, "teaser", stack(rows, "Teaser: one drawing -> a 3D character in its own style, any motion, any view"),
                 caption("the paper's `fig:teaser` (drawings and target motions -> 3D character animations).",
                         "Each row: the drawing, then frames of its stylised animation (U_texture then U_outline on "
                         "the flat render) for each motion and camera, frames evenly spaced over each clip.",
                         f"characters {', '.join(params.characters)}; clips {', '.join(params.clips)}."))
