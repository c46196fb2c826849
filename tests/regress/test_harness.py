"""The regression harness on its own: a tiny text workflow (tests/regress/fixture_wf.py) in a temporary
store; never the persistent test store. Seconds each."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

from tests.regress import harness  # noqa: E402


class Fixture:
    def __init__(self, root: Path):
        self.root = root
        for c in ("a", "b"):
            (root / f"{c}.txt").write_text(f"drawing {c}\n")
        self.job = root / "job.toml"
        self.job.write_text('workflow = "tests.regress.fixture_wf"\n'
                            + "".join(f'[[characters]]\nname = "{c}"\ndrawing = "{c}.txt"\n' for c in ("a", "b")))
        self.store, self.baseline = root / "store", root / "baseline.json"

    def run(self, params: dict | None = None, name: str = "report.json") -> harness.Result:
        return harness.run(self.job, self.store, self.baseline, self.root / "out" / name, jobs=1, params=params,
                           quiet=True)

    def accepted(self) -> harness.Result:
        res = self.run()
        harness.accept(res, self.baseline)
        return res

    def row(self, res: harness.Result, mid: str) -> harness.Row:
        return next(r for r in res.rows if r.id == mid)


@pytest.fixture
def fx(tmp_path: Path) -> Fixture:
    return Fixture(tmp_path)


def test_judge_directions_and_tolerance():
    assert harness.judge(1.0, 0.95, "higher", 0.1) == "ok"
    assert harness.judge(1.0, 0.8, "higher", 0.1) == "WORSE"
    assert harness.judge(1.0, 1.2, "higher", 0.1) == "better"
    assert harness.judge(1.0, 1.2, "lower", 0.1) == "WORSE"
    assert harness.judge(1.0, 0.8, "lower", 0.1) == "better"
    assert harness.judge(8, 9, "equal", 0) == "WORSE" and harness.judge(8, 8, "equal", 0) == "ok"
    assert harness.judge(None, 1.0, "higher", 0.1) == "new" and harness.judge(1.0, None, "higher", 0.1) == "missing"
    assert harness.judge(1.0, float("nan"), "higher", 0.1) == "WORSE"


def test_first_run_is_new_then_accept_writes_the_baseline(fx: Fixture):
    res = fx.run()
    assert res.ok and {r.verdict for r in res.rows} == {"new"}
    doc = harness.accept(res, fx.baseline)
    m = doc["metrics"]["rx_stage/a/score"]
    assert m["value"] == 1.0 and m["better"] == "higher" and m["tolerance"] == 0.1 and m["code"].startswith("ast:")
    assert set(doc["digests"]) >= {"a:rx_stage", "b:rx_check_other"}
    again = fx.run()
    assert again.ok and {r.verdict for r in again.rows} == {"ok"}
    assert set(again.statuses.values()) == {"cached"}
    report = json.loads((fx.root / "out" / "report.json").read_text())
    assert report["ok"] and report["counts"] == {"cached": 10} and len(report["checks"]) == 4


def test_a_worse_value_fails_naming_stage_character_metric_and_artifact(fx: Fixture):
    fx.accepted()
    res = fx.run({"rx_stage": {"shift": -0.5}})
    assert not res.ok
    bad = [r for r in res.rows if r.failed]
    assert [r.id for r in bad] == ["rx_stage/a/score", "rx_stage/b/score"]
    line = harness.failure_line(bad[0])
    assert line.startswith("REGRESSION rx_stage a score: 1 -> 0.5 (higher is better, tolerance 0.1)")
    art = Path(bad[0].artifact)
    assert art == fx.root / "out" / "artifacts" / "a" / "rx_stage" and (art / "out.json").is_file()
    assert (Path(bad[0].check_artifact) / "metrics.json").is_file()
    assert line.endswith(f"look at {art} (the check's output: {bad[0].check_artifact})")
    assert "REGRESSION rx_stage a score" in harness.summary(res)


def test_a_better_value_passes_and_is_reported(fx: Fixture):
    fx.accepted()
    res = fx.run({"rx_stage": {"shift": 0.5}, "rx_other": {"q": 0.5}})
    assert res.ok
    assert {r.id: r.verdict for r in res.rows if r.verdict != "ok"} == {
        "rx_stage/a/score": "better", "rx_stage/b/score": "better", "rx_other/a/q": "better", "rx_other/b/q": "better"}
    assert "improved rx_stage a score: 1 -> 1.5" in harness.summary(res)


def test_a_changed_task_reruns_only_its_dependents_checks(fx: Fixture):
    fx.accepted()
    res = fx.run({"rx_other": {"q": 1.05}})  # within tolerance
    ran = {n for n, s in res.statuses.items() if s == "ran"}
    assert ran == {"a:rx_other", "a:rx_check_other", "b:rx_other", "b:rx_check_other"}
    assert res.ok


def test_digest_changes_are_information_not_failures(fx: Fixture):
    fx.accepted()
    res = fx.run({"rx_other": {"pad": "xx"}})
    assert res.ok and {n for n, _, _ in res.digest_changes} == {"a:rx_other", "b:rx_other"}
    assert "digest changed (information): a:rx_other" in harness.summary(res)


def test_a_corrupt_store_entry_is_rebuilt(fx: Fixture):
    from spinup import runs
    from store import Store

    fx.accepted()
    st = Store(fx.store)
    done = runs.dry_run(runs.load(fx.job), st)
    entry = done["a:rx_stage"].outputs["entries"]["out.json"]["digest"]
    obj = st.objects.path(entry)
    os.chmod(obj, 0o644)
    os.truncate(obj, 3)
    res = fx.run()
    assert res.statuses["a:rx_stage"] == "ran" and res.statuses["b:rx_stage"] == "cached"
    assert res.ok and {r.verdict for r in res.rows} == {"ok"}
    assert st.objects.verify(entry)


def test_two_runs_at_once_share_the_store(fx: Fixture):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    procs = [subprocess.Popen([sys.executable, "-m", "tests.regress.harness", "--job", str(fx.job), "--store",
                               str(fx.store), "--baseline", str(fx.baseline), "--report",
                               str(fx.root / f"r{i}.json"), "-j", "1"], cwd=ROOT, env=env,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for i in range(2)]
    outs = [p.communicate(timeout=120) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    r0, r1 = (json.loads((fx.root / f"r{i}.json").read_text()) for i in range(2))
    assert r0["ok"] and r1["ok"]
    ran = r0["ran_nodes"] + r1["ran_nodes"]
    assert len(ran) == len(set(ran)) >= 9  # no task ran twice (b's identical check is a's cache hit)
    assert set(r0["counts"]) <= {"ran", "cached"} and set(r1["counts"]) <= {"ran", "cached"}
    assert [c["new"] for c in r0["checks"]] == [c["new"] for c in r1["checks"]]
    assert fx.run().statuses and set(fx.run().statuses.values()) == {"cached"}


def test_a_run_of_some_targets_judges_and_accepts_only_those(fx: Fixture):
    fx.accepted()
    res = harness.run(fx.job, fx.store, fx.baseline, fx.root / "out" / "a.json", jobs=1, quiet=True,
                      params={"rx_stage": {"shift": 0.5}}, targets=["a"])
    assert {r.target for r in res.rows} == {"a"} and res.ok
    doc = harness.accept(res, fx.baseline)
    assert doc["metrics"]["rx_stage/a/score"]["value"] == 1.5 and doc["metrics"]["rx_stage/b/score"]["value"] == 1.0
