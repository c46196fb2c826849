"""Quaternion math for the motion stages: products, rotations, conversions, interpolation, sign continuity.

* Quaternions are ``(w, x, y, z)``, scalar first, unit length; every function broadcasts over
  leading axes (..., 4).
* ``q`` and ``-q`` are the same rotation: `matrix_to_quat` returns w >= 0, `continuous` picks the
  signs along a clip so consecutive keys interpolate the short way.

numpy is imported inside functions so that importing this module stays light.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np


def unit(v: np.ndarray) -> np.ndarray:
    """Normalise (..., n) vectors or quaternions along the last axis (zero vectors stay zero)."""
    import numpy as np

    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 0, n, 1.0)


def quat_mul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Hamilton product of (..., 4) quaternions, broadcasting."""
    import numpy as np

    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bw - ax * bx - ay * by - az * bz,
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
    ], axis=-1)


def quat_conj(q: np.ndarray) -> np.ndarray:
    """Conjugate of (..., 4) quaternions: the inverse rotation of a unit quaternion."""
    return q * [1.0, -1.0, -1.0, -1.0]


def quat_rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Rotate (..., 3) vectors v by (..., 4) unit quaternions q, broadcasting."""
    import numpy as np

    w = q[..., :1]
    u = q[..., 1:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def quat_to_matrix(q: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions -> (..., 3, 3) rotation matrices."""
    import numpy as np

    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
        np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
        np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1),
    ], -2)


def matrix_to_quat(m: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions with w >= 0 (Shepperd's method).

    Each matrix divides by the largest of its four candidate terms, so no case loses precision."""
    import numpy as np

    m = np.asarray(m, float)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    c = np.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    k = np.argmax(c, axis=-1)
    r = np.sqrt(np.take_along_axis(c, k[..., None], -1)[..., 0]) / 2
    f = 1 / (4 * r)
    d = (m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1])  # 4wx, 4wy, 4wz
    s = (m[..., 0, 1] + m[..., 1, 0], m[..., 0, 2] + m[..., 2, 0], m[..., 1, 2] + m[..., 2, 1])  # 4xy, 4xz, 4yz
    cases = np.stack([np.stack([r, d[0] * f, d[1] * f, d[2] * f], -1),
                      np.stack([d[0] * f, r, s[0] * f, s[1] * f], -1),
                      np.stack([d[1] * f, s[0] * f, r, s[2] * f], -1),
                      np.stack([d[2] * f, s[1] * f, s[2] * f, r], -1)], -2)  # (..., case, 4)
    q = np.take_along_axis(cases, k[..., None, None], -2)[..., 0, :]
    return unit(np.where(q[..., :1] < 0, -q, q))


def quat_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Minimal rotations (..., 4) taking directions a (..., 3) to b (..., 3); 180° turns pick a perpendicular axis."""
    import numpy as np

    a, b = np.broadcast_arrays(unit(np.asarray(a, float)), unit(np.asarray(b, float)))
    q = np.concatenate([1.0 + np.sum(a * b, axis=-1, keepdims=True), np.cross(a, b)], axis=-1)
    anti = np.linalg.norm(q, axis=-1) < 1e-9
    if np.any(anti):
        aa = a[anti]
        perp = np.cross(aa, np.where(np.abs(aa[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]]))
        q[anti] = np.concatenate([np.zeros((len(aa), 1)), perp], axis=-1)
    return unit(q)


def slerp(q0: np.ndarray, q1: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Spherical interpolation of (..., 4) quaternions with weights w (...,) in [0, 1]."""
    import numpy as np

    w = np.asarray(w, float)[..., None]
    dot = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(dot < 0, -q1, q1)
    dot = np.clip(np.abs(dot), 0.0, 1.0)
    theta = np.arccos(dot)
    sin = np.sin(theta)
    small = sin < 1e-6
    a = np.where(small, 1.0 - w, np.sin((1.0 - w) * theta) / np.where(small, 1.0, sin))
    b = np.where(small, w, np.sin(w * theta) / np.where(small, 1.0, sin))
    return unit(a * q0 + b * q1)


def continuous(q: np.ndarray) -> np.ndarray:
    """Flip signs along axis 0 of (F, ..., 4) so consecutive quaternions agree (w >= 0 at frame 0)."""
    import numpy as np

    q = np.where(q[:1, ..., :1] < 0, -q, q) if len(q) else q
    if len(q) > 1:
        flips = np.cumprod(np.where(np.sum(q[1:] * q[:-1], axis=-1) < 0, -1.0, 1.0), axis=0)
        q = np.concatenate([q[:1], q[1:] * flips[..., None]])
    return q
