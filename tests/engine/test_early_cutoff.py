"""Early cut-off on the real pipeline: a code change that leaves a task's bytes alone keeps its dependents cached.

The job runs against a copy of tasks/ first on PYTHONPATH, so a test can edit a stage's code (a
top-level statement that runs but changes nothing: its code version changes, its outputs must not)
without touching the checkout. A comment would not do: comments are not part of any code version.
"""

from __future__ import annotations

import contextlib
import os
import shutil
from collections.abc import Iterator
from pathlib import Path

import pytest
from conftest import ROOT, spinup, statuses, tiny_job

from spinup.task import get_task, register_catalog, task_fingerprint
from tasks import STAGES

JOB_TASKS = {"prepare", "contour_mask", "inpaint", "coarse_shape", "cut", "thin", "colorize", "rig", "keyframe",
             "train_texture", "train_outline", "read_motion", "retarget", "render", "stylize", "encode"}


def importers(module: str) -> set[str]:
    """The job's tasks whose code version covers `module`'s top-level statements: those whose code imports it."""
    register_catalog(STAGES)
    return {t for t in JOB_TASKS if module in task_fingerprint(get_task(t)).modules}


@pytest.fixture(scope="module")
def job(tmp_path_factory) -> Path:
    root = tiny_job(tmp_path_factory.mktemp("cutoff"))
    shutil.copytree(ROOT / "tasks", root / "code" / "tasks", ignore=shutil.ignore_patterns("__pycache__"))
    make(root, "-j", "2")
    return root


def make(root: Path, *args: str) -> dict[str, set[str]]:
    """Build the job with the copied tasks/; return {task: statuses of its targets}."""
    report = root / "r.json"
    report.unlink(missing_ok=True)
    spinup("make", "job.toml", "--report", str(report), *args, cwd=root,
           env={"PYTHONPATH": os.pathsep.join([str(root / "code"), str(ROOT)])})
    out: dict[str, set[str]] = {}
    for (task, _), status in statuses(report).items():
        out.setdefault(task, set()).add(status)
    return out


def ran(st: dict[str, set[str]]) -> set[str]:
    return {t for t, s in st.items() if "ran" in s}


@contextlib.contextmanager
def statement_added(root: Path, module: str) -> Iterator[None]:
    """Append a top-level statement to the copied `module` (e.g. "motion/rig.py") for the block."""
    path = root / "code" / "tasks" / module
    src = path.read_text()
    path.write_text(src + '_EDITED = "the code version changes, what the task writes does not"\n')
    try:
        yield
    finally:
        path.write_text(src)


def test_an_edit_of_rig_reruns_rig_and_keeps_its_dependents(job: Path):
    with statement_added(job, "motion/rig.py"):
        st = make(job)
    # the rig's consumers read its files through tasks.motion.rig_format, so only rig's code changed
    assert ran(st) == importers("tasks.motion.rig") == {"rig"}
    # rig wrote the same bytes again (weights.npz, GLB, FBX, ...): nothing downstream re-runs
    for t in ("retarget", "keyframe", "render", "train_texture", "train_outline", "stylize", "encode"):
        assert st[t] == {"cached"}, (t, st)


def test_an_edit_of_retarget_reruns_retarget_and_keeps_its_dependents(job: Path):
    with statement_added(job, "motion/retarget.py"):
        st = make(job)
    assert ran(st) == importers("tasks.motion.retarget") == {"retarget"}
    # retarget wrote the same animation.npz, GLB and FBX again
    for t in ("render", "stylize", "encode"):
        assert st[t] == {"cached"}, (t, st)
