"""Bones for any joint tree (tasks.common.joint_tree): one bone per drawn joint, following the drawing's tree.

The root bone is named by the root joint: it starts at the root and points up a little (it carries
the pelvis orientation, not a direction). Every other joint j gives the bone j, from its parent
joint to j (AnimatedDrawings' convention: a bone is named by its distal joint). A joint that
coincides with its parent (AnimatedDrawings puts hip on root) gets no bone: its children hang off
its parent's bone. Joints are lifted into the mesh like the biped's (tasks.motion.rig.lift_joints).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

MIN_BONE = 1.0  # pixels; Blender drops shorter bones


def tree_layout(names: tuple[str, ...], parents: dict[str, str | None], j3: dict[str, np.ndarray],
                covered: np.ndarray) -> list[dict]:
    """[{name, parent, head, tail}] for lifted joints {name: (3,)} of a joint tree (names parent-first)."""
    import numpy as np

    root = next(n for n in names if parents[n] is None)
    span = float(np.ptp(np.array(list(j3.values()))[:, :2], axis=0).max())
    bone_of: dict[str, str] = {root: root}
    out = [{"name": root, "parent": None, "head": j3[root],
            "tail": j3[root] + np.array([0.0, max(0.08 * span, 2 * MIN_BONE), 0.0])}]
    for n in names:
        p = parents[n]
        if p is None:
            continue
        if np.linalg.norm(j3[n] - j3[p]) < MIN_BONE:
            bone_of[n] = bone_of[p]
            continue
        out.append({"name": n, "parent": bone_of[p], "head": j3[p], "tail": j3[n]})
        bone_of[n] = n
    return [{"name": b["name"], "parent": b["parent"], "head": np.asarray(b["head"], float).round(4).tolist(),
             "tail": np.asarray(b["tail"], float).round(4).tolist()} for b in out]
