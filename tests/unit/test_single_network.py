"""The single-network variant (two stages vs one net, §3.4): train_outline `source = "render"`, stylize alone."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_style_net import FAST, toy, write_toy

from spinup.errors import InputError
from spinup.task import TaskContext

pytestmark = pytest.mark.usefixtures("one_torch_thread")


@pytest.fixture
def cpu(monkeypatch):
    monkeypatch.setenv("SPINUP_DEVICE", "cpu")
    monkeypatch.setenv("SPINUP_THREADS", "1")


def test_one_net_trains_on_the_render_and_stylizes_alone(tmp_path, cpu):
    from tasks.common.raster import read_rgba
    from tasks.style.stylize import StylizeParams, stylize
    from tasks.style.train_outline import TrainOutlineParams, train_outline

    t = toy(64)
    d = write_toy(tmp_path, t, frames=3)
    net, styl = tmp_path / "net", tmp_path / "styl"
    net.mkdir()
    styl.mkdir()
    train_outline(TaskContext(out=net), TrainOutlineParams(**FAST, source="render"), d["keyframe"], d["prepared"], None)
    rep = json.loads((net / "train.json").read_text())
    assert rep["source"] == "render" and rep["steps"] >= 1
    stylize(TaskContext(out=styl), StylizeParams(batch=2), d["frames"], None, net)
    assert json.loads((styl / "stylized.json").read_text()) == {"count": 3, "size": 64, "fps": 12.0}
    o, alpha = read_rgba(styl / "frames" / "0002_stylized.png", "o")
    assert o.shape == (64, 64, 3) and alpha is not None
    tex, _ = read_rgba(styl / "frames" / "0000_texture.png", "t")
    assert np.array_equal(tex, t["color"])  # no U_texture: O' is F itself


def test_the_texture_input_must_match_the_source(tmp_path, cpu):
    from tasks.style.stylize import StylizeParams, stylize
    from tasks.style.train_outline import TrainOutlineParams, train_outline

    t = toy(64)
    d = write_toy(tmp_path, t)
    (tmp_path / "o").mkdir()
    with pytest.raises(InputError, match="texture: missing"):
        train_outline(TaskContext(out=tmp_path / "o"), TrainOutlineParams(**FAST), d["keyframe"], d["prepared"], None)
    with pytest.raises(InputError, match="texture: given"):
        train_outline(TaskContext(out=tmp_path / "o"), TrainOutlineParams(**FAST, source="render"), d["keyframe"],
                      d["prepared"], d["inpainted"])
    (tmp_path / "n").mkdir()
    (tmp_path / "n" / "train.json").write_text('{"steps": 1}')  # a two-stage U_outline's report
    with pytest.raises(InputError, match="texture: missing"):
        stylize(TaskContext(out=tmp_path / "s"), StylizeParams(), d["frames"], None, tmp_path / "n")
