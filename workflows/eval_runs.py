"""Run an evaluation workflow through the engine and read its outputs: what every `spinup eval` table shares."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from spinup import runs
from spinup.errors import SpinupError
from store import Store

DEMO_JOB = Path(__file__).resolve().parent / "demo.toml"


def read_json(store: Store, outcome, name: str) -> dict[str, Any]:
    """Read output file `name` of a finished task's `outcome` from the store as JSON."""
    entry = outcome.outputs["entries"][name]
    return json.loads(store.objects.read_bytes(entry["digest"]))


def make_all(store: Store, executor, on_event, loaded) -> dict:
    """Make every node of a loaded job; raise SpinupError naming the first failed task and its log."""
    done = runs.make(loaded, store, executor, on_event)
    failed = [o for o in done.values() if o.status == "failed"]
    if failed:
        raise SpinupError(f"evaluation task {failed[0].node.task} ({failed[0].node.target}) failed: "
                          f"{failed[0].error}; log: {failed[0].log}")
    return done


def run_workflow(store: Store, executor, on_event, workflow: str, options: dict[str, Any], job: Path | None) -> dict:
    """Make `workflow` with `options` over `job`'s characters (the demo job's by default), no motions."""
    return make_all(store, executor, on_event, runs.load(job or DEMO_JOB, (), workflow=workflow, options=options,
                                                         motions=[]))
