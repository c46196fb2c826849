"""Regression: the shipped contour weights keep their measured quality on fixed held-out characters."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.errors import JobError
from spinup.task import TaskContext
from workflows.drawing_spinup import SHIPPED_WEIGHTS

# Measured 2026-12-15 on seeds 100000-100005 (never used in training; synth_bipeds defaults, i.e. with
# interior pen linework, issue 12): FFC 0.929 (the issue-11 weights scored 0.889), baseline 0.758.
MEASURED_F1 = {"ffc": 0.929, "baseline": 0.758}
TOLERANCE = 0.02


@pytest.fixture(scope="module")
def heldout(tmp_path_factory) -> Path:
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_bipeds

    out = tmp_path_factory.mktemp("heldout")
    synth_bipeds(TaskContext(out=out), SynthBipedsParams(start=100000, count=6))
    return out


def test_shipped_weights_exist_and_are_small():
    assert SHIPPED_WEIGHTS.is_file() and SHIPPED_WEIGHTS.stat().st_size < 20e6


def test_shipped_model_keeps_its_f1(heldout: Path):
    from tasks.evaluation.contour_metrics import evaluate

    result = evaluate(heldout, SHIPPED_WEIGHTS)
    for method, f1 in MEASURED_F1.items():
        assert result[method]["f1"] >= f1 - TOLERANCE, (method, result[method])
    assert result["ffc"]["f1"] > result["baseline"]["f1"] + 0.1


def test_missing_weights_named_in_job_error(tmp_path: Path):
    from spinup import runs

    (tmp_path / "d.png").write_bytes(b"\x89PNG\r\n\x1a\n")  # the PNG magic load_job sniffs
    (tmp_path / "job.toml").write_text('[[characters]]\nname = "c"\ndrawing = "d.png"\n'
                                       '[options]\ncontour_weights = "nope.pt"\n')
    with pytest.raises(JobError, match="options.contour_weights.*nope.pt"):
        runs.load(tmp_path / "job.toml")
