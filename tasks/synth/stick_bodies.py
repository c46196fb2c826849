"""Bipeds whose body is not a human trunk, drawn with OpenCV: a bulb and a blob with stick limbs, and a
thick-limbed human-like figure (issue 28's test characters for part-aware skinning).

In the bulb and the blob the AnimatedDrawings joints sit as a child's drawing and the keypoint
net place them: shoulders and hips deep inside the body, the sticks leaving it far from them.
The thick figure has the human layout (shoulders and hips at the trunk's edge, limbs as wide as
half the trunk) and must still bend there. ``draw_body(kind)`` returns the drawing, its mask and
its 16 joints; ``write_body(DIR, kind)`` writes texture.png, mask.png and char_cfg.yaml as
examples/characters/<name>/ holds them.
"""

from __future__ import annotations

from pathlib import Path

KINDS = ("bulb", "blob", "thick")


def _joints(kind: str) -> dict[str, tuple[float, float]]:
    """The 16 drawing joints (x, y pixels of a 256-pixel image; the character's left at larger x)."""
    if kind == "bulb":  # garlic-like: a tall bulb, arms up from its shoulders, legs from its bottom
        c, arm, leg = 128, [(40, 105), (75, 72), (98, 48)], [(24, 170), (30, 206), (36, 238)]
        spine = {"root": (c, 165), "hip": (c, 165), "torso": (c, 120), "neck": (c, 80)}
    elif kind == "blob":  # a round blob, short arms out to the sides, short legs below
        c, arm, leg = 128, [(38, 128), (82, 122), (104, 104)], [(26, 170), (30, 212), (34, 240)]
        spine = {"root": (c, 160), "hip": (c, 160), "torso": (c, 125), "neck": (c, 95)}
    else:  # thick: head, a trunk, limbs half as wide as it, shoulders and hips at its edge
        c, arm, leg = 128, [(34, 86), (62, 118), (84, 146)], [(18, 154), (22, 196), (26, 234)]
        spine = {"root": (c, 150), "hip": (c, 150), "torso": (c, 112), "neck": (c, 78)}
    out = dict(spine)
    for side, sx in (("left", 1), ("right", -1)):
        for name, (dx, y) in zip(("shoulder", "elbow", "hand"), arm):
            out[f"{side}_{name}"] = (c + sx * dx, y)
        for name, (dx, y) in zip(("hip", "knee", "foot"), leg):
            out[f"{side}_{name}"] = (c + sx * dx, y)
    return out


def draw_body(kind: str, size: int = 256):
    """(S, S, 3) uint8 RGB drawing, (S, S) bool mask and {joint: (x, y)} of a 'bulb', 'blob' or 'thick' character."""
    import cv2
    import numpy as np

    if kind not in KINDS:
        raise ValueError(f"draw_body: kind {kind!r}; expected one of {', '.join(KINDS)}")
    k = size / 256
    j = {n: (x * k, y * k) for n, (x, y) in _joints(kind).items()}
    img = np.full((size, size, 3), 248, np.uint8)
    mask = np.zeros((size, size), np.uint8)
    colour, limb_colour, ink = (235, 225, 200), (120, 90, 60), (40, 30, 30)

    def P(p):
        return int(round(p[0])), int(round(p[1]))

    def limbs(width: int) -> None:
        for s in ("left", "right"):
            for a, b in (("shoulder", "elbow"), ("elbow", "hand"), ("hip", "knee"), ("knee", "foot")):
                cv2.line(img, P(j[f"{s}_{a}"]), P(j[f"{s}_{b}"]), limb_colour, max(1, int(width * k)), cv2.LINE_AA)
                cv2.line(mask, P(j[f"{s}_{a}"]), P(j[f"{s}_{b}"]), 255, max(1, int(width * k)))

    if kind == "bulb":
        limbs(5)
        body = [((128, 135), (72, 70)), ((128, 62), (26, 30))]  # the bulb and its tip
        for (cx, cy), (ax, ay) in body:
            cv2.ellipse(img, P((cx * k, cy * k)), P((ax * k, ay * k)), 0, 0, 360, colour, -1, cv2.LINE_AA)
            cv2.ellipse(mask, P((cx * k, cy * k)), P((ax * k, ay * k)), 0, 0, 360, 255, -1)
    elif kind == "blob":
        limbs(7)
        cv2.circle(img, P((128 * k, 128 * k)), int(72 * k), colour, -1, cv2.LINE_AA)
        cv2.circle(mask, P((128 * k, 128 * k)), int(72 * k), 255, -1)
    else:
        limbs(24)
        cv2.circle(img, P((128 * k, 48 * k)), int(30 * k), colour, -1, cv2.LINE_AA)
        cv2.circle(mask, P((128 * k, 48 * k)), int(30 * k), 255, -1)
        cv2.rectangle(img, P((86 * k, 74 * k)), P((170 * k, 160 * k)), colour, -1)
        cv2.rectangle(mask, P((86 * k, 74 * k)), P((170 * k, 160 * k)), 255, -1)
    for x in (116, 140):  # eyes
        cv2.circle(img, P((x * k, (50 if kind == "thick" else 110) * k)), max(1, int(5 * k)), ink, -1, cv2.LINE_AA)
    contours, _ = cv2.findContours((mask > 0).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, ink, max(1, int(2 * k)), cv2.LINE_AA)
    return img, mask > 0, j


def write_body(directory: Path, kind: str, size: int = 256) -> Path:
    """Write texture.png, mask.png and char_cfg.yaml of one character into `directory`; return it."""
    from tasks.common.joints import JOINT_NAMES, PARENTS
    from tasks.common.raster import write_png
    from tasks.synth.critters import char_cfg_text

    directory.mkdir(parents=True, exist_ok=True)
    img, mask, j = draw_body(kind, size)
    write_png(directory / "texture.png", img)
    write_png(directory / "mask.png", mask)
    skel = [(n, tuple(int(round(v)) for v in j[n]), PARENTS[n]) for n in JOINT_NAMES]
    (directory / "char_cfg.yaml").write_text(char_cfg_text(skel, (size, size)), encoding="utf-8")
    return directory
