"""The regression workflow: the DrawingSpinUp workflow plus cached check tasks, and the checks' spec.

`tests/regress/harness.py` builds a job of this workflow (workflows/regress.toml) through the
engine and compares the metrics below with `tests/regress/baseline.json`.

Added per character:  prepare of CHAR/estimated (no mask, no joints given) -> check_prepare;
                      contour_mask_baseline + inpaint of CHAR/baseline -> score_contour_removal;
                      check_mesh (colorize), check_style (rest-pose stylize)
                      check_rig (rig: core limb weight, own-chain share)
Added per motion:     check_motion (retarget), check_pose (skinned clip: edge stretch, flipped faces, head roll)
Added per clip:       check_clip (render + stylize + encode of CHAR/MOTION/CAMERA)
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from spinup.graph import Graph, Source
from spinup.job import Job
from spinup.task import get_task
from spinup.workflow import Workflow
from workflows import drawing_spinup as base
from workflows.drawing_spinup import Options
from workflows.presets import PRESETS

CHECK_TASKS = ("check_prepare", "check_mesh", "check_style", "check_motion", "check_clip", "check_rig", "check_pose")


@dataclass(frozen=True)
class Check:
    """One metric: read `key` (dotted path) of `file` from every node of task `task`; judge it as
    `stage`'s result (whose code version and artifact the report names). `better`: higher | lower |
    equal; a change worse than `tolerance` (absolute) fails."""

    task: str
    file: str
    key: str
    stage: str
    better: Literal["higher", "lower", "equal"]
    tolerance: float
    name: str | None = None

    @property
    def metric(self) -> str:
        return self.name or self.key


CHECKS = (
    Check("check_prepare", "metrics.json", "mask_iou", "prepare", "higher", 0.005),
    Check("check_prepare", "metrics.json", "mask_iou_tight", "prepare", "higher", 0.005),
    Check("check_prepare", "metrics.json", "joint_error_pct", "prepare", "lower", 0.5),
    Check("score_contour_removal", "score.json", "ink.ffc", "contour_mask", "lower", 0.01, "band_ink"),
    Check("score_contour_removal", "score.json", "contour_fraction.ffc", "contour_mask", "equal", 0.02,
          "contour_fraction"),
    Check("check_mesh", "metrics.json", "watertight", "colorize", "higher", 0.0),
    Check("check_mesh", "metrics.json", "silhouette_iou", "colorize", "higher", 0.005),
    Check("keyframe", "keyframe.json", "mask_iou", "keyframe", "higher", 0.005, "keyframe_mask_iou"),
    Check("retarget", "consistency.json", "overall.mean", "retarget", "lower", 0.25, "consistency_deg"),
    Check("check_motion", "metrics.json", "side_mismatches", "retarget", "equal", 0.0),
    Check("check_motion", "metrics.json", "mapped_bones", "retarget", "equal", 0.0),
    Check("check_rig", "metrics.json", "core_limb_weight", "rig", "lower", 0.01),
    Check("check_rig", "metrics.json", "own_chain_share", "rig", "higher", 0.01),
    Check("check_pose", "metrics.json", "max_edge_stretch", "rig", "lower", 0.1),
    Check("check_pose", "metrics.json", "flipped_faces", "rig", "lower", 0.0),
    Check("check_pose", "metrics.json", "head_roll_first_deg", "retarget", "lower", 1.0),
    Check("check_style", "metrics.json", "stylized.psnr", "stylize", "higher", 0.5, "rest_psnr"),
    Check("check_style", "metrics.json", "stylized.ssim", "stylize", "higher", 0.02, "rest_ssim"),
    Check("check_style", "metrics.json", "texture.psnr", "train_texture", "higher", 0.5, "texture_psnr"),
    Check("check_style", "metrics.json", "plain.psnr", "colorize", "higher", 0.5, "unstylized_psnr"),
    Check("check_clip", "metrics.json", "flicker", "stylize", "lower", 1.0),
    Check("check_clip", "metrics.json", "frames", "encode", "equal", 0.0),
    Check("check_clip", "metrics.json", "duration_s", "encode", "equal", 0.001),
    Check("check_clip", "metrics.json", "gif_frames", "encode", "equal", 0.0),
    Check("check_clip", "metrics.json", "mp4_frames", "encode", "equal", 0.0),
)


def build(job: Job) -> Graph:
    """The DrawingSpinUp graph with the check tasks added to every target."""
    g = base.build(job)
    opts = job.options_as(Options)
    checks = get_task("check_prepare").params()  # CheckParams: nothing to set
    for i, ch in enumerate(job.characters):
        def n(task: str, target: str = ch.name):
            return g.nodes[f"{target}:{task}"]

        prep = n("prepare")
        added = []
        if ch.mask or ch.joints:
            est = g.add("prepare", f"{ch.name}/estimated", job.params_for("prepare", ch.params),
                        drawing=Source(ch.drawing, f"characters[{i}].drawing"))
            added.append(g.add("check_prepare", ch.name, checks, given=prep, estimated=est))
        if opts.contour == "ffc":
            cb = g.add("contour_mask_baseline", f"{ch.name}/baseline",
                       job.params_for("contour_mask_baseline", ch.params), prepared=prep)
            ib = g.add("inpaint", f"{ch.name}/baseline", job.params_for("inpaint", ch.params), prepared=prep,
                       contour=cb)
            added.append(g.add("score_contour_removal", ch.name, job.params_for("score_contour_removal"),
                               prepared=prep, baseline=ib, learned=n("inpaint")))
        added.append(g.add("check_mesh", ch.name, checks, prepared=prep, mesh=n("colorize")))
        added.append(g.add("check_rig", ch.name, checks, prepared=prep, mesh=n("colorize"), rig=n("rig")))
        added.append(g.add("check_style", ch.name, checks, prepared=prep, inpainted=n("inpaint"),
                           keyframe=n("keyframe"), stylized=n("stylize")))
        g.target(ch.name, added)
        for m in job.motions:
            cm = g.add("check_motion", f"{ch.name}/{m.name}", checks, retarget=n("retarget", f"{ch.name}/{m.name}"))
            cp = g.add("check_pose", f"{ch.name}/{m.name}", checks, mesh=n("colorize"), rig=n("rig"),
                       retarget=n("retarget", f"{ch.name}/{m.name}"))
            g.target(f"{ch.name}/{m.name}", [cm, cp])
            g.target(ch.name, [cm, cp])
            for cam in job.cameras:
                where = f"{ch.name}/{m.name}/{cam.name}"
                c = g.add("check_clip", where, checks, frames=n("render", where), stylized=n("stylize", where),
                          clip=n("encode", where))
                for t in (where, f"{ch.name}/{m.name}", ch.name):
                    g.target(t, [c])
    return g


# The same catalog (the check tasks are in tasks/evaluation/regress_checks.py, catalogued in tasks.STAGES),
# options, exports and viewer as the DrawingSpinUp workflow.
WORKFLOW = Workflow(build, tasks=base.WORKFLOW.tasks, presets=PRESETS, exports=base.WORKFLOW.exports,
                    viewer=base.WORKFLOW.viewer)
