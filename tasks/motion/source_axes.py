"""The source skeleton's axes: the fixed rotation M taking its up to +y, its left to +x and its facing to
+z, from its rest pose or from a posed frame, and whether its rest pose stands.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.motion.quaternions import unit

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np


def align_axes(rest: np.ndarray, hips: int, head: int, left: int, right: int,
               up: np.ndarray | None = None) -> np.ndarray:
    """Rotation M (3, 3) taking the source's left to +x, up to +y, facing to +z.

    rest: (J, 3) rest joint positions; hips / head / left / right: joint indices (left / right: the
    up-legs or shoulders). up: (3,) the source up vector (default: the axis, with sign, along which
    the head is farthest from the hips, as tasks.motion.bvh.guess_up_axis picks it).
    """
    import numpy as np

    rest = np.asarray(rest, float)
    if up is None:
        d = rest[head] - rest[hips]
        k = int(np.argmax(np.abs(d)))
        up = np.eye(3)[k] * (1.0 if d[k] >= 0 else -1.0)
    up = unit(np.asarray(up, float))
    lr = rest[left] - rest[right]
    lr = lr - np.dot(lr, up) * up
    if np.linalg.norm(lr) < 1e-9:
        raise InputError("retarget: the source's left and right joints coincide across its up axis; cannot tell its facing")
    lr = unit(lr)
    return np.stack([lr, up, np.cross(lr, up)])


def standing_rest(rest: np.ndarray, ix: Mapping[str, int]) -> bool:
    """Whether the (J, 3) rest pose stands: left and right apart across its up axis, both legs within 45° of down.

    A rest that does not (a Rokoko Studio export lies along +X) says nothing about how the joints
    are turned in a standing pose, so the twist and the leaf bones must not be measured from it.
    """
    import numpy as np

    try:
        M = align_axes(rest, ix["Hips"], ix["Head"], ix["LeftUpLeg"], ix["RightUpLeg"])
    except InputError:
        return False
    for s in ("Left", "Right"):
        end = ix.get(f"{s}Foot", ix[f"{s}Leg"])
        leg = unit(np.asarray(rest[end] - rest[ix[f"{s}UpLeg"]], float))
        if not np.dot(leg, -M[1]) > np.cos(np.radians(45)):
            return False
    return True


def posed_axes(pts: np.ndarray, hips: int, head: int, lefts: list[int], rights: list[int]) -> np.ndarray:
    """Rotation M (3, 3): the source's up to +y, its left to +x, its facing to +z, from posed points.

    pts: (J, 3) posed world points of one frame. Up is the signed coordinate axis nearest the
    hips -> head direction (BVH files are Y- or Z-up); left is the mean of the left - right
    differences of the given joint pairs (up-legs, then shoulders), across up.
    """
    import numpy as np

    d = pts[head] - pts[hips]
    k = int(np.argmax(np.abs(d)))
    up = np.eye(3)[k] * (1.0 if d[k] >= 0 else -1.0)
    lr = np.zeros(3)
    for a, b in zip(lefts, rights):
        v = pts[a] - pts[b]
        lr += v - np.dot(v, up) * up
    if np.linalg.norm(lr) < 1e-9 * max(float(np.ptp(pts, axis=0).max()), 1e-12):
        raise InputError("retarget: the source's left and right joints coincide across its up axis in its first "
                         "frame; cannot tell its facing")
    lr = unit(lr)
    return np.stack([lr, up, np.cross(lr, up)])
