"""Train the segmentation U-Net (issue 11) on synthetic photos of drawings: data -> train -> evaluate.

Targets: `data` (training photos, generated in cached synth_photos chunks: the same chunks as
workflows/keypoint_training, so both trainings share them from the store), `heldout` (photos whose
seeds training never sees), `real` (the real drawings with their given masks: evaluation only,
never training), `train` (the network's weights), `eval` (held-out per-kind and real-drawing
scores of the network beside the classical segmentation). Ship the result with `make weights-segment`.

[options]
train_seeds = "0:2000"           # seeds A:B (B excluded) used for training
heldout_seeds = "100000:100096"  # seeds for evaluation only
chunk = 100                      # photos per cached generator task
real = [{name = "char1", photo = "../examples/characters/char1/texture.png",
         mask = "../examples/characters/char1/mask.png"}, ...]  # relative to the job file; evaluation only
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import Seeds, parse_seeds, split_seeds, synth_chunks
from workflows.presets import PRESETS


class RealCase(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = Field(..., min_length=1, description="label of the drawing")
    photo: str = Field(..., description="the drawing or photo, relative to the job file")
    mask: str = Field(..., description="its given mask (0/255, the photo's size), relative to the job file")


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    train_seeds: Seeds = Field("0:2000", description="training seeds A:B")
    heldout_seeds: Seeds = Field("100000:100096", description="held-out seeds A:B, disjoint from training")
    faint_seeds: Seeds | None = Field(None, description="more training seeds A:B drawn as the 'faint' kind only "
                                      "(light strokes, a table beside the sheet, a cast shadow); None: none")
    chunk: int = Field(100, ge=1, le=1000, description="photos per generator task, count")
    real: list[RealCase] = Field([], description="real drawings with given masks; evaluation only")


def build(job: Job) -> Graph:
    """Return the training graph with targets data, heldout, real, train and eval."""
    from spinup.errors import JobError

    opts = job.options_as(Options)
    train, held = split_seeds(job, opts.train_seeds, opts.heldout_seeds)
    g = Graph()
    data = synth_chunks(g, job, train, opts.chunk, "data", "synth_photos")
    if opts.faint_seeds:
        data += synth_chunks(g, job, parse_seeds(opts.faint_seeds), opts.chunk, "data-faint", "synth_photos",
                             kinds=["faint"])
    heldout = synth_chunks(g, job, held, opts.chunk, "heldout", "synth_photos")
    real = []
    for k, case in enumerate(opts.real):
        files = {"photo": job.resolve(case.photo), "mask": job.resolve(case.mask)}
        missing = [str(p) for p in files.values() if not p.is_file()]
        if missing:
            raise JobError(f"{job.path}: key 'options.real[{k}]': missing {', '.join(missing)}; "
                           "expected a photo and its mask")
        real.append(g.add("segment_case", f"real/{case.name}",
                          job.params_for("segment_case", {"segment_case": {"name": case.name}}),
                          **{n: Source(p, f"options.real[{k}].{n}") for n, p in files.items()}))
    model = g.add("train_segment", "train", job.params_for("train_segment"), data=data)
    ev = g.add("eval_segment", "eval", job.params_for("eval_segment"), data=heldout, weights=model,
               real=real or None)
    g.target("data", data)
    g.target("heldout", heldout)
    if real:
        g.target("real", real)
    g.target("train", [model])
    g.target("eval", [ev])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
