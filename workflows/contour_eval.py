"""Evaluate contour removal: learned FFC-ResNet vs the classical baseline (what `spinup eval contour` runs).

Synthetic characters (seeds never used in training) have ground truth: precision, recall, F1, IoU.
Real drawings (the job's characters) have none: overlays, and the stroke-coloured ink left in a band
along the silhouette after inpainting, for both methods.

[options]
seeds = "100000:100064"   # synthetic held-out seeds A:B
chunk = 50
weights = "..."           # default: the shipped weights
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from spinup.errors import JobError
from spinup.graph import Graph, Source
from spinup.job import Job
from workflows.contour_training import HeldoutOptions, parse_seeds, synth_chunks
from workflows.drawing_spinup import SHIPPED_WEIGHTS
from tasks import STAGES as TASKS  # noqa: F401  (handed to the engine: task name -> module)
from workflows.presets import PRESETS  # noqa: F401  (the presets a job may pick)


class Options(HeldoutOptions):
    weights: Path | None = Field(None, description="FFC weights file (default: the shipped one)")


def build(job: Job) -> Graph:
    """Return the evaluation graph: target `synthetic`, and one target per character."""
    opts = job.options_as(Options)
    weights = job.resolve(opts.weights) if opts.weights else SHIPPED_WEIGHTS
    if not weights.is_file():
        raise JobError(f"{job.path}: key 'options.weights': weights file not found: {weights}")
    w = Source(weights, "options.weights")
    g = Graph()
    chunks = synth_chunks(g, job, parse_seeds(opts.seeds), opts.chunk, "heldout")
    g.target("synthetic", [g.add("eval_contour", "synthetic", job.params_for("eval_contour"), data=chunks, weights=w)])
    for i, ch in enumerate(job.characters):
        where = f"characters[{i}]"
        prep = g.add("prepare", ch.name, job.params_for("prepare", ch.params),
                     drawing=Source(ch.drawing, f"{where}.drawing"),
                     mask=Source(ch.mask, f"{where}.mask") if ch.mask else None,
                     joints=Source(ch.joints, f"{where}.joints") if ch.joints else None)
        cb = g.add("contour_mask_baseline", f"{ch.name}/baseline", job.params_for("contour_mask_baseline"), prepared=prep)
        cf = g.add("contour_mask", f"{ch.name}/ffc", job.params_for("contour_mask"), prepared=prep, weights=w)
        ib = g.add("inpaint", f"{ch.name}/baseline", job.params_for("inpaint"), prepared=prep, contour=cb)
        inf = g.add("inpaint", f"{ch.name}/ffc", job.params_for("inpaint"), prepared=prep, contour=cf)
        score = g.add("score_contour_removal", ch.name, job.params_for("score_contour_removal"), prepared=prep,
                      baseline=ib, learned=inf)
        g.target(ch.name, [score])
    return g
