"""retarget: play a BVH motion on the character's rig (paper §3.3), as Blender pose keys and GLB/FBX.

The solve (tasks.motion.retarget_solve) gives each target bone a world-space rotation that points it
where the mapped source bone points; here those become Blender pose-bone quaternions
(basis_b = R_b^T D_parent^T D_b R_b, with R_b the bone's rest rotation in armature space) and the
root's location. The motion-consistency score is then measured on the armature as Blender
evaluates it, so any error in the conversion shows up in the score.

animation.npz: bones (B,) str, basis (F, B, 4) w x y z, root_location (F, 3) in the Hips bone's
rest frame, world (F, B, 4) the solve's world deltas, hips (F, 3) world Hips head, times (F,) s, fps.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np


class RetargetParams(Params):
    """Output timing of the retargeted clip."""

    fps: float = Field(30.0, gt=0, le=240, description="output frame rate, frames per second")
    start_s: float = Field(0.0, ge=0, description="clip start within the kept BVH frames, seconds")
    end_s: float | None = Field(None, gt=0, description="clip end within the kept BVH frames (None = the end), seconds")
    facing: str = Field("first_frame", pattern="^(first_frame|rest)$",
                        description="turn the motion so the character faces the camera at the clip's start, "
                        "or keep the source rest pose's facing")


def pose_basis(world: np.ndarray, rest_rot: np.ndarray, parents: list[int]) -> np.ndarray:
    """Blender pose quaternions (F, B, 4) from (F, B, 4) world deltas and (B, 3, 3) rest rotations."""
    import numpy as np

    from tasks.motion.quaternions import continuous, matrix_to_quat, quat_to_matrix

    d = quat_to_matrix(world)  # (F, B, 3, 3)
    dp = np.stack([d[:, p] if p >= 0 else np.broadcast_to(np.eye(3), d[:, 0].shape) for p in parents], 1)
    rt = np.swapaxes(rest_rot, -1, -2)
    basis = rt[None] @ np.swapaxes(dp, -1, -2) @ d @ rest_rot[None]
    return continuous(matrix_to_quat(basis))  # one hemisphere per bone: Blender's linear keys never flip through 180°


def measured_consistency(arm_ob, names: list[str], src_dirs: np.ndarray, mapped: np.ndarray) -> dict:
    """Consistency of the bones Blender poses, frame by frame, against the source directions."""
    import numpy as np

    from tasks.blender.bpy_scene import posed_bones
    from tasks.motion.consistency import consistency

    ht = [posed_bones(arm_ob, names, f) for f in range(src_dirs.shape[0])]
    heads = np.stack([h for h, _ in ht])
    tails = np.stack([t for _, t in ht])
    return consistency(src_dirs, heads, tails, mapped, tuple(names))


@task(
    params=RetargetParams, inputs=("rig", "motion", "mesh"), optional=("mapping", "config"),
    outputs=("animation.npz", "consistency.json", "animated.glb", "animated.fbx"),
    libraries=("numpy", "bpy"),
)
def retarget(ctx: TaskContext, params: RetargetParams, rig: Path, motion: Path, mesh: Path,
             mapping: Path | None = None, config: Path | None = None) -> None:
    """Retarget the motion onto the rig; write the pose keys, the consistency score and GLB/FBX."""
    import numpy as np

    from tasks.blender import bpy_scene
    from tasks.common.mesh_io import read_ply
    from tasks.common.npz import write_npz
    from tasks.motion.retarget_solve import retarget as solve
    from tasks.motion.rig_format import load_rig
    from tasks.motion.skeleton_map import load_mapping

    doc, idx, wt = load_rig(rig)
    with np.load(Path(motion) / "motion.npz") as z:
        arrays = {k: z[k] for k in z.files}
    if doc.get("tree"):  # any other joint tree, with its AnimatedDrawings retarget config or the default mapping
        from tasks.common.joint_tree import read_retarget_config
        from tasks.motion.tree_retarget import retarget_tree

        cfg = read_retarget_config(config) if config is not None else None
        res = retarget_tree(arrays, doc, cfg, params.fps, params.start_s, params.end_s, params.facing)
    else:
        user = load_mapping(mapping) if mapping is not None else None
        res = solve(arrays, doc, user, params.fps, params.start_s, params.end_s, params.facing)
    names = [b["name"] for b in doc["bones"]]
    order = [list(res.bones).index(n) for n in names]
    world, src_dirs, mapped = res.rotations[:, order], res.src_dirs[:, order], res.mapped[order]
    bpy_scene.reset()
    arm = bpy_scene.add_armature("rig", doc["bones"])
    rest = bpy_scene.rest_rotations(arm, names)
    parents = [names.index(b["parent"]) if b["parent"] else -1 for b in doc["bones"]]
    basis = pose_basis(world, rest, parents)
    root = np.einsum("ij,fj->fi", rest[0].T, res.hips - np.asarray(doc["bones"][0]["head"]))
    bpy_scene.set_action(arm, names, basis, root, params.fps)
    score = measured_consistency(arm, names, src_dirs, mapped)
    score.update(table=res.table, mapping=res.mapping, scale=res.scale, fps=params.fps,
                 solve_overall=res.consistency.get("overall"))
    (ctx.out / "consistency.json").write_text(json.dumps(score, indent=2) + "\n", encoding="utf-8")
    write_npz(ctx.out / "animation.npz", bones=np.array(names), basis=basis, root_location=root,
              world=world, hips=res.hips, times=res.times, fps=np.float64(params.fps))
    verts, faces, colors = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    ob = bpy_scene.add_mesh("character", verts, faces, {"color": colors / 255.0}, "color")
    bpy_scene.bind(ob, arm, names, idx, wt)
    bpy_scene.export(ctx.out / "animated.glb", "glb", animated=True)
    bpy_scene.export(ctx.out / "animated.fbx", "fbx", animated=True)
