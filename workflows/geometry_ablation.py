"""Paper Fig. ab2 as three targets per character: no-cut-no-thin, only-cut, cut-and-thin.

They share prepare, contour removal, inpainting and the coarse shape (cached once); only the
cutting/thinning/colouring differ. Same [options] as workflows.drawing_spinup.
"""

from __future__ import annotations

from spinup.errors import JobError
from spinup.graph import Graph
from spinup.job import Job
from spinup.workflow import Workflow
from tasks import STAGES
from workflows.drawing_spinup import Options, geometry, image_chain
from workflows.presets import PRESETS

VARIANTS = {"no-cut-no-thin": (False, False), "only-cut": (True, False), "cut-and-thin": (True, True)}


def build(job: Job) -> Graph:
    """Return targets CHAR/<variant> for every character and the three variants."""
    opts = job.options_as(Options)
    if not job.characters:
        raise JobError(f"{job.path}: key 'characters': none given; expected at least one [[characters]] table")
    g = Graph()
    for i, ch in enumerate(job.characters):
        prep, inp = image_chain(g, job, opts, i, ch)
        nodes = [geometry(g, job, ch, prep, inp, f"{ch.name}/{v}", cut=c, thin=t) for v, (c, t) in VARIANTS.items()]
        for (v, _), n in zip(VARIANTS.items(), nodes):
            g.target(f"{ch.name}/{v}", [n])
        g.target(ch.name, nodes)
    return g


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)
