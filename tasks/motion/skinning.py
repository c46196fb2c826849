"""Pose the skinned character without Blender: the bone transforms of a retargeted frame and linear blend skinning.

What Blender's armature modifier computes for the scene tasks.blender.bpy_scene builds (bones not
connected, roll 0, pose keys from tasks.motion.retarget): each bone turns by its world delta
rotation `world[f, b]` about its head, the root's head goes to `hips[f]`, and every other head
follows its parent's transform. A vertex moves by the weighted mean of its bones' transforms, the
weights rounded to 1/4096 as tasks.blender.bpy_scene.bind stores them and divided by their sum
(vertices with a total weight below 1e-4 stay put, as in Blender). A test holds the result to
Blender's evaluated mesh.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def bone_transforms(bones: list[dict], world: np.ndarray, hips: np.ndarray) -> np.ndarray:
    """World transforms (B, 3, 4) of the bones of rig.json for one frame: (B, 4) world delta
    quaternions (w, x, y, z) and the (3,) root head position, pixels."""
    import numpy as np

    from tasks.motion.quaternions import quat_to_matrix

    names = [b["name"] for b in bones]
    rot = quat_to_matrix(np.asarray(world, np.float64))
    out = np.zeros((len(bones), 3, 4))
    for i, b in enumerate(bones):
        head = np.asarray(b["head"], np.float64)
        if b["parent"]:
            p = out[names.index(b["parent"])]
            new_head = p[:, :3] @ head + p[:, 3]
        else:
            new_head = np.asarray(hips, np.float64)
        out[i, :, :3] = rot[i]
        out[i, :, 3] = new_head - rot[i] @ head
    return out


class Skin:
    """(V, 3) rest vertices bound by (V, K) bone indices and weights; `pose(transforms)` gives (V, 3) posed vertices."""

    def __init__(self, verts: np.ndarray, index: np.ndarray, weight: np.ndarray):
        import numpy as np

        self.verts = np.asarray(verts, np.float64)
        q = np.rint(np.asarray(weight, np.float64) * 4096) / 4096
        total = q.sum(1, keepdims=True)
        self.bound = total[:, 0] > 1e-4
        self.index = np.asarray(index, np.int64)
        self.weight = np.where(self.bound[:, None], q / np.maximum(total, 1e-12), 0.0)

    def pose(self, transforms: np.ndarray) -> np.ndarray:
        """Posed (V, 3) vertices under (B, 3, 4) bone transforms."""
        import numpy as np

        blend = np.einsum("vk,vkij->vij", self.weight, transforms[self.index])
        posed = np.einsum("vij,vj->vi", blend[:, :, :3], self.verts) + blend[:, :, 3]
        return np.where(self.bound[:, None], posed, self.verts)
