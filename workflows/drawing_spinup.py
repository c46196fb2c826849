"""The DrawingSpinUp workflow: wire the pipeline's tasks for every character, motion and camera.

Per character:  prepare -> contour_mask_baseline -> inpaint
Per motion:     read_motion
Targets:        CHAR (everything of one character), CHAR/MOTION, CHAR/MOTION/CAMERA
"""

from __future__ import annotations

from spinup.graph import Graph, Node, Source
from spinup.job import Character, Job


def character_chain(g: Graph, job: Job, i: int, ch: Character) -> Node:
    """Add the per-character stages; return the last one."""
    where = f"characters[{i}]"
    prep = g.add(
        "prepare", ch.name, job.params_for("prepare", ch.params),
        drawing=Source(ch.drawing, f"{where}.drawing"),
        mask=Source(ch.mask, f"{where}.mask") if ch.mask else None,
        joints=Source(ch.joints, f"{where}.joints") if ch.joints else None,
    )
    contour = g.add("contour_mask_baseline", ch.name, job.params_for("contour_mask_baseline", ch.params), prepared=prep)
    return g.add("inpaint", ch.name, job.params_for("inpaint", ch.params), prepared=prep, contour=contour)


def build(job: Job) -> Graph:
    """Return the job's task graph with its targets."""
    g = Graph()
    motions = {
        m.name: g.add("read_motion", f"motions/{m.name}", job.params_for("read_motion", m.params),
                      bvh=Source(m.bvh, f"motions[{i}].bvh"))
        for i, m in enumerate(job.motions)
    }
    for i, ch in enumerate(job.characters):
        last = character_chain(g, job, i, ch)
        g.target(ch.name, [last, *motions.values()])
        for name, motion in motions.items():
            g.target(f"{ch.name}/{name}", [last, motion])
            for cam in job.cameras:
                g.target(f"{ch.name}/{name}/{cam.name}", [last, motion])
    return g
