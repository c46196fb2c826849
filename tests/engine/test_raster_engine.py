"""The CPU renderer (`engine = "raster"`: numpy skinning + numba z-buffer, issue 18) gives Blender's
frames: the same mask, colour to one 8-bit level, G_pos and depth to half-float precision, and the
same framing; its skinning is Blender's armature deformation."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, spinup

JOB = ('preset = "tiny"\n[params.retarget]\nfps = 4.0\nend_s = 2.0\n[params.render]\nmax_frames = 6\n'
       'engine = "{engine}"\n'
       '[[characters]]\nname = "char1"\ndrawing = "char1/texture.png"\nmask = "char1/mask.png"\n'
       'joints = "char1/char_cfg.yaml"\n[[motions]]\nname = "cw"\nbvh = "cw.bvh"\n'
       '[[cameras]]\nname = "front"\n[[cameras]]\nname = "high"\norbit = true\nelevation = 25.0\n')
CAMERAS = ("front", "high")


@pytest.fixture(scope="module")
def renders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("raster")
    shutil.copytree(EXAMPLES / "characters" / "char1", root / "char1")
    shutil.copy(EXAMPLES / "motions" / "cartwheel.bvh", root / "cw.bvh")
    for engine in ("blender", "raster"):
        (root / f"{engine}.toml").write_text(JOB.format(engine=engine))
        spinup("make", f"{engine}.toml", "--until", "render", "-j", "2", cwd=root)
        spinup("export", f"{engine}.toml", engine, cwd=root, check=None)
    return {e: root / e / "char1" for e in ("blender", "raster")}


@pytest.mark.parametrize("camera", CAMERAS)
def test_raster_frames_are_blenders(renders, camera):
    from tasks.common.frames import read_frame, read_index

    a_dir, b_dir = (renders[e] / "cw" / camera / "render" for e in ("raster", "blender"))
    ia, ib = read_index(a_dir), read_index(b_dir)
    assert ia["count"] == ib["count"] == 6 and ia["size"] == ib["size"] and ia["camera"] == ib["camera"]
    for i in range(ia["count"]):
        a, b = read_frame(a_dir, i, ia["depth_scale"]), read_frame(b_dir, i, ib["depth_scale"])
        assert (a.mask ^ b.mask).sum() <= max(2, 0.001 * b.mask.sum()), i
        both = a.mask & b.mask
        dc = np.abs(a.color.astype(int) - b.color.astype(int))[both].max(1)
        assert np.mean(dc <= 1) >= 0.9995 and np.mean(dc == 0) >= 0.75, i
        dp = np.abs(a.pos - b.pos)[both].max(1)
        assert np.quantile(dp, 0.99) <= 1.2e-3, i  # half-float steps of Blender's EXR
        dz = np.abs(a.depth - b.depth)[both]
        assert np.median(dz) <= 0.01 and np.quantile(dz, 0.99) <= 0.05, i
        assert (a.edge ^ b.edge).sum() <= max(3, 0.01 * b.edge.sum()), i


def test_the_skinning_is_blenders_armature(renders):
    from tests.engine.test_framing_clip import _blender

    d = renders["raster"]
    got = _blender(f"""
import json, numpy as np
from pathlib import Path
from tasks.render.render import build_scene, load_character
from tasks.blender import bpy_render
from tasks.motion.skinning import Skin, bone_transforms
d = Path({str(d)!r})
scene, _, _, doc = build_scene(d / "rig", d / "colorize", d / "cw" / "retarget", 1.25)
_, verts, _, _, (idx, wt) = load_character(d / "rig", d / "colorize")
z = np.load(d / "cw" / "retarget" / "animation.npz")
skin, ob, err = Skin(verts, idx, wt), scene.objects["character"], []
for f in range(scene.frame_start, scene.frame_end + 1):
    scene.frame_set(f)
    mine = skin.pose(bone_transforms(doc["bones"], z["world"][f], z["hips"][f]))
    err.append(float(np.abs(mine - bpy_render.evaluated_vertices(ob)).max()))
moved = float(np.abs(mine - verts).max())
print(json.dumps({{"err": err, "moved": moved}}))
""")
    assert len(got["err"]) >= 8 and max(got["err"]) < 2e-3  # pixels; Blender deforms in float32
    assert got["moved"] > 20  # a cartwheel: the comparison is not of rest poses


def test_an_animation_without_world_rotations_is_refused_in_one_line(renders, tmp_path):
    from spinup.errors import InputError
    from spinup.task import TaskContext
    from tasks.render.render import RenderParams, render

    d = renders["raster"]
    z = dict(np.load(d / "cw" / "retarget" / "animation.npz"))
    (tmp_path / "anim").mkdir()
    np.savez(tmp_path / "anim" / "animation.npz", **{k: v for k, v in z.items() if k != "hips"})
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError, match="animation.npz has no hips; expected retarget's output"):
        render(TaskContext(out=tmp_path / "out"), RenderParams(), d / "colorize", d / "rig", tmp_path / "anim")
    assert not any((tmp_path / "out").iterdir())
