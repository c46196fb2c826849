"""novel_pose: a one-frame animation.npz that holds the rig in the rest pose or in a synthetic view's pose.

For `spinup eval style --novel` (workflows/style_novel.py): `render` needs an animation, and the
held-out views of synth_bipeds show the rest pose from other azimuths and two other poses from the
front (arms_up, step). A posed frame turns each limb bone (upper arm, forearm, thigh, shin) by the
smallest rotation taking its rest direction on our rig to the direction of the generator's posed
skeleton (meta.json views.pose_<pose>.joints.3d); the other bones follow their parent (hands, feet)
or stay at rest (spine, head). Same layout as retarget's animation.npz: bones (B,) str, basis
(1, B, 4) w x y z, root_location (1, 3), world (1, B, 4), hips (1, 3), fps.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np

# rig bone -> (generator joint at its head, at its tail), per side
LIMBS = {f"{S}{b}": (f"{s}_{j0}", f"{s}_{j1}") for S, s in (("Left", "left"), ("Right", "right"))
         for b, j0, j1 in (("Arm", "shoulder", "elbow"), ("ForeArm", "elbow", "hand"),
                           ("UpLeg", "hip", "knee"), ("Leg", "knee", "foot"))}
FOLLOW = {f"{S}{b}" for S in ("Left", "Right") for b in ("Hand", "Foot", "ToeBase")}


class NovelPoseParams(Params):
    """Which pose the single frame holds."""

    pose: Literal["rest", "arms_up", "step"] = Field("rest", description="rest pose, or a synth_bipeds pose view's")


def limb_rotations(bones: list[dict], posed: dict[str, list[float]]) -> np.ndarray:
    """World rotations (B, 4) w x y z of the rig's bones ({name, parent, head, tail}, world frame) that
    point every limb bone along `posed` ({joint: [x, y, z]}, x right, y up, z to the camera)."""
    import numpy as np

    from tasks.motion.quaternions import quat_between

    names = [b["name"] for b in bones]
    out = np.tile([1.0, 0.0, 0.0, 0.0], (len(bones), 1))
    for i, b in enumerate(bones):
        if b["name"] in LIMBS:
            j0, j1 = LIMBS[b["name"]]
            rest = np.subtract(b["tail"], b["head"])
            out[i] = quat_between(rest, np.subtract(posed[j1], posed[j0]))
        elif b["name"] in FOLLOW and b["parent"] in names:
            out[i] = out[names.index(b["parent"])]
    return out


@task(params=NovelPoseParams, inputs=("rig",), optional=("seed",), outputs=("animation.npz",),
      libraries=("numpy", "bpy"))
def novel_pose(ctx: TaskContext, params: NovelPoseParams, rig: Path, seed: Path | None = None) -> None:
    """Write a one-frame animation.npz of the rig in `pose` (a synth_seed output gives the posed joints)."""
    import numpy as np

    from tasks.common.npz import write_npz
    from tasks.motion.rig_format import load_rig

    doc, _, _ = load_rig(rig)
    bones = doc["bones"]
    names = [b["name"] for b in bones]
    world = np.tile([1.0, 0.0, 0.0, 0.0], (1, len(bones), 1))
    basis = world.copy()
    if params.pose != "rest":
        from tasks.blender import bpy_scene
        from tasks.motion.retarget import pose_basis

        if seed is None:
            raise InputError(f"novel_pose: pose {params.pose!r} needs the optional input `seed` (a synth_seed output)")
        meta = json.loads((Path(seed) / "meta.json").read_text(encoding="utf-8"))
        view = meta.get("views", {}).get(f"pose_{params.pose}", {})
        if "joints" not in view:
            raise InputError(f"seed: meta.json has no joints of view pose_{params.pose}; expected synth_bipeds views")
        world = limb_rotations(bones, view["joints"]["3d"])[None]
        bpy_scene.reset()
        arm = bpy_scene.add_armature("rig", bones)
        parents = [names.index(b["parent"]) if b["parent"] else -1 for b in bones]
        basis = pose_basis(world, bpy_scene.rest_rotations(arm, names), parents)
    write_npz(ctx.out / "animation.npz", bones=np.array(names), basis=basis, root_location=np.zeros((1, 3)),
              world=world, hips=np.asarray(bones[0]["head"], np.float64)[None], fps=np.float64(1.0))
