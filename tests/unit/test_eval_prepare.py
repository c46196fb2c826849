"""`spinup eval prepare`'s scoring: one real drawing and one synthetic photo, every method scored."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.task import TaskContext
from tasks.evaluation.eval_prepare import JOINT_METHODS, SEG_METHODS, EvalPrepareParams, score_prepare, summarise
from tasks.evaluation.prepare_scores import paper_ring_share, ring
from tasks.synth.synth_photos import SynthPhotosParams, synth_photos

CHAR4 = Path(__file__).resolve().parents[2] / "examples" / "characters" / "char4"


def test_real_drawing_scores_every_method(tmp_path: Path) -> None:
    import json

    score_prepare(TaskContext(out=tmp_path), EvalPrepareParams(), drawing=CHAR4 / "texture.png",
                  mask=CHAR4 / "mask.png", joints=CHAR4 / "char_cfg.yaml")
    row = json.loads((tmp_path / "score.json").read_text())
    for m in SEG_METHODS:
        assert 0.0 <= row[f"{m}_iou"] <= 1.0 and 0.0 <= row[f"{m}_ring"] <= 1.0
    for j in JOINT_METHODS:
        assert 0.0 <= row[f"{j}_pck"] <= 1.0 and row[f"{j}_px"] >= 0.0
    # The given mask runs onto the paper; the ink method's edge does not.
    assert row["truth_ring"] > 0.5 and row["ink_ring"] < 0.1 and row["flood_ring"] > 0.5
    assert (tmp_path / "picture.png").is_file()


def test_synthetic_photos_are_scored_per_kind(tmp_path: Path) -> None:
    from tasks.evaluation.eval_prepare import read_sample, score_case

    synth_photos(TaskContext(out=tmp_path), SynthPhotosParams(start=7, count=2, resolution=320))
    rows = []
    for d in sorted(p for p in tmp_path.iterdir() if p.is_dir()):
        rgb, truth, joints, kind = read_sample(d)
        row, pic = score_case(rgb, truth, joints, ~truth, EvalPrepareParams(thumb=64))
        rows.append({"kind": kind, **row})
        assert pic.shape == (64, 64, 3)
    doc = summarise(rows)
    assert doc["count"] == 2 and 0.0 <= doc["ink_iou_min"] <= doc["ink_iou_median"] <= 1.0


@pytest.mark.parametrize("width", [1, 2])
def test_ring_is_the_outer_band(width: int) -> None:
    import numpy as np

    m = np.zeros((20, 20), bool)
    m[5:15, 5:15] = True
    r = ring(m, width)
    assert r.sum() == 100 - (10 - 2 * width) ** 2
    assert paper_ring_share(m, ~m) == 0.0 and paper_ring_share(m, m) == 1.0
