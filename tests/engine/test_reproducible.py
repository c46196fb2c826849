"""Training is bit-reproducible: two cold trainings on one machine at one thread count give the same
weights (docs/regression.md, "What may vary").

Through the engine, the tiny preset at one thread (what `-j 2` gives each task on two cores): both
trainings start from the same cached upstream (one store built to the keyframe, then copied), so all
that runs twice is train_texture and train_outline, each from nothing. At two threads the training
function itself, in-process on a small pair (two 2-thread makes beside other work would oversubscribe
the cores by minutes).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import spinup, statuses, tiny_job

TRAINED = ("train_texture", "train_outline")


def _train(root: Path, store: Path, name: str, threads: int) -> dict[str, dict[str, str]]:
    """Make the tiny job through train_outline into `store`; return {task: {file: digest}} of the trainings."""
    report = root / f"{name}.json"
    spinup("make", "job.toml", "--until", "train_outline", "--store", str(store), "--report", str(report),
           cwd=root, env={"SPINUP_THREADS": str(threads)})
    st = statuses(report)
    assert {st[(t, "char1")] for t in TRAINED} == {"ran"}, st  # cold: trained here, not read from the cache
    outs = json.loads(report.read_text())["outputs"]
    return {t: outs[f"char1:{t}"]["files"] for t in TRAINED}


@pytest.fixture(scope="module")
def upstream(tmp_path_factory) -> Path:
    """The tiny job with its store built up to the keyframe (what both trainings read)."""
    root = tiny_job(tmp_path_factory.mktemp("repro"))
    spinup("make", "job.toml", "--until", "keyframe", "--store", str(root / "upstream"), cwd=root)
    return root


def test_two_cold_trainings_give_equal_weights(upstream: Path):
    runs = []
    for i in range(2):
        store = upstream / f"store-{i}"
        shutil.copytree(upstream / "upstream", store)
        runs.append(_train(upstream, store, f"t1-{i}", 1))
    a, b = runs
    for t in TRAINED:
        assert a[t]["weights.pt"] == b[t]["weights.pt"], f"{t}: two cold trainings at one thread differ"


def _weights_digest(threads: int, seed: int) -> str:
    import numpy as np
    import torch
    import xxhash

    from tasks.style.style_training import train_patches

    torch.set_num_threads(threads)
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (6, 80, 80)).astype(np.float32)
    x[3] = 1.0
    y = np.tanh(x[:3] * 2 + x[4:6].sum(0)).astype(np.float32)  # a target the net can learn
    ys, xs = np.mgrid[16:64, 16:64]
    model, _ = train_patches({}, x, y, np.stack([ys.ravel(), xs.ravel()], 1),
                             {"steps": 30, "batch": 8, "eval_every": 10, "tile": 16, "seed": seed})
    h = xxhash.xxh3_64()
    for k, v in model.state_dict().items():
        h.update(k.encode())
        h.update(v.numpy().tobytes())
    return h.hexdigest()


@pytest.mark.parametrize("threads", [1, 2])
def test_training_in_process_repeats_to_the_bit(threads: int, monkeypatch):
    import torch

    monkeypatch.setenv("SPINUP_THREADS", str(threads))
    before = torch.get_num_threads()
    try:
        a, b, other = _weights_digest(threads, 0), _weights_digest(threads, 0), _weights_digest(threads, 1)
    finally:
        torch.set_num_threads(before)
    assert a == b, f"two trainings at {threads} thread(s) differ"
    assert other != a  # the seed is what changes them (the digest sees the weights)
