"""Score a retargeted clip: the angle between each source bone's direction and the posed target bone.

The motion-consistency score that retarget writes (consistency.json) and `spinup eval` collects:
degrees, mean and max per bone, per bone group and overall. Groups are named by words in the
Mixamo bone names: arms (shoulders, arms, forearms, hands), legs (up-legs, legs, feet, toes),
head, and spine (hips, spine*, neck, and anything else).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tasks.motion.quaternions import unit

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

GROUPS = (("arms", ("Shoulder", "Arm", "Hand")), ("legs", ("UpLeg", "Leg", "Foot", "Toe")),
          ("head", ("Head",)), ("spine", ("Hips", "Spine", "Neck")))


def consistency(src_dirs: "np.ndarray", heads: "np.ndarray", tails: "np.ndarray", mapped: "np.ndarray",
                bones: tuple[str, ...]) -> dict:
    """Angles (degrees) between source directions and posed target bones: mean/max per bone, group, overall.

    src_dirs / heads / tails: (F, B, 3); mapped: (B,) bool, bones compared; bones: (B,) names.
    Returns a JSON-able dict {"bones": {name: {mean, max}}, "groups": {...}, "overall": {...},
    "frames": F, "units": "degrees"}; a group with no mapped bone has null values.
    """
    import numpy as np

    a = unit(np.asarray(src_dirs, float))
    b = unit(np.asarray(tails, float) - np.asarray(heads, float))
    ang = np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))  # (F, B)
    mapped = np.asarray(mapped, bool)

    def stats(cols: list[int]) -> dict:
        if not cols or ang.shape[0] == 0:
            return {"mean": None, "max": None, "bones": len(cols)}
        v = ang[:, cols]
        return {"mean": float(v.mean()), "max": float(v.max()), "bones": len(cols)}

    def group(name: str) -> str:
        return next(g for g, words in GROUPS if any(w in name for w in words) or g == "spine")

    cols = [i for i in range(len(bones)) if mapped[i]]
    return {
        "units": "degrees",
        "frames": int(ang.shape[0]),
        "bones": {bones[i]: stats([i]) for i in cols},
        "groups": {g: stats([i for i in cols if group(bones[i]) == g]) for g, _ in GROUPS},
        "overall": stats(cols),
    }
