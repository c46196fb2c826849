"""The regression job through the engine into the persistent test store; fails when a result got worse.

Cold (empty store) it builds everything (minutes); with nothing changed it is all cache hits
(seconds). Store: $SPINUP_TEST_STORE, else ~/.cache/spinup/test-store. Baseline:
tests/regress/baseline.json (`make regress-update` rewrites it). Report: out/regress/report.json.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[2]))

from tests.regress import harness  # noqa: E402


@pytest.mark.regress
def test_no_result_got_worse(capsys):
    res = harness.run(jobs=int(os.environ.get("JOBS", "2")))
    with capsys.disabled():
        print("\n" + harness.summary(res, only_notable=True) + f"\nreport: {harness.REPORT}")
    assert res.ok, "\n".join([harness.failure_line(r) for r in res.rows if r.failed] + res.failed_tasks)
