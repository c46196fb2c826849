"""Evaluate preparing a photo: segmentation and joints (what `spinup eval prepare` runs).

Target `synthetic`: held-out synthetic photos (tasks.synth.synth_photos, seeds never trained on) per
drawing kind; target `faint`: held-out phone photos of the "faint" kind at 2000 px. One target per real drawing bundled in examples/characters (the char textures
against their given masks and char_cfg.yaml joints, and char4's original photo against the same
mapped onto it: photo_mask.png, photo_cfg.yaml). Nothing in this issue was tuned on the real ones.

[options]
seeds = "100000:100096"   # synthetic held-out seeds A:B
chunk = 100
"""

from __future__ import annotations

from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field

from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import Seeds, parse_seeds, synth_chunks
from workflows.presets import PRESETS

CHARACTERS = Path(__file__).resolve().parents[1] / "examples" / "characters"
# name -> (drawing, mask, joints) under examples/characters/<char>/
REAL = {f"char{i}": (f"char{i}/texture.png", f"char{i}/mask.png", f"char{i}/char_cfg.yaml") for i in range(1, 5)}
REAL["char4_photo"] = ("char4/original_img.png", "char4/photo_mask.png", "char4/photo_cfg.yaml")


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    seeds: Seeds = Field("100000:100096", description="synthetic held-out seeds A:B")
    faint_seeds: Seeds = Field("400000:400016", description="held-out seeds A:B of the 'faint' kind (phone photos "
                               "of light strokes, a table beside the sheet, a cast shadow)")
    faint_resolution: int = Field(2000, ge=96, le=2048, description="long side of the faint photos, pixels")
    chunk: int = Field(100, ge=1, le=1000, description="photos per generator task, count (as keypoint_training, so the held-out photos are shared)")


def build(job: Job) -> Graph:
    """Return the graph with target `synthetic` and one target per real drawing."""
    opts = job.options_as(Options)
    g = Graph()
    data = synth_chunks(g, job, parse_seeds(opts.seeds), opts.chunk, "heldout", "synth_photos")
    g.target("synthetic", [g.add("eval_prepare", "synthetic", job.params_for("eval_prepare"), data=data)])
    faint = synth_chunks(g, job, parse_seeds(opts.faint_seeds), opts.chunk, "heldout-faint", "synth_photos",
                         kinds=["faint"], resolution=opts.faint_resolution)
    g.target("faint", [g.add("eval_prepare", "faint", job.params_for("eval_prepare"), data=faint)])
    for name, files in REAL.items():
        src = {k: Source(CHARACTERS / f, f"examples/characters/{f}") for k, f in zip(("drawing", "mask", "joints"), files)}
        g.target(name, [g.add("score_prepare", name, job.params_for("score_prepare"), **src)])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
