"""Evaluate contour removal: learned FFC-ResNet vs the classical baseline (what `spinup eval contour` runs).

Synthetic characters (seeds never used in training) have ground truth: precision, recall, F1, IoU.
Real drawings (the job's characters): overlays, and the stroke-coloured ink left in a band
along the silhouette after inpainting, for both methods. With `real`, characters that have hand
labels (tests/fixtures/contour_labels/<name>.png, issue 12) are also scored against them:
precision / recall / F1 of M_c and the share of face ink kept (target `<name>/real`).

[options]
seeds = "100000:100064"   # synthetic held-out seeds A:B
chunk = 50
pen = 0.0                 # optional: held-out characters without interior pen linework (pre-issue-12 data)
weights = "..."           # default: the shipped weights
real = true               # also score the hand-labelled real drawings
labels = "..."            # default: tests/fixtures/contour_labels
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field

from spinup.errors import JobError
from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import HeldoutOptions, parse_seeds, synth_chunks
from workflows.drawing_spinup import SHIPPED_WEIGHTS
from workflows.presets import PRESETS

LABELS = Path(__file__).resolve().parents[1] / "tests" / "fixtures" / "contour_labels"


class Options(HeldoutOptions):
    weights: Path | None = Field(None, description="FFC weights file (default: the shipped one)")
    real: bool = Field(False, description="also score the characters that have hand labels, flag")
    labels: Path | None = Field(None, description="folder of hand labels <name>.png, <name>_ink.png, "
                                "<name>_face.png (default: tests/fixtures/contour_labels)")


def build(job: Job) -> Graph:
    """Return the evaluation graph: target `synthetic`, and one target per character."""
    opts = job.options_as(Options)
    weights = job.resolve(opts.weights) if opts.weights else SHIPPED_WEIGHTS
    if not weights.is_file():
        raise JobError(f"{job.path}: key 'options.weights': weights file not found: {weights}")
    w = Source(weights, "options.weights")
    g = Graph()
    fixed = {} if opts.pen is None else {"pen": opts.pen}
    chunks = synth_chunks(g, job, parse_seeds(opts.seeds), opts.chunk, "heldout", **fixed)
    labels = job.resolve(opts.labels) if opts.labels else LABELS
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
        if opts.real and (labels / f"{ch.name}.png").is_file():
            files = {k: Source(labels / f"{ch.name}{suffix}.png", f"options.labels ({ch.name}{suffix}.png)")
                     for k, suffix in (("label", ""), ("ink", "_ink"), ("face", "_face"))}
            real = g.add("score_contour_real", f"{ch.name}/real", job.params_for("score_contour_real"),
                         prepared=prep, contour=cf, inpainted=inf, **files)
            g.target(f"{ch.name}/real", [real])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
