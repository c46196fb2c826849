"""Train the joint keypoint network (issue 11) on synthetic characters: data -> train -> evaluate.

Targets: `data` (training characters, generated in cached chunks), `heldout` (characters whose
seeds training never sees), `real` (the real drawings, prepared with their hand-placed joints:
evaluation only, never training), `train` (the network's weights), `eval` (held-out and real
metrics of the network and of the skeleton heuristic). Ship the result with `make weights-keypoints`.

[options]
source = "synth_photos"          # generator task: synth_photos (photos of drawings) or synth_bipeds (stand-in)
train_seeds = "0:2000"           # seeds A:B (B excluded) used for training
heldout_seeds = "100000:100096"  # seeds for evaluation only
chunk = 100                      # characters per cached generator task
real = ["../examples/characters/char1", ...]  # folders with texture.png, mask.png, char_cfg.yaml
"""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import Seeds, split_seeds, synth_chunks
from workflows.presets import PRESETS


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    source: Literal["synth_photos", "synth_bipeds"] = Field("synth_photos", description="generator task of the data")
    train_seeds: Seeds = Field("0:2000", description="training seeds A:B")
    heldout_seeds: Seeds = Field("100000:100096", description="held-out seeds A:B, disjoint from training")
    chunk: int = Field(100, ge=1, le=1000, description="characters per generator task, count")
    real: list[str] = Field([], description="folders of real drawings (texture.png, mask.png, char_cfg.yaml), "
                            "relative to the job file; evaluation only")


def build(job: Job) -> Graph:
    """Return the training graph with targets data, heldout, real, train and eval."""
    from spinup.errors import JobError

    opts = job.options_as(Options)
    train, held = split_seeds(job, opts.train_seeds, opts.heldout_seeds)
    g = Graph()
    data = synth_chunks(g, job, train, opts.chunk, "data", opts.source)
    heldout = synth_chunks(g, job, held, opts.chunk, "heldout", opts.source)
    real, names = [], []
    for k, folder in enumerate(opts.real):
        d = job.resolve(folder)
        files = {n: d / f for n, f in (("drawing", "texture.png"), ("mask", "mask.png"), ("joints", "char_cfg.yaml"))}
        missing = [str(p) for p in files.values() if not p.is_file()]
        if missing:
            raise JobError(f"{job.path}: key 'options.real[{k}]': missing {', '.join(missing)}; "
                           "expected texture.png, mask.png and char_cfg.yaml")
        where = f"options.real[{k}]"
        real.append(g.add("prepare", f"real/{d.name}", job.params_for("prepare", {"prepare": {"resolution": 512}}),
                          **{n: Source(p, f"{where}.{n}") for n, p in files.items()}))
        names.append(d.name)
    model = g.add("train_keypoints", "train", job.params_for("train_keypoints"), data=data)
    ev = g.add("eval_keypoints", "eval", job.params_for("eval_keypoints", {"eval_keypoints": {"real_names": names}}),
               data=heldout, weights=model, real=real or None)
    g.target("data", data)
    g.target("heldout", heldout)
    if real:
        g.target("real", real)
    g.target("train", [model])
    g.target("eval", [ev])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
