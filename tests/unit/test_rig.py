"""Rig stage invariants without Blender: joint lifting, weight limiting, the bone-heat fallback."""

from __future__ import annotations

import numpy as np
import pytest

import tasks.blender.bpy_scene
from tasks.motion.rig import BONES, RigParams, biharmonic_weights, bone_layout, lift_joints, limit_influences, skin


def capsule(n: int = 24, rings: int = 30, length: float = 200.0, radius: float = 20.0):
    """A closed tube along y: (N, 3) verts, (M, 3) faces."""
    t = np.linspace(0, 2 * np.pi, n, endpoint=False)
    ys = np.linspace(0, length, rings)
    v = np.array([[radius * np.cos(a), y, radius * np.sin(a)] for y in ys for a in t])
    v = np.vstack([v, [[0, -radius / 2, 0], [0, length + radius / 2, 0]]])
    f = []
    for r in range(rings - 1):
        for k in range(n):
            a, b, c, d = r * n + k, r * n + (k + 1) % n, (r + 1) * n + k, (r + 1) * n + (k + 1) % n
            f += [[a, c, b], [b, c, d]]
    bot, top = len(v) - 2, len(v) - 1
    f += [[bot, k, (k + 1) % n] for k in range(n)]
    f += [[top, (rings - 1) * n + (k + 1) % n, (rings - 1) * n + k] for k in range(n)]
    return v, np.array(f)


def two_bones():
    return [{"name": "A", "parent": None, "head": [0, 0, 0], "tail": [0, 100, 0]},
            {"name": "B", "parent": "A", "head": [0, 100, 0], "tail": [0, 200, 0]}]


def test_limit_influences_keeps_four_normalised_weights():
    rng = np.random.default_rng(0)
    w = rng.random((50, 9))
    idx, top = limit_influences(w)
    assert idx.shape == top.shape == (50, 4)
    assert np.allclose(top.sum(1), 1) and (top >= 0).all()
    assert (np.take_along_axis(w, idx, 1).min(1) >= np.sort(w, 1)[:, -4]).all()
    with pytest.raises(ValueError):
        limit_influences(np.zeros((2, 3)))


def test_biharmonic_weights_follow_the_nearest_bone():
    v, f = capsule()
    w = biharmonic_weights(v, f, two_bones())
    assert (w >= 0).all() and np.allclose(w.sum(1), 1)
    low, high = v[:, 1] < 60, v[:, 1] > 140
    assert w[low, 0].mean() > 0.8 and w[high, 1].mean() > 0.8


def test_bone_heat_failure_falls_back_for_the_unweighted_vertices(monkeypatch):
    v, f = capsule()
    heat = np.zeros((len(v), 2))
    heat[v[:, 1] < 100, 0] = 1.0  # bone heat "failed to find a solution" for the upper half
    monkeypatch.setattr(tasks.blender.bpy_scene, "auto_weights", lambda *a: (heat.copy(), "failed to find solution"))
    idx, wt, used, missed = skin(v, f, two_bones(), None, None, "bone-heat")
    assert missed == int((v[:, 1] >= 100).sum()) and "biharmonic" in used and "failed" in used
    assert np.allclose(wt.sum(1), 1) and (wt >= 0).all()
    top = idx[np.arange(len(v)), wt.argmax(1)]
    assert (top[v[:, 1] > 150] == 1).all() and (top[v[:, 1] < 90] == 0).all()


def test_joints_lift_to_the_middle_of_the_mesh_and_snap_inside():
    side = 64
    zf = np.full((side, side), np.nan)
    zb = np.full((side, side), np.nan)
    zf[10:50, 20:40], zb[10:50, 20:40] = 8.0, -4.0
    j = lift_joints(np.array([[30.0, 30.0], [5.0, 30.0]]), zf, zb)
    assert j[0].tolist() == [30.5, side - 30.5, 2.0]
    assert j[1][0] == 20.5 and j[1][2] == 2.0  # off the mesh: moved to the nearest covered pixel


def test_bone_layout_names_and_head_reaches_the_top():
    side = 128
    covered = np.zeros((side, side), bool)
    covered[10:120, 40:90] = True
    zf = np.where(covered, 5.0, np.nan)

    def p(x, y):
        return np.array([x + 0.5, side - y - 0.5, 0.0])
    j3 = {"root": p(64, 70), "hip": p(64, 70), "torso": p(64, 45), "neck": p(64, 30),
          "left_shoulder": p(74, 40), "left_elbow": p(80, 55), "left_hand": p(84, 68),
          "right_shoulder": p(54, 40), "right_elbow": p(48, 55), "right_hand": p(44, 68),
          "left_hip": p(70, 75), "left_knee": p(72, 95), "left_foot": p(72, 115),
          "right_hip": p(58, 75), "right_knee": p(56, 95), "right_foot": p(56, 115)}
    bones = bone_layout(j3, covered, zf, RigParams())
    assert [b["name"] for b in bones] == list(BONES)
    head = next(b for b in bones if b["name"] == "Head")
    assert side - head["tail"][1] < 16  # within the head margin of the top row (10) of the mask
    foot = next(b for b in bones if b["name"] == "LeftFoot")
    assert foot["tail"][2] > foot["head"][2]  # feet point at the viewer
