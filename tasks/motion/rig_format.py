"""The rig's files and their reader: what every consumer of a rig (retarget, keyframe, render) imports.

rig.json: {"format", "side", "bones": [{"name", "parent", "head", "tail"}], "weights": method,
"unweighted_by_bone_heat": count}; weights.npz: index (N, 4) int64, weight (N, 4) float64.

A module apart from tasks.motion.rig: the file layout its consumers share, not the rig's algorithm.
An edit to rig re-keys only rig, and its consumers re-run only when the rig's bytes change
(early cut-off).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

RIG_FORMAT = "spinup.rig/1"


def load_rig(rig: Path) -> tuple[dict, np.ndarray, np.ndarray]:
    """Read rig.json and weights.npz: the document, (N, 4) bone index, (N, 4) weight."""
    import numpy as np

    doc = json.loads((Path(rig) / "rig.json").read_text(encoding="utf-8"))
    with np.load(Path(rig) / "weights.npz") as z:
        return doc, z["index"], z["weight"]
