"""Named parameter sets a job picks with ``preset = "..."``; job [params] tables override them.

Each preset maps task name -> {field: value}; fields not named keep the task's own defaults.
"""

from __future__ import annotations

from typing import Any

PRESETS: dict[str, dict[str, dict[str, Any]]] = {
    # The task defaults: the paper's working resolution (512²) and our measured stage settings.
    "default": {},
    # Same stages, chosen for turnaround on a 2-core CPU; later stages add their fast settings here.
    "fast": {},
    # The authors' settings where they differ from ours (kept for comparison runs).
    "paper": {},
    # Small images for end-to-end tests: every stage runs, in seconds.
    "tiny": {
        "prepare": {"resolution": 128},
        "coarse_shape": {"resolution": 128},
        "cut": {"max_faces": 20_000},
        "colorize": {"turntable_views": 4, "turntable_size": 128},
    },
}
