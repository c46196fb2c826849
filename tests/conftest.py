"""Shared test helpers: run the real CLI in a subprocess against a temporary store."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
FIXTURES = Path(__file__).resolve().parent / "fixtures"
sys.path.insert(0, str(FIXTURES))
# A job file never chooses code: the test workflows are allowed by the operator's list, which the CLI
# subprocesses the tests start inherit with the rest of the environment.
os.environ["SPINUP_WORKFLOWS"] = "enginewf,envwf,tests.regress.fixture_wf"


# The unit tests that take seconds each (training, fuzz campaigns, a served project, fresh processes):
# marked `heavy`, so `make test-fast` (tests/unit without slow and heavy) stays within ~3 minutes on two
# shared cores. `make test` runs them all. A path names a whole module, path::name one test (all its
# parameters). Measured with `pytest tests/unit --durations=60`.
HEAVY = (
    "tests/unit/test_contour_model.py",
    "tests/unit/test_shipped_contour_model.py",
    "tests/unit/test_fuzz.py",
    "tests/unit/test_serve.py",
    "tests/unit/test_fingerprint_stable.py",
    "tests/unit/test_style_net.py::test_tasks_train_and_stylize",
    "tests/unit/test_style_net.py::test_training_lowers_l1_and_is_deterministic",
    "tests/unit/test_contour_data_and_labels.py::test_labels_regenerate_from_the_drawings",
    "tests/unit/test_contour_data_and_labels.py::test_fine_tuning_starts_from_init",
    "tests/unit/test_eval_prepare.py::test_synthetic_photos_are_scored_per_kind",
    "tests/unit/test_keypoints.py::test_tiny_training_lowers_the_loss",
    "tests/unit/test_synth_bipeds.py::test_views_and_mesh",
    "tests/unit/test_synth_bipeds.py::test_characters_and_strokes_vary",
    "tests/unit/test_store_hardening.py::test_stat_cache_opened_by_processes_at_once_never_fails",
    "tests/unit/test_geometry.py::test_turned_character_shows_no_paper_from_a_wide_mask",
    "tests/unit/test_pen_fills.py::test_filled_shapes_are_not_contour_and_survive_restroking",
    "tests/unit/test_fingerprint_safety.py::test_every_project_name_reached_code_imports_and_uses_is_fingerprinted",
)


def pytest_collection_modifyitems(config, items) -> None:
    """Mark the HEAVY tests `heavy`."""
    for item in items:
        path, _, name = item.nodeid.partition("::")
        if path in HEAVY or f"{path}::{name.split('[')[0]}" in HEAVY:
            item.add_marker(pytest.mark.heavy)


def spinup(*args: str, cwd: Path, check: bool | None = True, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run `python -m spinup.cli ARGS` in `cwd`; `check` True asserts exit 0, False asserts non-zero."""
    full_env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(FIXTURES), str(ROOT)]), **(env or {})}
    full_env.pop("SPINUP_STORE", None)
    p = subprocess.run([sys.executable, "-m", "spinup.cli", *args], cwd=cwd, env=full_env,
                       capture_output=True, text=True, timeout=600)
    if check is True:
        assert p.returncode == 0, f"spinup {' '.join(args)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}"
    elif check is False:
        assert p.returncode != 0, f"spinup {' '.join(args)} unexpectedly succeeded:\n{p.stdout}"
    return p


def tiny_job(root: Path) -> Path:
    """Write job.toml under `root`: the tiny preset, example char1 (copied) and dab.bvh (as motion.bvh, "m")."""
    import shutil

    shutil.copytree(EXAMPLES / "characters" / "char1", root / "char1")
    shutil.copy(EXAMPLES / "motions" / "dab.bvh", root / "motion.bvh")
    (root / "job.toml").write_text(
        'preset = "tiny"\n[[characters]]\nname = "char1"\ndrawing = "char1/texture.png"\n'
        'mask = "char1/mask.png"\njoints = "char1/char_cfg.yaml"\n'
        '[[motions]]\nname = "m"\nbvh = "motion.bvh"\n')
    return root


def statuses(report: Path) -> dict[tuple[str, str], str]:
    """Return {(task, target): status} from a --report file."""
    doc = json.loads(report.read_text())
    return {(t["task"], t["target"]): t["status"] for t in doc["tasks"]}


class TextJob:
    """A job over the engine-test workflow (tests/fixtures/enginewf.py): text files, instant tasks."""

    def __init__(self, root: Path, chars=("a", "b"), motions=("walk", "run")):
        self.root = root
        self.chars, self.motions = list(chars), list(motions)
        for c in self.chars:
            (root / f"{c}.txt").write_text(f"  drawing {c}  \n")
        for m in self.motions:
            (root / f"{m}.bvh").write_text(f"motion {m}\n")
        self.params: dict[str, str] = {}
        self.write()

    @property
    def path(self) -> Path:
        return self.root / "job.toml"

    def write(self, extra: str = "") -> None:
        lines = ['workflow = "enginewf"']
        lines += [f'[[characters]]\nname = "{c}"\ndrawing = "{c}.txt"' for c in self.chars]
        lines += [f'[[motions]]\nname = "{m}"\nbvh = "{m}.bvh"' for m in self.motions]
        lines += [f"[params.{t}]\n{body}" for t, body in self.params.items()]
        self.path.write_text("\n".join(lines) + "\n" + textwrap.dedent(extra))

    def make(self, *args: str, check: bool | None = True, name: str = "r.json") -> dict[tuple[str, str], str]:
        report = self.root / name
        report.unlink(missing_ok=True)
        spinup("make", "job.toml", "--report", str(report), *args, cwd=self.root, check=check)
        return statuses(report) if report.exists() else {}


@pytest.fixture
def one_torch_thread():
    """Run torch on one thread for the test: tiny nets run as fast, and a busy machine does not stall them."""
    import torch

    before = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(before)


@pytest.fixture
def textjob(tmp_path: Path) -> TextJob:
    return TextJob(tmp_path)


@pytest.fixture(scope="module")
def catalog() -> None:
    """Register the demo workflow's task catalog, as loading a job does, so `get_task(name)` finds every stage
    whatever ran before (a module using it stands alone, not on a catalog some earlier module registered)."""
    from spinup.task import register_catalog
    from workflows.drawing_spinup import WORKFLOW

    register_catalog(dict(WORKFLOW.tasks))


# docs/rig-retarget-render.md, motion consistency over the 25 demo pairs (full motions, 30 frames/s): worst mean over
# any group 0.0001 deg, worst single frame 0.0014 deg (goal: mean <= 3 deg). Held with a 7-10x margin; the tiny
# preset's few frames measure less than the quoted figures, so the bounds come from the claim, not the run.
QUOTED_MEAN_DEG, QUOTED_WORST_DEG = 1e-3, 1e-2


def assert_consistent(score: dict, frames: int) -> None:
    """A retarget's consistency.json, scored on every one of its `frames`: the goal, and the worst bone on the
    worst frame (not only the mean) against the quoted figures; the numpy solve to its float64 floor (see
    tests/unit/test_retarget_solve.py)."""
    groups = {k: g for k, g in score["groups"].items() if g["bones"]}
    assert score["frames"] == frames and score["overall"]["bones"] == len(score["bones"]) > 0, score
    assert score["overall"]["mean"] <= 3.0 and all(g["mean"] <= 3.0 for g in groups.values())  # the goal
    assert all(g["mean"] <= QUOTED_MEAN_DEG for g in groups.values()), groups
    worst = {b: v["max"] for b, v in score["bones"].items() if v["max"] > QUOTED_WORST_DEG}
    assert score["overall"]["max"] <= QUOTED_WORST_DEG and not worst, (score["overall"], worst)
    assert score["solve_overall"]["max"] <= 1e-5, score["solve_overall"]


class InlineExecutor:
    """Run specs in this process (the runs API without worker processes: fast, for many small builds)."""

    def submit(self, spec):
        import concurrent.futures as cf

        from spinup.worker import execute

        f: cf.Future = cf.Future()
        f.set_result(execute(spec))
        return f

    def events(self):
        return []

    def close(self):
        pass
