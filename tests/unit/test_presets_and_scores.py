"""Presets validate against their tasks; the style scores behave on frames with known answers."""

from __future__ import annotations

import numpy as np
import pytest

from spinup.task import get_task
from tasks.common.frames import Frame, write_frame, write_index
from tasks.common.scores import masked_scores
from tasks.evaluation.style_scores import flicker
from workflows.presets import PRESETS

pytestmark = pytest.mark.usefixtures("catalog")  # get_task by name: register the catalog here


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_validates(preset):
    for task, fields in PRESETS[preset].items():
        get_task(task).params(**fields)


def test_paper_preset_is_the_authors_configuration():
    from tasks.style.train_outline import PAPER_OUTLINE
    from tasks.style.train_texture import PAPER_TEXTURE

    assert PRESETS["paper"]["train_texture"] == PAPER_TEXTURE and PRESETS["paper"]["train_outline"] == PAPER_OUTLINE
    assert PRESETS["paper"]["render"]["edges"] == "depth_canny"


def _clip(tmp_path, shift_colour: int):
    import cv2

    r = 32
    yy, xx = np.mgrid[0:r, 0:r]
    mask = (xx - 16) ** 2 + (yy - 16) ** 2 < 100
    pos = np.dstack([(xx + 0.5) / r, (r - yy - 0.5) / r]).astype(np.float32)
    frames, styl = tmp_path / "frames", tmp_path / "styl" / "frames"
    frames.mkdir()
    styl.mkdir(parents=True)
    for i in range(3):
        color = np.full((r, r, 3), 100, np.uint8)
        write_frame(frames, i, Frame(color, mask, pos, mask, mask.astype(np.float32)), 1.0)
        out = np.full((r, r, 3), 100 + shift_colour * (i % 2), np.uint8)
        cv2.imwrite(str(styl / f"{i:04d}_stylized.png"), out)
    write_index(frames, 3, r, 10.0)
    return frames, tmp_path / "styl"


def test_flicker_is_zero_for_a_steady_clip_and_measures_a_blinking_one(tmp_path):
    frames, styl = _clip(tmp_path, 0)
    assert flicker(frames, styl) == {"plain": 0.0, "stylized": 0.0, "pairs": 2}
    (tmp_path / "b").mkdir()
    frames, styl = _clip(tmp_path / "b", 30)
    assert flicker(frames, styl)["stylized"] == pytest.approx(30.0)


def test_masked_scores():
    rng = np.random.default_rng(0)
    a = rng.integers(0, 255, (40, 40, 3), dtype=np.uint8)
    m = np.zeros((40, 40), bool)
    m[10:30, 10:30] = True
    same = masked_scores(a, a, m)
    assert same["psnr"] > 100 and same["ssim"] == pytest.approx(1.0)
    b = a.copy()
    b[~m] = 0  # changes outside the mask barely matter
    worse = masked_scores(np.clip(a.astype(int) + 20, 0, 255).astype(np.uint8), a, m)
    assert masked_scores(b, a, m)["psnr"] > 100 and worse["psnr"] < 25
