"""Evaluate the geometry stages against synthetic ground truth (what `spinup eval geometry` runs).

[options]
seeds = "100000:100008"   # synthetic held-out seeds A:B, generated with their meshes
chunk = 8
"""

from __future__ import annotations

from pydantic import Field

from spinup.graph import Graph
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.contour_training import HeldoutOptions, Seeds, parse_seeds, synth_chunks
from workflows.presets import PRESETS


class Options(HeldoutOptions):
    seeds: Seeds = Field("100000:100008", description="synthetic held-out seeds A:B")
    chunk: int = Field(8, ge=1, le=1000, description="characters per generator task, count")


def build(job: Job) -> Graph:
    """Return the graph with target `synthetic`."""
    opts = job.options_as(Options)
    g = Graph()
    chunks = synth_chunks(g, job, parse_seeds(opts.seeds), opts.chunk, "heldout", mesh=True)
    g.target("synthetic", [g.add("eval_geometry", "synthetic", job.params_for("eval_geometry"), data=chunks)])
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
