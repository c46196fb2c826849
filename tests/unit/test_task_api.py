"""The task API: registration checks, progress reporting, and progress crossing the executor."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.errors import SpinupError
from spinup.task import Params, TaskContext, task


def test_declared_inputs_must_be_parameters():
    class P(Params):
        pass

    with pytest.raises(SpinupError, match="declared inputs"):
        @task(params=P, inputs=("image",))
        def t_bad(ctx, params, picture):  # noqa: ARG001
            pass


def test_progress_reports_start_and_end(tmp_path: Path):
    events = []
    ctx = TaskContext(out=tmp_path, task="t", target="x", emit=events.append)
    assert list(ctx.progress(range(1000), label="steps")) == list(range(1000))
    assert events[0]["done"] == 0 and events[-1]["done"] == events[-1]["total"] == 1000
    assert len(events) < 50  # throttled, not one event per item


def test_local_executor_forwards_progress_events(tmp_path: Path):
    from conftest import TextJob

    from spinup import runs
    from spinup.executors import LocalExecutor
    from store import Store

    TextJob(tmp_path, chars=("a",), motions=())
    events = []
    ex = LocalExecutor(1)
    try:
        done = runs.make(runs.load(tmp_path / "job.toml"), Store(tmp_path / "s"), ex, events.append)
    finally:
        ex.close()
    assert {o.status for o in done.values()} == {"ran"}
    prog = [e for e in events if e["event"] == "progress"]
    assert prog and prog[-1]["task"] == "wf_upper" and prog[-1]["done"] == prog[-1]["total"] == 3
