"""Rig, retarget and render (issue 5) through the engine on the tiny preset: invariants and round trips."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, ROOT, assert_consistent, spinup


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("rig")
    shutil.copytree(EXAMPLES / "characters" / "char2", root / "char2")
    shutil.copy(EXAMPLES / "motions" / "jumping_jacks.bvh", root / "jj.bvh")
    (root / "job.toml").write_text(
        'preset = "tiny"\n[[characters]]\nname = "char2"\ndrawing = "char2/texture.png"\n'
        'mask = "char2/mask.png"\njoints = "char2/char_cfg.yaml"\n'
        '[[motions]]\nname = "jj"\nbvh = "jj.bvh"\n'
        '[[cameras]]\nname = "front"\n[[cameras]]\nname = "spin"\norbit = true\n'
        '[[cameras]]\nname = "side"\nazimuth = 90\nelevation = 20\n')
    spinup("make", "job.toml", "-j", "2", cwd=root)
    spinup("export", "job.toml", "out", cwd=root)
    return root / "out" / "char2"


def blender(code: str) -> dict:
    """Run `code` (which prints one JSON line last) in a fresh interpreter: one Blender session per call."""
    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_skin_weights_cover_every_vertex_with_at_most_four_influences(built: Path):
    z = np.load(built / "rig" / "weights.npz")
    idx, w = z["index"], z["weight"]
    assert idx.shape == w.shape and idx.shape[1] == 4
    assert (w >= 0).all() and np.allclose(w.sum(1), 1.0, atol=1e-9)
    doc = json.loads((built / "rig" / "rig.json").read_text())
    assert len(doc["bones"]) == 22 and idx.max() < 22
    # every bone drives part of the mesh: bone heat (or its fallback) reached each one
    names = [b["name"] for b in doc["bones"]]
    dominant = {names[i] for i in np.unique(idx[w > 0.5])}
    assert dominant >= {"Spine", "Head", "LeftArm", "LeftForeArm", "RightArm", "RightForeArm", "LeftUpLeg", "LeftLeg",
                        "RightUpLeg", "RightLeg"}


@pytest.mark.parametrize("fmt", ["glb", "fbx"])
def test_rest_rig_reimports_with_the_same_bones_and_weights(built: Path, fmt: str):
    from scipy.spatial import cKDTree

    from tasks.common.mesh_io import read_ply

    got = blender(
        "import json, bpy; from pathlib import Path; from tasks.blender.bpy_scene import import_rig\n"
        f"d = import_rig(Path({str(built / 'rig' / ('rig.' + fmt))!r}))\n"
        "ob = next(o for o in bpy.context.scene.objects if o.type == 'MESH' and len(o.vertex_groups))\n"
        "co = [list(ob.matrix_world @ v.co) for v in ob.data.vertices]\n"
        "print(json.dumps({'bones': d['bones'], 'w': d['weights'].tolist(), 'co': co}))")
    doc = json.loads((built / "rig" / "rig.json").read_text())
    names = [b["name"] for b in doc["bones"]]
    assert got["bones"] == names
    z = np.load(built / "rig" / "weights.npz")
    dense = np.zeros((len(z["index"]), len(names)))
    np.put_along_axis(dense, z["index"], z["weight"], 1)
    verts = read_ply(built / "colorize" / "mesh.ply")[0]  # the mesh rig skinned, in weights.npz's vertex order
    back, co = np.asarray(got["w"]), np.asarray(got["co"])
    assert back.shape == dense.shape and co.shape == verts.shape
    # the importer may reorder vertices: match each one to the skinned mesh by world position, one to one
    dist, src = cKDTree(verts).query(co)
    assert dist.max() < 1e-2 and len(np.unique(src)) == len(src), (dist.max(), len(np.unique(src)))
    err = np.abs(back - dense[src]).max(1)  # per vertex, every bone
    assert err.max() < 2e-3, (int(err.argmax()), err.max(), int((err >= 2e-3).sum()))


@pytest.mark.parametrize("fmt", ["glb", "fbx"])
def test_animated_export_carries_the_clip(built: Path, fmt: str):
    anim = np.load(built / "jj" / "retarget" / "animation.npz")
    got = blender(
        "import json; from pathlib import Path; from tasks.blender.bpy_scene import import_rig\n"
        f"d = import_rig(Path({str(built / 'jj' / 'retarget' / ('animated.' + fmt))!r}))\n"
        "print(json.dumps({'seconds': d['seconds'], 'bones': len(d['bones'])}))")
    clip = float(anim["times"][-1] - anim["times"][0])
    assert got["bones"] == 22 and got["seconds"] == pytest.approx(clip, abs=0.05)


def test_blender_evaluated_pose_matches_the_source_directions(built: Path):
    score = json.loads((built / "jj" / "retarget" / "consistency.json").read_text())
    assert score["table"] == "cmu_animated_drawings"
    assert_consistent(score, len(np.load(built / "jj" / "retarget" / "animation.npz")["times"]))


def test_keyframe_is_pixel_aligned_with_the_drawing(built: Path):
    from tasks.common.frames import read_frame
    from tasks.common.raster import read_prepared

    assert json.loads((built / "keyframe" / "keyframe.json").read_text())["mask_iou"] >= 0.98
    f = read_frame(built / "keyframe", 0)
    rgb, mask = read_prepared(built / "prepare")
    inner = mask & f.mask
    # flat vertex colours from the contour-free drawing: close to it away from the lines
    inp = np.asarray(__import__("cv2").imread(str(built / "inpaint" / "inpainted.png"))[..., ::-1], float)
    assert np.abs(f.color[inner].astype(float) - inp[inner]).mean() < 20
    # the positional hint is the rest-pose x / R, y / R of the visible surface
    rows, cols = np.nonzero(inner)
    R = mask.shape[0]
    assert np.abs(f.pos[rows, cols, 0] - (cols + 0.5) / R).max() < 2.5 / R
    assert np.abs(f.pos[rows, cols, 1] - (R - rows - 0.5) / R).max() < 2.5 / R


def test_cameras_frame_the_clip_and_edges_follow_the_silhouette(built: Path):
    from tasks.common.frames import read_frame, read_index

    front, spin, side = (built / "jj" / c / "render" for c in ("front", "spin", "side"))
    for d in (front, spin, side):
        idx = read_index(d)
        assert idx["count"] == 6 and idx["size"] == 160 and (d / "preview.gif").stat().st_size > 0
    f0, f3, s3, v0 = read_frame(front, 0), read_frame(front, 3), read_frame(spin, 3), read_frame(side, 0)
    # half-way round the orbit the camera sees the front view mirrored about the canvas centre
    back = s3.mask[:, ::-1]
    assert (back & f3.mask).sum() / (back | f3.mask).sum() > 0.85
    # from the side the character is much narrower than from the front
    width = lambda f: np.ptp(np.nonzero(f.mask.any(0))[0])  # noqa: E731
    assert width(v0) < 0.75 * width(f0)
    import cv2

    rim = f0.mask & ~cv2.erode(f0.mask.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    near = cv2.dilate(f0.edge.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert near[rim].mean() > 0.9  # the outline is an edge
    assert (f0.depth[f0.mask] > 0).all() and (f0.depth[~f0.mask] == 0).all()


def test_bpy_imports_after_pymeshlab_in_one_process():
    code = ("from tasks.blender.library_preload import share_native_libraries; share_native_libraries()\n"
            "import pymeshlab, bpy; print('{\"ok\": true}')")
    assert blender(code)["ok"]
