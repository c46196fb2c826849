"""Train the contour-line detector (paper §3.1) on synthetic bipeds: data -> train -> evaluate.

Targets: `data` (training characters, generated in cached chunks), `heldout` (characters whose
seeds training never sees), `train` (the FFC-ResNet weights), `eval` (held-out metrics of the
learned model and of the classical baseline). Ship the result with `make weights`.

[options]
train_seeds = "0:400"           # seeds A:B (B excluded) used for training
heldout_seeds = "100000:100064" # seeds for evaluation only
chunk = 200                     # characters per cached generator task
init_weights = "tasks/weights/contour_ffc.pt"  # optional: fine-tune these weights (path from the job file)
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, BaseModel, ConfigDict, Field

from spinup.graph import Graph, Node, Source
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.presets import PRESETS


def parse_seeds(text: str) -> range:
    """Turn "A:B" into range(A, B)."""
    a, _, b = text.partition(":")
    if not (a.isdigit() and b.isdigit()) or int(b) <= int(a):
        raise ValueError(f"expected seeds as 'A:B' with 0 <= A < B, saw {text!r}")
    return range(int(a), int(b))


Seeds = Annotated[str, AfterValidator(lambda v: parse_seeds(v) and v)]  # "A:B", checked


class HeldoutOptions(BaseModel):
    """Options of the evaluation workflows: which synthetic held-out seeds, in chunks of how many."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    seeds: Seeds = Field("100000:100064", description="synthetic held-out seeds A:B")
    chunk: int = Field(50, ge=1, le=1000, description="characters per generator task, count")
    pen: float | None = Field(None, ge=0, le=1, description="synth_bipeds `pen` of the held-out characters "
                              "(default: the generator's; 0 = the data before issue 12), fraction")


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    train_seeds: Seeds = Field("0:400", description="training seeds A:B")
    heldout_seeds: Seeds = Field("100000:100064", description="held-out seeds A:B, disjoint from training")
    chunk: int = Field(200, ge=1, le=1000, description="characters per generator task, count")
    init_weights: str | None = Field(None, description="weights.pt to fine-tune from (default: train from scratch)")


def split_seeds(job: Job, train_seeds: str, heldout_seeds: str) -> tuple[range, range]:
    """Parse the training and held-out seeds "A:B" of a job; refuse them when they overlap."""
    train, held = parse_seeds(train_seeds), parse_seeds(heldout_seeds)
    if set(train) & set(held):
        from spinup.errors import JobError

        raise JobError(f"{job.path}: key 'options.heldout_seeds': overlaps train_seeds; expected disjoint ranges")
    return train, held


def synth_chunks(g: Graph, job: Job, seeds: range, chunk: int, label: str, task: str = "synth_bipeds",
                 **fixed) -> list[Node]:
    """Add generator tasks (`task`: synth_bipeds or synth_photos) covering `seeds` in chunks, with
    `fixed` generator params; return them. Equal chunks give equal keys, so workflows share data."""
    nodes = []
    for start in range(seeds.start, seeds.stop, chunk):
        count = min(chunk, seeds.stop - start)
        params = job.params_for(task, {task: {"start": start, "count": count, **fixed}})
        nodes.append(g.add(task, f"{label}/{start:06d}", params))
    return nodes


def build(job: Job) -> Graph:
    """Return the training graph with targets data, heldout, train and eval."""
    opts = job.options_as(Options)
    train, held = split_seeds(job, opts.train_seeds, opts.heldout_seeds)
    g = Graph()
    data = synth_chunks(g, job, train, opts.chunk, "data")
    heldout = synth_chunks(g, job, held, opts.chunk, "heldout")
    init = None
    if opts.init_weights:
        path = job.resolve(opts.init_weights)
        if not path.is_file():
            from spinup.errors import JobError

            raise JobError(f"{job.path}: key 'options.init_weights': weights file not found: {path}; "
                           "expected a weights.pt written by train_contour")
        init = Source(path, "options.init_weights")
    model = g.add("train_contour", "train", job.params_for("train_contour"), data=data, init=init)
    ev = g.add("eval_contour", "eval", job.params_for("eval_contour"), data=heldout, weights=model)
    g.target("data", data)
    g.target("heldout", heldout)
    g.target("train", [model])
    g.target("eval", [ev])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
