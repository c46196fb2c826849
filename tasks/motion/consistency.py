"""Score a retargeted clip: the angle between each source bone's direction and the posed target bone.

The motion-consistency score that retarget writes (consistency.json) and `spinup eval` collects:
degrees, mean and max per bone, per bone group and overall. Groups are named by words in the
bone names: Mixamo's CamelCase words for the biped (arms: shoulders, arms, forearms, hands; legs:
up-legs, legs, feet, toes; head; spine: hips, spine*, neck), and for any other joint tree the
AnimatedDrawings-style snake_case words of its joints (arms: shoulder, elbow, wrist, hand, arm;
legs: knee, foot, ankle, toe, leg, and a left_/right_ hip; head: head, ear, eye, nose; everything
else, the root hip, torso, neck and tail among them, is spine).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from tasks.motion.quaternions import unit

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

GROUPS = (("arms", ("Shoulder", "Arm", "Hand")), ("legs", ("UpLeg", "Leg", "Foot", "Toe")),
          ("head", ("Head",)), ("spine", ("Hips", "Spine", "Neck")))
TREE_WORDS = (("arms", {"shoulder", "elbow", "wrist", "hand", "arm", "forearm"}),
              ("legs", {"knee", "foot", "ankle", "toe", "leg", "thigh"}), ("head", {"head", "ear", "eye", "nose"}))


def bone_group(name: str) -> str:
    """Return the group (arms, legs, head, spine) of a bone named like Mixamo or like a joint-tree joint."""
    import re

    if name == name.lower():  # a joint tree's snake_case name (Mixamo names are CamelCase), e.g. right_hip_b
        words = set(re.split(r"[^a-z]+", name.lower()))
        if "hip" in words and words & {"left", "right"}:
            return "legs"
        return next((g for g, w in TREE_WORDS if words & w), "spine")
    return next(g for g, words in GROUPS if any(w in name for w in words) or g == "spine")


def consistency(src_dirs: np.ndarray, heads: np.ndarray, tails: np.ndarray, mapped: np.ndarray,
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

    cols = [i for i in range(len(bones)) if mapped[i]]
    return {
        "units": "degrees",
        "frames": int(ang.shape[0]),
        "bones": {bones[i]: stats([i]) for i in cols},
        "groups": {g: stats([i for i in cols if bone_group(bones[i]) == g]) for g, _ in GROUPS},
        "overall": stats(cols),
    }
