"""A clip that leaves the default canvas (a cartwheel) is framed so that no frame is cut (issue 17),
through the engine on the tiny preset; `framing = "fixed"` keeps the old canvas, which cuts it."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES, spinup

from tests.bench.framing import border_counts, touches_border

JOB = ('preset = "tiny"\n[params.retarget]\nfps = 4.0\nend_s = 2.0\n[params.render]\nmax_frames = 9\n{extra}'
       '[[characters]]\nname = "char1"\ndrawing = "char1/texture.png"\nmask = "char1/mask.png"\n'
       'joints = "char1/char_cfg.yaml"\n[[motions]]\nname = "cw"\nbvh = "cw.bvh"\n'
       '[[cameras]]\nname = "front"\n')


@pytest.fixture(scope="module")
def renders(tmp_path_factory) -> dict[str, Path]:
    root = tmp_path_factory.mktemp("framing")
    shutil.copytree(EXAMPLES / "characters" / "char1", root / "char1")
    shutil.copy(EXAMPLES / "motions" / "cartwheel.bvh", root / "cw.bvh")
    out = {}
    for framing in ("fixed", "fit"):
        (root / f"{framing}.toml").write_text(JOB.format(extra=f'framing = "{framing}"\n'))
        spinup("make", f"{framing}.toml", "--until", "render", "-j", "2", cwd=root)
        spinup("export", f"{framing}.toml", framing, cwd=root, check=None)
        out[framing] = root / framing / "char1" / "cw" / "front" / "render"
    return out


def test_the_fixed_canvas_cuts_the_cartwheel(renders):
    touch, count, size, _ = border_counts(renders["fixed"])
    assert count == 9 and touch >= 2 and size == 160


def test_the_fitted_canvas_holds_every_frame_at_the_same_scale(renders):
    touch, count, size, _ = border_counts(renders["fit"])
    assert count == 9 and touch == 0 and 160 < size <= 3 * 128
    cam = json.loads((renders["fit"] / "frames.json").read_text())["camera"]
    assert cam["framing"] == "fit" and np.ptp(np.array(cam["centres"]), axis=0).max() == 0
    # same pixel scale: the rest-pose x / R across the body spans as many pixels in both renders
    import cv2

    def width(render):
        pos = cv2.imread(str(render / "0000_pos.png"), cv2.IMREAD_UNCHANGED)[..., ::-1]
        m = pos[..., 2] > 0
        return np.ptp(pos[..., 0][m].astype(float)) / 65535 * 128, m.sum()

    (w0, a0), (w1, a1) = width(renders["fixed"]), width(renders["fit"])
    assert abs(w0 - w1) < 1.0 and abs(a0 - a1) <= 0.02 * a0


def test_framing_shift_says_where_the_fitted_camera_moved_the_character(renders):
    import cv2

    from tasks.common.frames import read_index
    from tasks.render.framing import framing_shift

    def centroid(render, i):
        m = cv2.imread(str(render / f"{i:04d}_color.png"), cv2.IMREAD_UNCHANGED)[..., 3] > 0
        ys, xs = np.nonzero(m)
        return np.array([xs.mean(), ys.mean()]), m

    fixed, fit = read_index(renders["fixed"]), read_index(renders["fit"])
    assert np.abs(framing_shift(fixed, 128, fixed["size"])).max() == 0
    shift = framing_shift(fit, 128, fixed["size"])
    compared = 0
    for i in range(fixed["count"]):
        (a, ma), (b, _) = centroid(renders["fixed"], i), centroid(renders["fit"], i)
        if not touches_border(ma):  # a cut frame's centroid is not the character's
            np.testing.assert_allclose(b - a, shift[i], atol=0.6)
            compared += 1
    assert compared >= 3 and np.abs(shift).max() > 5


def test_rendering_a_clip_in_chunks_gives_the_per_frame_renders(renders):
    """bpy_render.render_frames (one animation render per chunk) matches render() frame by frame."""
    char = renders["fit"].parents[2]
    got = _blender(f"""
import json, numpy as np
from pathlib import Path
from tasks.render.render import build_scene
from tasks.blender import bpy_render
d = Path({str(char)!r})
scene, _, cam, doc = build_scene(d / "rig", d / "colorize", d / "cw" / "retarget", 1.25)
side = doc["side"]; size = 2 * round(side * 0.625)
bpy_render.resize(scene, size)
views = [(40.0 * i, 10.0, (side / 2 + 3 * i, side / 2, 0.0)) for i in range(5)]
old = []
for i, v in enumerate(views):
    scene.frame_set(i)
    dist = bpy_render.place_camera(cam, size, *v)
    old.append((bpy_render.render(scene), dist))
new = list(bpy_render.render_frames(scene, cam, list(range(5)), views, size, chunk=2))
same = [bool(np.array_equal(getattr(a, f), getattr(b, f))) and da == db
        for (a, da), (b, db) in zip(old, new) for f in ("color", "mask", "pos", "distance", "rest_z")]
print(json.dumps({{"same": same, "n": len(new), "span": [scene.frame_start, scene.frame_end]}}))
""")
    assert got["n"] == 5 and all(got["same"]) and len(got["same"]) == 25
    assert got["span"][0] == 0  # the scene's frame range is restored afterwards


def _blender(code: str) -> dict:
    """Run `code` (which prints one JSON line last) in a fresh interpreter: one Blender session."""
    import subprocess
    import sys

    from conftest import ROOT

    p = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr[-2000:]
    return json.loads(p.stdout.strip().splitlines()[-1])


def test_the_framings_view_axes_are_the_cameras():
    """tasks.render.framing.view_axes describes the camera bpy_render.place_camera sets up."""
    got = _blender("""
import json, bpy
from tasks.blender import bpy_render
cam = bpy.data.objects.new("c", bpy.data.cameras.new("c"))
out = []
for az, el in ((0, 0), (37, 0), (90, 20), (200, -30), (-135, 45)):
    bpy_render.place_camera(cam, 300.0, az, el, (10.0, 20.0, 30.0))
    m = cam.matrix_basis
    out.append([az, el, [list(m.col[k][:3]) for k in range(3)], list(m.col[3][:3])])
print(json.dumps(out))
""")
    from tasks.render.framing import view_axes

    for az, el, cols, loc in got:
        ax = view_axes(az, el)
        np.testing.assert_allclose(np.array(cols), ax, atol=1e-5)  # camera x, y, z = right, up, direction
        np.testing.assert_allclose(np.array(loc), np.array([10.0, 20.0, 30.0]) + 600.0 * ax[2], atol=1e-3)
