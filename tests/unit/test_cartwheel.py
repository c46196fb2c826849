"""tasks.motion.cartwheel: the head-down test motion parses with the project's BVH reader and turns the body over."""

from __future__ import annotations

import numpy as np

from tasks.motion.bvh import guess_up_axis, parse_bvh
from tasks.motion.cartwheel import EXAMPLES, cartwheel_bvh, roll_axis
from tasks.motion.kinematics import forward_kinematics

SOURCE = EXAMPLES / "jumping_jacks.bvh"


def _poses(text: str):
    bvh = parse_bvh(text)
    pos, _ = forward_kinematics(bvh.parents, bvh.local_rotations(), bvh.local_translations())
    return bvh, pos


def test_the_cartwheel_parses_and_keeps_the_skeleton():
    src = parse_bvh(SOURCE.read_text())
    bvh, _ = _poses(cartwheel_bvh(SOURCE.read_text(), seconds=2.0))
    assert bvh.names == src.names and bvh.channels == src.channels and np.allclose(bvh.offsets, src.offsets)
    assert bvh.frame_time == src.frame_time and (bvh.num_frames - 1) * bvh.frame_time >= 2.0
    assert np.allclose(bvh.values[:, 6:], src.values[: bvh.num_frames, 6:])  # the limbs keep the source's motion


def test_the_head_points_down_mid_clip_and_up_at_both_ends():
    bvh, pos = _poses(cartwheel_bvh(SOURCE.read_text(), seconds=2.0))
    up = np.asarray(guess_up_axis(bvh)["up_vector"], float)
    head, hips = bvh.names.index("Head"), 0
    body = (pos[:, head] - pos[:, hips]) @ up / np.linalg.norm(pos[:, head] - pos[:, hips], axis=1)
    mid = round(1.0 / bvh.frame_time)  # 1 s of 2: half a turn
    assert body[0] > 0.9 and body[-1] > 0.9 and body[mid] < -0.9, body[[0, mid, -1]]
    facing, _ = roll_axis(bvh)  # the roll is about the facing axis: the head stays in the plane across it
    assert np.abs((pos[:, head] - pos[:, hips]) @ facing).max() < 0.25 * np.linalg.norm(pos[0, head] - pos[0, hips])


def test_the_output_is_deterministic_and_the_committed_file_is_current():
    text = cartwheel_bvh(SOURCE.read_text())
    assert text == cartwheel_bvh(SOURCE.read_text())
    assert (EXAMPLES / "cartwheel.bvh").read_text() == text  # python -m tasks.motion.cartwheel rewrites it


def test_read_motion_reads_it(tmp_path):
    from spinup.task import TaskContext
    from tasks.motion.read_motion import ReadMotionParams, read_motion

    read_motion(TaskContext(out=tmp_path), ReadMotionParams(), EXAMPLES / "cartwheel.bvh")
    with np.load(tmp_path / "motion.npz") as z:
        assert z["rotations"].shape[0] == parse_bvh((EXAMPLES / "cartwheel.bvh").read_text()).num_frames
