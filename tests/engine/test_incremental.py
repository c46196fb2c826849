"""Incremental builds through the real CLI: what re-runs after which change."""

from __future__ import annotations

import os
import shutil

from conftest import FIXTURES, ROOT, TextJob, spinup


def ran(st: dict) -> set:
    return {k for k, v in st.items() if v == "ran"}


def test_second_make_runs_nothing(textjob: TextJob):
    first = textjob.make()
    assert len(first) == 2 + 2 * 2 + 2 * 2  # strip per char and motion, upper per char, join per pair
    assert set(first.values()) == {"ran"}
    again = textjob.make()
    assert set(again.values()) == {"cached"}


def test_param_change_reruns_exactly_that_task_and_dependents(textjob: TextJob):
    textjob.make()
    textjob.params["wf_upper"] = "repeat = 2"
    textjob.write()
    st = textjob.make()
    assert ran(st) == {("wf_upper", "a"), ("wf_upper", "b"),
                       ("wf_join", "a/walk"), ("wf_join", "a/run"), ("wf_join", "b/walk"), ("wf_join", "b/run")}
    # Reverting the parameter restores the old cache hits.
    textjob.params.clear()
    textjob.write()
    assert set(textjob.make().values()) == {"cached"}


def test_per_character_override_reruns_only_that_character(textjob: TextJob):
    textjob.make()
    textjob.write()
    text = textjob.path.read_text().replace('drawing = "a.txt"', 'drawing = "a.txt"\nparams.wf_upper.repeat = 3')
    textjob.path.write_text(text)
    assert ran(textjob.make()) == {("wf_upper", "a"), ("wf_join", "a/walk"), ("wf_join", "a/run")}


def test_motion_change_reruns_only_motion_tasks(textjob: TextJob):
    textjob.make()
    (textjob.root / "walk.bvh").write_text("motion walk, faster\n")
    st = textjob.make()
    assert ran(st) == {("wf_strip", "motions/walk"), ("wf_join", "a/walk"), ("wf_join", "b/walk")}


def test_early_cutoff_identical_output_does_not_rerun_dependents(textjob: TextJob):
    textjob.make()
    (textjob.root / "a.txt").write_text("\n\n   drawing a \n")  # strips to the same text
    st = textjob.make()
    assert ran(st) == {("wf_strip", "a")}
    assert st[("wf_upper", "a")] == "cached"


def test_code_change_reruns_task_and_revert_hits(textjob: TextJob, tmp_path_factory):
    mod_dir = tmp_path_factory.mktemp("mod")
    shutil.copy(FIXTURES / "enginewf.py", mod_dir / "enginewf.py")
    shutil.copy(FIXTURES / "wf_join.py", mod_dir / "wf_join.py")
    env = {"PYTHONPATH": os.pathsep.join([str(mod_dir), str(ROOT)])}
    report = textjob.root / "r.json"

    def make() -> dict:
        spinup("make", "job.toml", "--report", str(report), cwd=textjob.root, env=env)
        from conftest import statuses
        return statuses(report)

    make()
    src = (mod_dir / "wf_join.py").read_text()
    (mod_dir / "wf_join.py").write_text(src.replace('"+"', '"&"'))  # wf_join's separator default
    st = make()
    assert ran(st) == {k for k in st if k[0] == "wf_join"}
    (mod_dir / "wf_join.py").write_text(src)
    assert set(make().values()) == {"cached"}


def test_explain_names_the_changed_definition_and_reads_old_entries(textjob: TextJob, tmp_path_factory):
    import json

    mod_dir = tmp_path_factory.mktemp("mod")
    shutil.copy(FIXTURES / "enginewf.py", mod_dir / "enginewf.py")
    shutil.copy(FIXTURES / "wf_join.py", mod_dir / "wf_join.py")
    env = {"PYTHONPATH": os.pathsep.join([str(mod_dir), str(ROOT)])}
    spinup("make", "job.toml", cwd=textjob.root, env=env)
    src = (mod_dir / "wf_join.py").read_text()
    (mod_dir / "wf_join.py").write_text(src.replace('"""Join two upstream texts."""', '"""Join them."""  # doc'))
    out = spinup("explain", "job.toml", "a", cwd=textjob.root, env=env).stdout
    assert "would run" not in out  # a docstring and a comment: nothing that runs changed
    (mod_dir / "wf_join.py").write_text(src.replace("+ params.sep +", "+ params.sep + params.sep +"))
    out = spinup("explain", "job.toml", "a/walk", cwd=textjob.root, env=env).stdout
    line = next(ln for ln in out.splitlines() if "wf_join" in ln)
    assert "code: wf_join.py:wf_join changed" in line and "wf_upper" not in line, out
    # entries written before per-definition digests still serve hits, and explain says what it cannot name
    for entry in (textjob.root / ".spinup" / "actions").rglob("*.json"):
        doc = json.loads(entry.read_text())
        entry.write_text(json.dumps({k: v for k, v in doc.items() if k != "code_units"}))
    out = spinup("explain", "job.toml", "a/walk", cwd=textjob.root, env=env).stdout
    assert "cannot name the definition" in out and "cached" in out, out


def test_dry_run_submits_nothing(textjob: TextJob):
    p = spinup("make", "job.toml", "--dry-run", cwd=textjob.root)
    assert "would run" in p.stdout
    assert not (textjob.root / ".spinup" / "actions").exists()
    textjob.make()
    textjob.params["wf_join"] = 'sep = "-"'
    textjob.write()
    p = spinup("make", "job.toml", "-n", cwd=textjob.root)
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith("would run")]
    assert len(lines) == 4 and all("wf_join" in ln for ln in lines)
    assert sum(1 for _ in (textjob.root / ".spinup" / "actions").rglob("*.json")) == 10


def test_targets_and_until(textjob: TextJob):
    st = textjob.make("a/walk")
    assert set(st) == {("wf_strip", "a"), ("wf_upper", "a"), ("wf_strip", "motions/walk"), ("wf_join", "a/walk")}
    st = textjob.make("b", "--until", "wf_upper")
    assert set(st) == {("wf_strip", "b"), ("wf_upper", "b")}
    st = textjob.make("b/run/front")
    assert ("wf_join", "b/run") in st
    p = spinup("make", "job.toml", "nobody", cwd=textjob.root, check=False)
    assert p.returncode == 2 and p.stderr.startswith("error: unknown target 'nobody'")
    p = spinup("make", "job.toml", "--until", "nothing", cwd=textjob.root, check=False)
    assert p.returncode == 2 and "--until" in p.stderr


def test_explain_names_the_change(textjob: TextJob):
    p = spinup("explain", "job.toml", "a", cwd=textjob.root)
    assert "new: never built" in p.stdout
    textjob.make()
    textjob.params["wf_upper"] = "repeat = 4"
    textjob.write()
    (textjob.root / "run.bvh").write_text("motion run, changed\n")
    out = spinup("explain", "job.toml", "a", cwd=textjob.root).stdout
    assert "param repeat changed 1 -> 4" in out
    assert "input src changed" in out
    assert "waits on wf_upper (a)" in out


def test_failure_names_log_and_keep_going(textjob: TextJob):
    textjob.params["wf_upper"] = "fail = true"
    textjob.write()
    p = spinup("make", "job.toml", "--report", "r.json", cwd=textjob.root, check=False)
    assert p.returncode == 1
    assert "asked to fail" in p.stderr and "log:" in p.stderr and "Traceback" not in p.stderr
    log = p.stderr.split("log: ")[1].split()[0].rstrip(";")
    assert "RuntimeError: asked to fail" in open(log).read()
    st = textjob.make("-k", check=False)
    assert st[("wf_upper", "a")] == "failed" and st[("wf_join", "a/walk")] == "skipped"
    assert st[("wf_strip", "motions/run")] in ("ran", "cached")


def test_export_status_and_pinned_gc(textjob: TextJob):
    textjob.make("--pin", "v1")
    spinup("export", "job.toml", "out", cwd=textjob.root)
    assert (textjob.root / "out" / "a" / "walk" / "wf_join" / "text.txt").read_text() == "DRAWING A+motion walk"
    assert "4/4 tasks up to date" in spinup("status", "job.toml", cwd=textjob.root).stdout
    textjob.params["wf_upper"] = "repeat = 2"
    textjob.write()
    textjob.make()
    # The pinned v1 results survive gc although the job's current run no longer uses them.
    gc = spinup("store", "gc", cwd=textjob.root).stdout
    assert gc.startswith("removed 0 results")
    (textjob.root / ".spinup" / "refs" / "pins" / "v1.json").unlink()
    gc = spinup("store", "gc", "--dry-run", cwd=textjob.root).stdout
    assert gc.startswith("would remove 6 results")
    spinup("store", "gc", cwd=textjob.root)
    spinup("store", "verify", cwd=textjob.root)
    assert set(textjob.make().values()) == {"cached"}
