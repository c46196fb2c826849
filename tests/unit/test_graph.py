"""`Graph.add` checks a node's input names against its task's declared inputs when the graph is built."""

from __future__ import annotations

from pathlib import Path

import pytest

from spinup.errors import SpinupError, WorkflowError
from spinup.graph import Graph, Source
from spinup.task import Params, task


class _NoParams(Params):
    """No settings."""


@task(params=_NoParams, inputs=("image",), optional=("mask",), outputs=("out.txt",), name="graph_check_task")
def graph_check_task(ctx, params, image: Path, mask: Path | None = None) -> None:
    """A task for the graph tests; never run."""


def test_declared_inputs_build():
    g = Graph()
    src = Source(Path("a.png"), "drawing")
    node = g.add("graph_check_task", "t", _NoParams(), image=src)
    g.add("graph_check_task", "u", _NoParams(), image=src, mask=src)
    g.target("t", [node])
    assert g.select(["t"]) == [node]


def test_a_misspelt_input_fails_at_build_time():
    with pytest.raises(WorkflowError) as e:
        Graph().add("graph_check_task", "t", _NoParams(), imgae=Source(Path("a.png"), "drawing"))
    msg = str(e.value)
    assert isinstance(e.value, SpinupError) and "\n" not in msg
    assert "given: imgae" in msg and "expected: image, mask (optional)" in msg


def test_a_missing_required_input_fails():
    with pytest.raises(WorkflowError, match="given: mask; expected: image"):
        Graph().add("graph_check_task", "t", _NoParams(), mask=Source(Path("m.png"), "mask"))


def test_an_unknown_task_fails():
    with pytest.raises(WorkflowError, match="unknown task 'graph_chek_task'"):
        Graph().add("graph_chek_task", "t", _NoParams())


def test_a_node_added_twice_fails():
    g = Graph()
    g.add("graph_check_task", "t", _NoParams(), image=None)
    with pytest.raises(WorkflowError, match="added twice"):
        g.add("graph_check_task", "t", _NoParams(), image=None)
