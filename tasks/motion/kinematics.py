"""Skeleton kinematics as array functions: world poses, End Sites and the rest pose from local joints.

* Rotations are w-first unit quaternions ``(w, x, y, z)`` (math: tasks.motion.quaternions).
* World pose: ``pos[j] = pos[p] + Rw[p] @ t[j]`` and ``Rw[j] = Rw[p] @ R[j]`` for parent ``p``;
  joints are in depth-first order, so ``parents[j] < j`` and the root's parent is -1.

numpy is imported inside functions so that importing this module stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tasks.motion.quaternions import quat_mul, quat_rotate

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np


def forward_kinematics(parents, rotations, translations) -> tuple[np.ndarray, np.ndarray]:
    """World joint positions and rotations from local ones.

    parents: (J,) int, parent index per joint, -1 for a root, ``parents[j] < j``.
    rotations: (F, J, 4) local rotations, w-first unit quaternions.
    translations: (J, 3) or (F, J, 3) local translations (offset from the parent, in the parent's
        frame; for a root, its world position), file units.
    Returns ``(positions, world_rotations)``: (F, J, 3) world joint positions in file units and
    (F, J, 4) world rotations (w-first). ``pos[j] = pos[p] + Rw[p] t[j]``, ``Rw[j] = Rw[p] R[j]``.
    """
    import numpy as np

    parents = np.asarray(parents, dtype=np.int64)
    rot = np.asarray(rotations, dtype=np.float64)
    if rot.ndim != 3 or rot.shape[-1] != 4:
        raise ValueError(f"rotations must be (F, J, 4), got {rot.shape}")
    F, J = rot.shape[:2]
    trans = np.asarray(translations, dtype=np.float64)
    if trans.ndim == 2:
        trans = np.broadcast_to(trans, (F, J, 3))
    if trans.shape != (F, J, 3) or parents.shape != (J,):
        raise ValueError(f"shapes disagree: parents {parents.shape}, rotations {rot.shape}, translations {trans.shape}")
    pos = np.empty((F, J, 3))
    wrot = np.empty((F, J, 4))
    for j in range(J):
        p = int(parents[j])
        if p < 0:
            pos[:, j] = trans[:, j]
            wrot[:, j] = rot[:, j]
        elif p >= j:
            raise ValueError(f"parents must precede children: joint {j} has parent {p}")
        else:
            pos[:, j] = pos[:, p] + quat_rotate(wrot[:, p], trans[:, j])
            wrot[:, j] = quat_mul(wrot[:, p], rot[:, j])
    return pos, wrot


def end_site_positions(positions, world_rotations, end_parents, end_offsets) -> np.ndarray:
    """(F, E, 3) world positions of End Sites from FK output (F, J, 3) / (F, J, 4), (E,), (E, 3)."""
    import numpy as np

    ep = np.asarray(end_parents, dtype=np.int64)
    eo = np.asarray(end_offsets, dtype=np.float64).reshape(-1, 3)
    return positions[:, ep] + quat_rotate(world_rotations[:, ep], eo[None])


def rest_pose(parents, offsets, end_parents=(), end_offsets=None) -> tuple[np.ndarray, np.ndarray]:
    """(J, 3) joint and (E, 3) End Site positions with all rotations zero and translations = offsets."""
    import numpy as np

    offsets = np.asarray(offsets, dtype=np.float64)
    J = offsets.shape[0]
    ident = np.zeros((1, J, 4))
    ident[..., 0] = 1.0
    pos, wrot = forward_kinematics(parents, ident, offsets)
    eo = np.zeros((0, 3)) if end_offsets is None else end_offsets
    ends = end_site_positions(pos, wrot, list(end_parents), eo)
    return pos[0], ends[0]
