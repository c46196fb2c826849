"""The real pipeline end to end on the tiny preset: one character, one motion, every stage so far."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import EXAMPLES, assert_consistent, spinup, statuses, tiny_job

from tasks.common.frames import read_frame
from tasks.common.raster import read_prepared, read_rgba


def masked_psnr(a, b, mask) -> float:
    """PSNR (dB) of two (R, R, 3) uint8 images over the (R, R) bool mask."""
    import numpy as np

    err = ((a.astype(float) - b.astype(float))[mask] ** 2).mean()
    return float(10 * np.log10(255.0 ** 2 / max(err, 1e-9)))

CHAR_TASKS = {"prepare", "contour_mask", "inpaint", "coarse_shape", "cut", "thin", "colorize", "rig", "keyframe",
              "train_texture", "train_outline", "outline_stroke"}
MOTION_TASKS = {"read_motion", "retarget", "render", "stylize", "encode"}


@pytest.fixture(scope="module")
def job(tmp_path_factory) -> Path:
    """The tiny job, built once into a fresh store (its report: first.json); each test leaves it as it found it."""
    root = tiny_job(tmp_path_factory.mktemp("pipe"))
    spinup("make", "job.toml", "-j", "2", "--report", "first.json", cwd=root)
    return root


def test_tiny_pipeline_builds_then_caches(job: Path):
    st = statuses(job / "first.json")
    assert {t for t, _ in st} == CHAR_TASKS | MOTION_TASKS and set(st.values()) == {"ran"}
    spinup("export", "job.toml", "out", cwd=job)
    out = job / "out" / "char1"
    for f in ("prepare/mask.png", "contour_mask/contour_mask.png", "inpaint/inpainted.png", "colorize/mesh.glb",
              "colorize/mesh.ply", "colorize/turntable.png"):
        assert (out / f).stat().st_size > 0, f
    doc = json.loads((out / "prepare" / "joints.json").read_text())
    assert doc["size"] == [128, 128] and doc["estimated"] is False
    assert json.loads((out / "keyframe" / "keyframe.json").read_text())["mask_iou"] >= 0.98
    import numpy as np

    score = json.loads((out / "m" / "retarget" / "consistency.json").read_text())
    assert score["table"] == "fair"
    assert_consistent(score, len(np.load(out / "m" / "retarget" / "animation.npz")["times"]))
    frames = json.loads((out / "m" / "front" / "render" / "frames.json").read_text())
    assert frames["count"] == 6 and frames["size"] == 160  # the canvas leaves a margin for raised arms
    assert (out / "m" / "front" / "render" / "preview.gif").stat().st_size > 0
    for f in ("animation.gif", "animation.mp4", "strip.gif", "png/0005.png"):
        assert (out / "m" / "front" / "encode" / f).stat().st_size > 0, f
    for f in ("char1/m/front.gif", "char1/m/front.mp4", "char1/m/strips/front.gif"):
        assert (job / "out" / "animations" / f).stat().st_size > 0, f
    # even the tiny preset's few training steps bring the rest-pose frame closer to the drawing
    drawing, mask = read_prepared(out / "prepare")
    plain = read_frame(out / "keyframe", 0).color
    styled = read_rgba(out / "stylize" / "frames" / "0000_stylized.png", "stylized")[0]
    assert masked_psnr(styled, drawing, mask) > masked_psnr(plain, drawing, mask) + 0.5
    spinup("make", "job.toml", "--report", "r2.json", cwd=job)
    assert set(statuses(job / "r2.json").values()) == {"cached"}


def test_changing_only_the_motion_keeps_every_character_task(job: Path):
    spinup("make", "job.toml", cwd=job)
    shutil.copy(EXAMPLES / "motions" / "wave_hello.bvh", job / "motion.bvh")
    try:
        spinup("make", "job.toml", "--report", "r3.json", cwd=job)
    finally:
        shutil.copy(EXAMPLES / "motions" / "dab.bvh", job / "motion.bvh")  # the job as the fixture made it
    st = statuses(job / "r3.json")
    assert {k for k, v in st.items() if v == "ran"} == {
        ("read_motion", "motions/m"), ("retarget", "char1/m"), ("render", "char1/m/front"),
        ("stylize", "char1/m/front"), ("encode", "char1/m/front")}
