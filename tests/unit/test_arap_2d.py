"""The 2D ARAP baseline (tasks.baseline): the mask's mesh, rigid moves of its handles, the task end to end."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.baseline.arap_2d import Arap2dParams, arap_2d, deform, paint
from tasks.baseline.triangulate import flipped, triangulate_mask
from tasks.common.raster import write_png

HANDLES = np.array([[90.0, 120.0], [210.0, 120.0]])


def rectangle(shape=(300, 300)) -> np.ndarray:
    m = np.zeros(shape, bool)
    m[100:141, 50:251] = True
    return m


@pytest.fixture(scope="module")
def mesh():
    return triangulate_mask(rectangle(), HANDLES, spacing=10.0, step=5.0, simplify=1.0)


def test_the_mesh_covers_the_mask_with_handles_as_vertices(mesh):
    v = mesh.verts
    assert v[:, 0].min() >= 48.5 and v[:, 0].max() <= 251.5 and v[:, 1].min() >= 98.5 and v[:, 1].max() <= 141.5
    assert not flipped(v, mesh.faces).any()
    assert np.allclose(v[mesh.handles], HANDLES)
    area = 0.5 * np.abs(np.cross(v[mesh.faces[:, 1]] - v[mesh.faces[:, 0]], v[mesh.faces[:, 2]] - v[mesh.faces[:, 0]])).sum()
    assert area == pytest.approx(202 * 42, rel=0.01)  # the outline runs through the centres of the pixels around it


def test_moving_both_handles_alike_translates_the_region(mesh):
    shift = np.array([15.0, -10.0])
    got = deform(mesh, (HANDLES + shift)[None], iterations=20)[0]
    assert np.abs(got - (mesh.verts + shift)).max() < 1e-6


def test_turning_one_handle_about_the_other_rotates_the_region_rigidly(mesh):
    def turned(deg):
        a = math.radians(deg)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        return rot, HANDLES[0] + (HANDLES - HANDLES[0]) @ rot.T

    steps = np.linspace(0, 40, 9)[1:]  # a clip: each frame starts from the last
    got = deform(mesh, np.stack([turned(d)[1] for d in steps]), iterations=100)[-1]
    rot, _ = turned(40)
    want = HANDLES[0] + (mesh.verts - HANDLES[0]) @ rot.T
    assert np.abs(got - want).max() < 0.5
    assert not flipped(got, mesh.faces).any()
    drawing = np.full((300, 300, 3), 200, np.uint8)
    rgba = paint(drawing, rectangle(), mesh, got, np.zeros(len(got)), 400, 50.0)
    assert got.min() + 50 >= 0 and got.max() + 50 < 400  # the mesh stays inside the frame
    assert (rgba[..., 3] > 0).sum() == pytest.approx(rectangle().sum(), rel=0.04)


@pytest.mark.parametrize("mask", [np.zeros((64, 64), bool), np.pad(np.ones((1, 40), bool), 10),
                                  np.pad(np.ones((3, 3), bool), 20)], ids=["empty", "line", "speck"])
def test_a_degenerate_mask_is_a_one_line_input_error(mask):
    with pytest.raises(InputError) as e:
        triangulate_mask(mask, np.array([[20.0, 10.0], [30.0, 10.0]]), 10.0, 5.0, 1.0)
    assert "\n" not in str(e.value) and str(e.value).startswith("arap_2d:")


def write_inputs(root, turn_deg: float):
    """A 128-px rectangle 'drawing', a two-bone tree rig along it and a clip turning the second bone."""
    side = 128
    mask = np.zeros((side, side), bool)
    mask[56:73, 24:105] = True
    prep, rig, anim = (root / n for n in ("prepared", "rig", "anim"))
    for d in (prep, rig, anim):
        d.mkdir()
    drawing = np.full((side, side, 3), 255, np.uint8)
    drawing[mask] = (90, 140, 200)
    write_png(prep / "drawing.png", drawing)
    write_png(prep / "mask.png", mask)
    joints = {"root": [40.0, 64.0], "tip": [90.0, 64.0]}
    (prep / "joints.json").write_text(json.dumps({"joints": joints, "tree": True, "size": [side, side]}))

    def world(p):  # pixel -> world (tasks.common.mesh_io)
        return [p[0] + 0.5, side - p[1] - 0.5, 0.0]

    bones = [{"name": "root", "parent": None, "head": world(joints["root"]), "tail": world([40.0, 54.0])},
             {"name": "tip", "parent": "root", "head": world(joints["root"]), "tail": world(joints["tip"])}]
    (rig / "rig.json").write_text(json.dumps({"format": "spinup.rig/1", "side": side, "tree": True, "bones": bones}))
    frames = 6
    q = np.zeros((frames, 2, 4))
    q[..., 0] = 1.0
    a = np.radians(np.linspace(0, turn_deg, frames)) / 2  # about +z, towards the camera: counter-clockwise on screen
    q[:, 1, 0], q[:, 1, 3] = np.cos(a), np.sin(a)
    np.savez(anim / "animation.npz", world=q, hips=np.tile(bones[0]["head"], (frames, 1)), fps=np.float64(12))
    return prep, rig, anim, mask


def test_the_task_writes_frames_aligned_with_the_render_canvas(tmp_path):
    prep, rig, anim, mask = write_inputs(tmp_path, 30.0)
    out = tmp_path / "out"
    out.mkdir()
    arap_2d(TaskContext(out=out), Arap2dParams(), prepared=prep, rig=rig, animation=anim)
    index = json.loads((out / "frames.json").read_text())
    assert index["count"] == 6 and index["size"] == 160  # the render's canvas: 1.25 x the drawing
    import cv2

    first = cv2.imread(str(out / "0000_color.png"), cv2.IMREAD_UNCHANGED)[..., 3] > 127
    assert np.array_equal(first[16:144, 16:144], mask) or (first[16:144, 16:144] ^ mask).sum() < 0.03 * mask.sum()
    z = np.load(out / "arap.npz")
    tip = z["targets"][-1][list(z["handle_names"]).index("tip")]
    a = math.radians(30)
    assert tip == pytest.approx([16 + 40 + 50 * math.cos(a), 16 + 64 - 50 * math.sin(a)], abs=1e-6)
    stats = json.loads((out / "arap.json").read_text())
    assert stats["handle_residual_px_max"] < 1e-6 and stats["flipped_triangles_max"] == 0
    assert (out / "png" / "0005.png").is_file() and (out / "rest.png").is_file()


def test_an_empty_mask_fails_the_task_in_one_line(tmp_path):
    prep, rig, anim, _ = write_inputs(tmp_path, 10.0)
    write_png(prep / "mask.png", np.zeros((128, 128), bool))
    with pytest.raises(InputError) as e:
        arap_2d(TaskContext(out=tmp_path), Arap2dParams(), prepared=prep, rig=rig, animation=anim)
    assert "\n" not in str(e.value)
