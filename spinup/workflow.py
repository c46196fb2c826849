"""What a workflow module hands the engine: one `Workflow` object, named `WORKFLOW` at module level.

A workflow module defines `build(job) -> Graph` and ends with
`WORKFLOW = Workflow(build, tasks=..., presets=..., exports=...)`, passing the task catalog
(`tasks.STAGES`) and its presets; the engine itself never imports either.

The engine reads nothing else of the module (`spinup.job.workflow`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

# What each input file of a job must be, checked from its first bytes before anything is copied into
# the store (a job naming /etc/passwd as a drawing is refused, and its bytes are never echoed).
# A workflow whose inputs are something else passes its own `input_kinds` ({} checks nothing).
INPUT_KINDS: Mapping[str, str] = {"drawing": "image", "mask": "image", "bvh": "bvh"}


@dataclass(frozen=True)
class Workflow:
    """A workflow: how it builds its graph and what the engine needs to know about it.

    build        job -> Graph (spinup.graph), the DAG of the job's targets
    tasks        the task catalog: task name -> the module that defines it (imported on first use)
    presets      named parameter sets a job may pick: preset -> task -> fields ("default" is always there)
    exports      what `spinup export` also copies to readable paths: task -> file -> pattern
                 over {target}, {parent}, {leaf} (spinup.runs.readable_path)
    input_kinds  job input field -> the kind its bytes must sniff as ("image", "bvh")
    viewer       what the report's 3D viewer shows (spinup.report_viewer), or None for no viewer
    """

    build: Callable[[Any], Any]
    tasks: Mapping[str, str] = field(default_factory=dict)
    presets: Mapping[str, Mapping[str, Mapping[str, Any]]] = field(default_factory=dict)
    exports: Mapping[str, Mapping[str, str]] = field(default_factory=dict)
    input_kinds: Mapping[str, str] = field(default_factory=lambda: INPUT_KINDS)
    viewer: Mapping[str, Any] | None = None

    def all_presets(self) -> dict[str, Mapping[str, Mapping[str, Any]]]:
        """The presets a job may name: "default" (no overrides) plus the workflow's own."""
        return {"default": {}, **self.presets}
