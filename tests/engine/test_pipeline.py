"""The real pipeline end to end on the tiny preset: one character, one motion, every stage so far."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import EXAMPLES, spinup, statuses

CHAR_TASKS = {"prepare", "contour_mask", "inpaint", "coarse_shape", "cut", "thin", "colorize"}


@pytest.fixture(scope="module")
def job(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("pipe")
    shutil.copytree(EXAMPLES / "characters" / "char1", root / "char1")
    shutil.copy(EXAMPLES / "motions" / "dab.bvh", root / "motion.bvh")
    (root / "job.toml").write_text(
        'preset = "tiny"\n[[characters]]\nname = "char1"\ndrawing = "char1/texture.png"\n'
        'mask = "char1/mask.png"\njoints = "char1/char_cfg.yaml"\n'
        '[[motions]]\nname = "m"\nbvh = "motion.bvh"\n')
    return root


def test_tiny_pipeline_builds_then_caches(job: Path):
    spinup("make", "job.toml", "-j", "2", "--report", "r1.json", cwd=job)
    st = statuses(job / "r1.json")
    assert {t for t, _ in st} == CHAR_TASKS | {"read_motion"} and set(st.values()) == {"ran"}
    spinup("export", "job.toml", "out", cwd=job)
    out = job / "out" / "char1"
    for f in ("prepare/mask.png", "contour_mask/contour_mask.png", "inpaint/inpainted.png", "colorize/mesh.glb",
              "colorize/mesh.ply", "colorize/turntable.png"):
        assert (out / f).stat().st_size > 0, f
    doc = json.loads((out / "prepare" / "joints.json").read_text())
    assert doc["size"] == [128, 128] and doc["estimated"] is False
    spinup("make", "job.toml", "--report", "r2.json", cwd=job)
    assert set(statuses(job / "r2.json").values()) == {"cached"}


def test_changing_only_the_motion_keeps_every_character_task(job: Path):
    spinup("make", "job.toml", cwd=job)
    shutil.copy(EXAMPLES / "motions" / "wave_hello.bvh", job / "motion.bvh")
    spinup("make", "job.toml", "--report", "r3.json", cwd=job)
    st = statuses(job / "r3.json")
    assert {k for k, v in st.items() if v == "ran"} == {("read_motion", "motions/m")}
