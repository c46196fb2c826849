"""The training workflow runs end to end through the engine (tiny: 128 px, a few steps) and caches."""

from __future__ import annotations

import json
from pathlib import Path

from conftest import spinup, statuses

JOB = '''workflow = "workflows.contour_training"
[options]
train_seeds = "0:6"
heldout_seeds = "100000:100002"
chunk = 3
[params.synth_bipeds]
resolution = 128
[params.train_contour]
steps = 3
batch = 2
crop = 64
val_seeds = 2
eval_every = 2
'''


def test_data_train_eval_then_cached(tmp_path: Path):
    (tmp_path / "job.toml").write_text(JOB)
    spinup("make", "job.toml", "eval", "-j", "2", "--report", "r.json", cwd=tmp_path)
    st = statuses(tmp_path / "r.json")
    assert st[("train_contour", "train")] == "ran" and st[("eval_contour", "eval")] == "ran"
    assert sum(1 for t, _ in st if t == "synth_bipeds") == 3  # two training chunks, one held-out
    spinup("export", "job.toml", "out", "eval", cwd=tmp_path)
    doc = json.loads((tmp_path / "out" / "eval" / "eval_contour" / "metrics.json").read_text())
    assert doc["count"] == 2 and set(doc["methods"]) == {"baseline", "ffc"}
    spinup("make", "job.toml", "eval", "--report", "r2.json", cwd=tmp_path)
    assert set(statuses(tmp_path / "r2.json").values()) == {"cached"}
