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


def test_a_floor_fails_past_it_whatever_the_tolerance():
    assert harness.judge(26.0, 20.0, "higher", 10.0, floor=21.0) == "FLOOR"  # inside the tolerance, below the floor
    assert harness.judge(26.0, 21.5, "higher", 10.0, floor=21.0) == "ok"
    assert harness.judge(10.0, 31.0, "lower", 30.0, floor=30.0) == "FLOOR"
    assert harness.judge(10.0, 29.0, "lower", 30.0, floor=30.0) == "ok"
    assert harness.judge(1.0, float("nan"), "higher", 0.1, floor=0.0) == "FLOOR"


def test_a_floor_in_the_baseline_fails_the_run_and_says_so(fx: Fixture):
    fx.accepted()
    doc = json.loads(fx.baseline.read_text())
    doc["metrics"]["rx_stage/a/score"].update(tolerance=5.0, floor=0.8)
    fx.baseline.write_text(json.dumps(doc))
    res = fx.run({"rx_stage": {"shift": -0.5}})
    bad = [r for r in res.rows if r.failed]
    assert not res.ok and [(r.id, r.verdict) for r in bad] == [("rx_stage/a/score", "FLOOR"),
                                                                ("rx_stage/b/score", "WORSE")]  # b: no floor
    assert harness.failure_line(bad[0]).startswith("REGRESSION rx_stage a score: 0.5 is below its floor 0.8")


def test_accept_keeps_measured_tolerances_and_floors(fx: Fixture):
    fx.accepted()
    doc = json.loads(fx.baseline.read_text())
    doc["metrics"]["rx_stage/a/score"].update(tolerance=0.3, floor=0.2, spread={"n": 5, "std": 0.05})
    doc["spread"] = {"command": "python -m tests.regress.spread run"}
    fx.baseline.write_text(json.dumps(doc))
    new = harness.accept(fx.run({"rx_stage": {"shift": 0.05}}), fx.baseline)
    m = new["metrics"]["rx_stage/a/score"]
    assert m["value"] == 1.05 and m["tolerance"] == 0.3 and m["floor"] == 0.2 and m["spread"]["n"] == 5
    assert new["spread"] == doc["spread"] and "floor" not in new["metrics"]["rx_stage/b/score"]


def test_spread_tolerance_is_the_larger_of_three_sigma_range_and_resolution():
    from tests.regress import spread

    s = spread.spread([1.0, 2.0, 3.0], 0.1)
    assert s["mean"] == 2.0 and s["range"] == 2.0 and abs(s["std"] - 1.0) < 1e-12 and s["tolerance"] == 3.0
    tight = spread.spread([1.0, 1.0, 1.3], 0.1)  # 3 sigma (0.52) beats the range (0.3)
    assert abs(tight["tolerance"] - 3 * tight["std"]) < 1e-12 and tight["tolerance"] > 0.5
    wide = spread.spread([0.0] * 9 + [1.0], 0.1)  # one outlier: the range (1.0) beats 3 sigma (0.95)
    assert wide["tolerance"] == 1.0
    assert spread.spread([5.0, 5.0], 0.5) == {"n": 2, "mean": 5.0, "std": 0.0, "min": 5.0, "max": 5.0, "range": 0.0,
                                               "tolerance": 0.5}
    names = [v.name for v in spread.variants([0, 1], ["AVX2"], [2])]
    assert names == ["default-t1-s0", "default-t1-s1", "avx2-t1-s0", "default-t2-s0"]


def test_a_floor_sits_halfway_to_the_untrained_build_and_only_where_that_is_worse():
    from tests.regress.spread import floor

    row = {"id": "stylize/c/rest_psnr", "better": "higher", "min": 24.0, "max": 26.0, "resolution": 0.5}
    assert floor(row, 16.0) == 20.0 and floor(row, 25.0) is None and floor(row, None) is None
    assert floor(row, 22.9) == 23.45 and floor(row, 23.0) is None  # apart by more than twice the resolution only
    clip = {"id": "stylize/c/m/orbit/flicker", "better": "lower", "min": 5.0, "max": 9.0, "resolution": 1.0}
    assert floor(clip, 21.0) == 15.0 and floor(clip, 3.0) is None and floor(clip, 10.5) is None
    assert floor({**row, "id": "prepare/c/mask_iou"}, 0.1) is None  # not a metric users see
