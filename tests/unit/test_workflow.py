"""The workflow API: every workflow module offers one `Workflow` object, and the engine reads only that."""

from __future__ import annotations

import importlib
from pathlib import Path

import pytest

from spinup.errors import JobError
from spinup.job import load_job, workflow
from spinup.workflow import INPUT_KINDS, Workflow

ROOT = Path(__file__).resolve().parents[2]
BUILDERS = sorted(p.stem for p in (ROOT / "workflows").glob("*.py") if "\ndef build(" in p.read_text())


@pytest.mark.parametrize("name", BUILDERS)
def test_every_workflow_module_offers_a_workflow(name):
    wf = importlib.import_module(f"workflows.{name}").WORKFLOW
    assert isinstance(wf, Workflow) and callable(wf.build) and wf.tasks
    assert "default" in wf.all_presets()


def test_the_engine_reads_the_workflow_object(tmp_path):
    (tmp_path / "job.toml").write_text('preset = "tiny"\n')
    wf = workflow(load_job(tmp_path / "job.toml"))
    assert wf is importlib.import_module("workflows.drawing_spinup").WORKFLOW
    assert wf.input_kinds == INPUT_KINDS and wf.exports["encode"] and wf.viewer["model"] == ("retarget", "animated.glb")


def test_a_module_without_a_workflow_is_a_job_error(tmp_path, monkeypatch):
    (tmp_path / "no_workflow_here.py").write_text("def build(job):\n    return None\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setenv("SPINUP_WORKFLOWS", "no_workflow_here")
    (tmp_path / "job.toml").write_text('workflow = "no_workflow_here"\n')
    with pytest.raises(JobError, match="has no WORKFLOW; expected WORKFLOW = spinup.workflow.Workflow"):
        load_job(tmp_path / "job.toml")
