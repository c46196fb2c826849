"""Part-aware skinning (issue 28) on the synthetic bulb, blob and thick-limbed characters, without Blender.

The mesh is the project's inflation of the mask (tasks.shape); the base weights are the libigl
biharmonic fallback of bone heat; the clip is jumping_jacks retargeted by tasks.motion.retarget_solve.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from tasks.common.joints import JOINT_NAMES
from tasks.evaluation.rig_metrics import pose_scores, rig_scores
from tasks.motion.body_parts import split_parts
from tasks.motion.rig import (
    RigParams,
    biharmonic_weights,
    bone_layout,
    exit_joints,
    lift_joints,
    limit_influences,
    rigid_bones,
)
from tasks.synth.stick_bodies import draw_body

MOTIONS = Path(__file__).resolve().parents[2] / "examples" / "motions"


@cache
def built(kind: str, parts: bool = True):
    """(verts, faces, bones, index, weight, mask, joints, split) of one synthetic character, rigged."""
    from tasks.common.mesh_raster import depth_maps
    from tasks.shape.cut import decimate, extract_surface
    from tasks.shape.inflation import inflate_grid

    _, mask, j = draw_body(kind)
    grid = inflate_grid(mask, 128)
    verts, faces = extract_surface(grid.values, grid.origin, grid.spacing)
    verts, faces = decimate(verts, faces, 12000)
    zf, zb = depth_maps(verts, faces, mask.shape[0])
    joints = np.array([j[n] for n in JOINT_NAMES], float)
    split = split_parts(mask, dict(zip(JOINT_NAMES, joints)))
    moved, past = exit_joints(joints, split, RigParams().exit_limit) if parts else (joints, set())
    bones = bone_layout(dict(zip(JOINT_NAMES, lift_joints(moved, zf, zb))), np.isfinite(zf), zf, RigParams())
    bones = rigid_bones(bones, split, past) if parts else bones
    w = biharmonic_weights(verts, faces, bones)
    if parts:
        from tasks.motion.body_parts import part_weights

        w = part_weights(verts, w, bones, split)
    idx, wt = limit_influences(w)
    return verts, faces, bones, idx, wt, mask, joints, split


def posed_clip(kind: str, stem: str = "jumping_jacks", frames: int = 12, parts: bool = True):
    from tasks.motion.bvh import parse_bvh
    from tasks.motion.read_motion import motion_arrays
    from tasks.motion.retarget_solve import retarget
    from tasks.motion.skinning import Skin, bone_transforms

    verts, faces, bones, idx, wt, *_ = built(kind, parts)
    bvh = parse_bvh((MOTIONS / f"{stem}.bvh").read_bytes())
    r = retarget(motion_arrays(bvh, 0, bvh.num_frames), {"bones": bones}, fps=frames / (bvh.num_frames * bvh.frame_time))
    names = [b["name"] for b in bones]
    order = [list(r.bones).index(n) for n in names]
    sk = Skin(verts, idx, wt)
    posed, rots = [], []
    for f in range(len(r.times)):
        tr = bone_transforms(bones, r.rotations[f, order], r.hips[f])
        posed.append(sk.pose(tr))
        rots.append(np.einsum("vk,vkij->vij", sk.weight, tr[sk.index][:, :, :, :3]))
    return sk.verts, np.stack(posed), faces, np.stack(rots)


@pytest.mark.parametrize("kind", ["bulb", "blob"])
def test_a_big_body_keeps_its_weight_off_the_limbs(kind):
    verts, faces, bones, idx, wt, mask, *_ = built(kind)
    s = rig_scores(verts, bones, idx, wt, mask)
    assert s["core_vertices"] > 100
    assert s["core_limb_weight"] <= 0.05, s
    assert s["own_chain_share"] >= 0.9, s
    plain = rig_scores(*[built(kind, False)[i] for i in (0, 2, 3, 4)], mask)
    assert plain["core_limb_weight"] > 2 * s["core_limb_weight"] + 0.02  # the body without part-aware skinning


@pytest.mark.parametrize("kind", ["bulb", "blob"])
def test_stick_limbs_bend_where_they_leave_the_body(kind):
    verts, faces, bones, idx, wt, mask, joints, split = built(kind)
    b = {x["name"]: x for x in bones}
    for side in ("Left", "Right"):
        for bone, joint in ((f"{side}Arm", f"{side.lower()}_shoulder"), (f"{side}UpLeg", f"{side.lower()}_hip")):
            head = np.array(b[bone]["head"][:2])
            px = np.array([head[0] - 0.5, mask.shape[0] - head[1] - 0.5])
            drawn = joints[JOINT_NAMES.index(joint)]
            assert np.linalg.norm(px - drawn) > 10, (bone, px, drawn)  # moved off the drawn joint ...
            r, c = int(px[1]), int(px[0])
            assert (split.label[r - 3:r + 4, c - 3:c + 4] == 0).any(), bone  # ... to the trunk's edge
    rigid = {x["name"] for x in bones if x.get("follow_parent")}
    assert {"LeftShoulder", "RightShoulder"} <= rigid  # the clavicles inside the body swing nothing


def test_thick_limbs_still_bend_at_the_shoulders_and_hips():
    """The held-out human-like figure: no joint moves, the whole limb follows its chain, the trunk stays off it."""
    verts, faces, bones, idx, wt, mask, joints, split = built("thick")
    b = {x["name"]: x for x in bones}
    for bone, joint in (("LeftArm", "left_shoulder"), ("RightArm", "right_shoulder"), ("LeftUpLeg", "left_hip"),
                        ("RightUpLeg", "right_hip")):
        px = np.array([b[bone]["head"][0] - 0.5, mask.shape[0] - b[bone]["head"][1] - 0.5])
        assert np.linalg.norm(px - joints[JOINT_NAMES.index(joint)]) < 1.5, bone
    assert not any(x.get("follow_parent") for x in bones) and not any(e is not None for e in split.exits.values())
    s = rig_scores(verts, bones, idx, wt, mask)
    assert s["core_limb_weight"] <= 0.10 and s["own_chain_share"] >= 0.9, s


@pytest.mark.parametrize("kind", ["bulb", "blob"])
def test_jumping_jacks_fold_a_big_body_far_less(kind):
    """Measured (docs/rig-retarget-render.md): bulb 614 -> 42 flipped faces, blob 950 -> 34; the goal, 0, is not met."""
    plain = pose_scores(*posed_clip(kind, parts=False))
    part = pose_scores(*posed_clip(kind))
    assert part["flipped_faces"] * 4 < plain["flipped_faces"], (plain, part)
    if kind == "bulb":  # the bulb's top no longer rises with the arms into a lump
        assert part["max_edge_stretch"] < plain["max_edge_stretch"] / 2, (plain, part)


def test_pose_scores_see_a_fold_and_a_tear():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], float)
    f = np.array([[0, 1, 2], [1, 3, 2]])
    folded = v.copy()
    folded[3] = [-1, -1, 0]  # the second triangle turned over
    s = pose_scores(v, folded[None], f)
    assert s["flipped_faces"] == 1 and s["max_edge_stretch"] == pytest.approx(np.sqrt(5))
