"""The DrawingSpinUp workflow: wire the pipeline's tasks for every character, motion and camera.

Per character:  prepare -> contour_mask (learned FFC-ResNet) or contour_mask_baseline -> inpaint
                -> coarse_shape -> cut -> thin -> colorize
Per motion:     read_motion
Targets:        CHAR (everything of one character), CHAR/MOTION, CHAR/MOTION/CAMERA

[options]
contour = "ffc"                      # or "baseline": the classical detector (paper's ablation)
contour_weights = "path/to/x.pt"     # default: the weights shipped in tasks/weights/
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field

from spinup.errors import JobError
from spinup.graph import Graph, Node, Source
from spinup.job import Character, Job

SHIPPED_WEIGHTS = Path(__file__).resolve().parents[1] / "tasks" / "weights" / "contour_ffc.pt"


class Options(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    contour: Literal["ffc", "baseline"] = Field("ffc", description="contour-line detector")
    contour_weights: Path | None = Field(None, description="FFC weights file (default: the shipped one)")


def contour_node(g: Graph, job: Job, opts: Options, ch: Character, prep: Node) -> Node:
    """Add the contour detector the job asks for."""
    if opts.contour == "baseline":
        return g.add("contour_mask_baseline", ch.name, job.params_for("contour_mask_baseline", ch.params),
                     prepared=prep)
    weights = job.resolve(opts.contour_weights) if opts.contour_weights else SHIPPED_WEIGHTS
    if not weights.is_file():
        raise JobError(f"{job.path}: key 'options.contour_weights': weights file not found: {weights}; "
                       "expected a weights.pt written by train_contour (or contour = \"baseline\")")
    return g.add("contour_mask", ch.name, job.params_for("contour_mask", ch.params), prepared=prep,
                 weights=Source(weights, "options.contour_weights"))


def image_chain(g: Graph, job: Job, opts: Options, i: int, ch: Character) -> tuple[Node, Node]:
    """Add prepare, contour detection and inpainting; return (prepared, inpainted)."""
    where = f"characters[{i}]"
    prep = g.add(
        "prepare", ch.name, job.params_for("prepare", ch.params),
        drawing=Source(ch.drawing, f"{where}.drawing"),
        mask=Source(ch.mask, f"{where}.mask") if ch.mask else None,
        joints=Source(ch.joints, f"{where}.joints") if ch.joints else None,
    )
    contour = contour_node(g, job, opts, ch, prep)
    return prep, g.add("inpaint", ch.name, job.params_for("inpaint", ch.params), prepared=prep, contour=contour)


def geometry(g: Graph, job: Job, ch: Character, prep: Node, inp: Node, target: str, *, cut: bool = True,
             thin: bool = True) -> Node:
    """Add coarse shape, front-view cutting, thinning and colouring; return the coloured mesh's node."""
    def params(task: str, **fixed) -> object:
        return job.params_for(task, ch.params, {task: fixed} if fixed else {})

    shape = g.nodes.get(f"{ch.name}:coarse_shape") or g.add(
        "coarse_shape", ch.name, params("coarse_shape"), prepared=prep, inpainted=inp)
    cut_target = ch.name if cut else target
    mesh = g.nodes.get(f"{cut_target}:cut") or g.add("cut", cut_target, params("cut", enabled=cut),
                                                    prepared=prep, shape=shape)
    if thin:
        mesh = g.add("thin", target, params("thin"), prepared=prep, mesh=mesh)
    return g.add("colorize", target, params("colorize"), prepared=prep, inpainted=inp, shape=shape, mesh=mesh)


def character_chain(g: Graph, job: Job, opts: Options, i: int, ch: Character) -> Node:
    """Add the per-character stages; return the last one."""
    prep, inp = image_chain(g, job, opts, i, ch)
    return geometry(g, job, ch, prep, inp, ch.name)


def build(job: Job) -> Graph:
    """Return the job's task graph with its targets."""
    opts = job.options_as(Options)
    if not job.characters:
        raise JobError(f"{job.path}: key 'characters': none given; expected at least one [[characters]] table")
    g = Graph()
    motions = {
        m.name: g.add("read_motion", f"motions/{m.name}", job.params_for("read_motion", m.params),
                      bvh=Source(m.bvh, f"motions[{i}].bvh"))
        for i, m in enumerate(job.motions)
    }
    for i, ch in enumerate(job.characters):
        last = character_chain(g, job, opts, i, ch)
        g.target(ch.name, [last, *motions.values()])
        for name, motion in motions.items():
            g.target(f"{ch.name}/{name}", [last, motion])
            for cam in job.cameras:
                g.target(f"{ch.name}/{name}/{cam.name}", [last, motion])
    return g
