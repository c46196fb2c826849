"""Leaf bones (head, hands, feet, toes) from any rest convention: Rokoko-like files and every bundled motion (issue 28)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from rokoko_like import END_SITES, rokoko_like_bvh
from test_retarget_solve import make_rig

from tasks.evaluation.rig_metrics import head_roll_deg
from tasks.motion.bvh import parse_bvh
from tasks.motion.kinematics import forward_kinematics, rest_pose
from tasks.motion.quaternions import quat_conj, quat_mul
from tasks.motion.read_motion import motion_arrays
from tasks.motion.retarget_solve import retarget, standing_rest
from tasks.motion.skeleton_map import map_skeleton

MOTIONS = Path(__file__).resolve().parents[2] / "examples" / "motions"
LEAVES = {"Head": ("Neck", "Head"), "LeftHand": ("LeftForeArm", "LeftHand"), "RightHand": ("RightForeArm", "RightHand"),
          "LeftToeBase": ("LeftFoot", "LeftToe"), "RightToeBase": ("RightFoot", "RightToe")}


def angle_deg(q: np.ndarray) -> np.ndarray:
    return np.degrees(2 * np.arccos(np.clip(np.abs(q[..., 0]), 0, 1)))


def relative(q: np.ndarray, parent: int, child: int) -> np.ndarray:
    return quat_mul(quat_conj(q[:, parent]), q[:, child])


@pytest.mark.parametrize("ends", sorted(END_SITES))
def test_rokoko_like_head_stays_upright_and_leaves_turn_as_their_joints(ends):
    bvh = parse_bvh(rokoko_like_bvh(ends, frames=6, seed=3, head_nod_deg=25, head_roll_deg=20))
    motion = motion_arrays(bvh, 0, bvh.num_frames)
    names = list(bvh.names)
    rest, _ = rest_pose(motion["parents"], motion["offsets"])
    assert not standing_rest(rest, map_skeleton(names).index)  # lies along +X: measured from the first frame
    r = retarget(motion, make_rig(30), fps=100)
    assert r.table == "rokoko"
    roll = head_roll_deg(r.rotations, r.bones)
    assert abs(roll[0]) <= 10 and abs(roll[0]) < 1e-6  # the drawing's head roll is 0 at rest
    # every leaf turns relative to its parent as the source joint turns relative to its parent's joint
    _, wq = forward_kinematics(bvh.parents, bvh.local_rotations(), bvh.local_translations())
    src = quat_mul(wq, quat_conj(wq[:1]))  # world deltas from the first frame
    for leaf, (parent, joint) in LEAVES.items():
        tgt = relative(r.rotations, r.bones.index(TARGET_PARENT[leaf]), r.bones.index(leaf))
        want = relative(src, names.index(parent), names.index(joint))
        assert np.allclose(angle_deg(tgt), angle_deg(want), atol=1e-4), leaf
    assert angle_deg(relative(r.rotations, r.bones.index("Neck"), r.bones.index("Head")))[-1] > 25
    assert r.consistency["overall"]["max"] < 1e-4  # the limbs still point where the source's do


TARGET_PARENT = {"Head": "Neck", "LeftHand": "LeftForeArm", "RightHand": "RightForeArm", "LeftToeBase": "LeftFoot",
                 "RightToeBase": "RightFoot"}


def test_old_rule_would_roll_the_head_with_an_end_site_across_it():
    """The fixture catches the bug: the head's End Site direction, matched as a bone, turns the head by ~90-180°."""
    from tasks.motion.quaternions import quat_rotate, unit

    bvh = parse_bvh(rokoko_like_bvh("across", frames=2))
    r = retarget(motion_arrays(bvh, 0, 2), make_rig(30), fps=100)
    h = r.bones.index("Head")
    names = list(bvh.names)
    pos, wq = forward_kinematics(bvh.parents, bvh.local_rotations(), bvh.local_translations())
    site = pos[0, names.index("Head")] + quat_rotate(wq[0, names.index("Head")], motion_arrays(bvh, 0, 1)["end_offsets"][0])
    end_dir = unit((site - pos[0, names.index("Head")]) @ r.axes.T)
    posed_head = unit(r.tails[0, h] - r.heads[0, h])
    assert np.degrees(np.arccos(np.clip(end_dir @ posed_head, -1, 1))) > 45  # the End Site is not followed


@pytest.mark.parametrize("stem", sorted(p.stem for p in MOTIONS.glob("*.bvh")))
def test_bundled_motions_keep_the_head_upright_in_the_first_frame(stem):
    bvh = parse_bvh((MOTIONS / f"{stem}.bvh").read_bytes())
    r = retarget(motion_arrays(bvh, 0, bvh.num_frames), make_rig(30), fps=1.0 / bvh.frame_time)
    assert standing_rest(rest_pose(motion_arrays(bvh, 0, 1)["parents"], motion_arrays(bvh, 0, 1)["offsets"])[0],
                         map_skeleton(list(bvh.names)).index), stem  # T-poses: measured from the rest
    assert abs(head_roll_deg(r.rotations[:1], r.bones)[0]) <= 10, stem


def test_head_roll_is_the_twist_about_the_viewing_axis():
    from tasks.motion.quaternions import matrix_to_quat

    def rz(deg):
        a = np.radians(deg)
        return matrix_to_quat(np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1.0]]))

    def rx(deg):
        a = np.radians(deg)
        return matrix_to_quat(np.array([[1.0, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]]))

    bones = ["Neck", "Head"]
    q = np.stack([np.stack([rz(10), quat_mul(rz(10), rz(30))]), np.stack([rz(0), rx(40)])])  # (2 frames, 2 bones, 4)
    roll = head_roll_deg(q, bones)
    assert roll[0] == pytest.approx(30, abs=1e-6) and abs(roll[1]) < 1e-6  # a nod is no roll


def test_a_follow_parent_bone_turns_with_its_parent():
    bvh = parse_bvh((MOTIONS / "dab.bvh").read_bytes())
    rig = make_rig(30)
    for b in rig["bones"]:
        if b["name"] == "LeftShoulder":
            b["follow_parent"] = True
    r = retarget(motion_arrays(bvh, 0, bvh.num_frames), rig, fps=30)
    i, p = r.bones.index("LeftShoulder"), r.bones.index("Spine2")
    assert np.allclose(r.rotations[:, i], r.rotations[:, p]) and not r.mapped[i]
    free = retarget(motion_arrays(bvh, 0, bvh.num_frames), make_rig(30), fps=30)
    assert not np.allclose(free.rotations[:, i], free.rotations[:, p], atol=1e-3)
