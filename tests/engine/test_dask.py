"""The Dask executor builds the same outputs as the local one, and never submits cached tasks."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import TextJob, spinup, statuses

pytest.importorskip("distributed")


def test_dask_local_cluster_matches_local_executor(tmp_path: Path):
    TextJob(tmp_path)
    spinup("make", "job.toml", "--store", "local", "--report", "local.json", cwd=tmp_path)
    spinup("make", "job.toml", "--store", "dask", "--executor", "dask", "-j", "2",
               "--report", "dask.json", cwd=tmp_path)
    local = json.loads((tmp_path / "local.json").read_text())["outputs"]
    dask = json.loads((tmp_path / "dask.json").read_text())["outputs"]
    assert local == dask and len(dask) == 10
    assert set(statuses(tmp_path / "dask.json").values()) == {"ran"}
    logs = list((tmp_path / "dask" / "logs").glob("*.log"))
    assert len(logs) == 10 and all("pid=" in log.read_text() for log in logs)  # each task logged by a worker
    again = spinup("make", "job.toml", "--store", "dask", "--executor", "dask", "--report", "again.json",
                   cwd=tmp_path)
    assert set(statuses(tmp_path / "again.json").values()) == {"cached"}
    assert "start " not in again.stdout  # nothing was submitted
    spinup("--store", "dask", "store", "verify", cwd=tmp_path)
    shutil.rmtree(tmp_path / "local")
