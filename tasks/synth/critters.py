"""Non-biped test characters drawn with OpenCV: a four-legged pig (in profile) and a six-armed bug.

Each comes with exact joints in AnimatedDrawings' char_cfg.yaml layout and a retarget config in
AnimatedDrawings' format (``!!python/tuple`` tags). ``python -m tasks.synth.critters DIR`` writes
DIR/pig and DIR/bug (texture.png, mask.png, char_cfg.yaml, and four_legs.yaml / six_arms.yaml);
examples/characters/pig and bug were written that way.
"""

from __future__ import annotations

import sys
from pathlib import Path

PIG_SKELETON = [  # (name, (x, y), parent); the pig faces the viewer's left; root and hip coincide
    ("root", (300, 190), None), ("hip", (300, 190), "root"), ("torso", (175, 185), "hip"),
    ("neck", (95, 150), "torso"), ("left_ear", (110, 95), "neck"), ("right_ear", (80, 98), "neck"),
    ("tail", (375, 160), "hip"),
    ("left_hip_f", (185, 225), "torso"), ("left_knee_f", (188, 268), "left_hip_f"),
    ("left_foot_f", (190, 305), "left_knee_f"),
    ("right_hip_f", (155, 225), "torso"), ("right_knee_f", (152, 268), "right_hip_f"),
    ("right_foot_f", (150, 305), "right_knee_f"),
    ("left_hip_b", (335, 225), "hip"), ("left_knee_b", (338, 268), "left_hip_b"),
    ("left_foot_b", (340, 305), "left_knee_b"),
    ("right_hip_b", (305, 225), "hip"), ("right_knee_b", (302, 268), "right_hip_b"),
    ("right_foot_b", (300, 305), "right_knee_b"),
]

BUG_SKELETON = [  # frontal; the character's left is the viewer's right
    ("root", (200, 300), None), ("hip", (200, 300), "root"), ("torso", (200, 215), "hip"),
    ("neck", (200, 130), "torso"),
    *[(f"{s}_{j}{k}", (200 + sx * dx, y + dy), p)
      for k, y in ((1, 185), (2, 225), (3, 265))
      for s, sx in (("left", 1), ("right", -1))
      for j, dx, dy, p in (("shoulder", 30, 0, "torso"), ("elbow", 80, -10 + 10 * k, f"{s}_shoulder{k}"),
                           ("hand", 125, -25 + 20 * k, f"{s}_elbow{k}"))],
    *[(f"{s}_{j}", (200 + sx * dx, y), p) for s, sx in (("left", 1), ("right", -1))
      for j, dx, y, p in (("hip", 22, 320, "root"), ("knee", 28, 380, f"{s}_hip"), ("foot", 30, 440, f"{s}_knee"))],
]


def _thick(img, mask, a, b, width: int, color) -> None:
    import cv2

    a, b = tuple(int(v) for v in a), tuple(int(v) for v in b)
    cv2.line(img, a, b, color, width, cv2.LINE_AA)
    cv2.line(mask, a, b, 255, width)


def draw_pig(size=(480, 360)):
    """(H, W, 3) uint8 RGB drawing, (H, W) uint8 0/255 mask and the joint list of the pig."""
    import cv2
    import numpy as np

    w, h = size
    img = np.full((h, w, 3), 250, np.uint8)
    mask = np.zeros((h, w), np.uint8)
    pink, dark = (245, 160, 180), (60, 30, 40)
    j = {n: p for n, p, _ in PIG_SKELETON}
    for leg in ("left_hip_b", "left_hip_f", "right_hip_b", "right_hip_f"):
        side, _, end = leg.partition("_hip_")
        pts = [j[leg], j[f"{side}_knee_{end}"], j[f"{side}_foot_{end}"]]
        for a, b in zip(pts, pts[1:]):
            _thick(img, mask, a, b, 20, pink)
    cv2.ellipse(img, (245, 185), (135, 62), 0, 0, 360, pink, -1, cv2.LINE_AA)
    cv2.ellipse(mask, (245, 185), (135, 62), 0, 0, 360, 255, -1)
    cv2.circle(img, (100, 150), 48, pink, -1, cv2.LINE_AA)
    cv2.circle(mask, (100, 150), 48, 255, -1)
    for ear in ("left_ear", "right_ear"):
        x, y = j[ear]
        tri = np.array([[x - 14, y + 22], [x + 14, y + 22], [x, y - 6]], np.int32)
        cv2.fillPoly(img, [tri], pink, cv2.LINE_AA)
        cv2.fillPoly(mask, [tri], 255)
    _thick(img, mask, (365, 175), j["tail"], 9, pink)
    cv2.ellipse(img, (58, 160), (14, 18), 0, 0, 360, (235, 120, 150), -1, cv2.LINE_AA)  # snout
    cv2.ellipse(mask, (58, 160), (14, 18), 0, 0, 360, 255, -1)
    cv2.circle(img, (90, 135), 5, dark, -1, cv2.LINE_AA)  # eye
    return _outline(img, mask, dark), mask, PIG_SKELETON


def draw_bug(size=(400, 480)):
    """(H, W, 3) uint8 RGB drawing, (H, W) uint8 0/255 mask and the joint list of the six-armed bug."""
    import cv2
    import numpy as np

    w, h = size
    img = np.full((h, w, 3), 250, np.uint8)
    mask = np.zeros((h, w), np.uint8)
    green, dark = (120, 200, 90), (30, 50, 20)
    j = {n: p for n, p, _ in BUG_SKELETON}
    for s in ("left", "right"):
        for k in (1, 2, 3):
            pts = [j[f"{s}_shoulder{k}"], j[f"{s}_elbow{k}"], j[f"{s}_hand{k}"]]
            for a, b in zip(pts, pts[1:]):
                _thick(img, mask, a, b, 14, green)
        pts = [j[f"{s}_hip"], j[f"{s}_knee"], j[f"{s}_foot"]]
        for a, b in zip(pts, pts[1:]):
            _thick(img, mask, a, b, 20, green)
    cv2.ellipse(img, (200, 240), (48, 95), 0, 0, 360, green, -1, cv2.LINE_AA)
    cv2.ellipse(mask, (200, 240), (48, 95), 0, 0, 360, 255, -1)
    cv2.circle(img, (200, 112), 42, green, -1, cv2.LINE_AA)
    cv2.circle(mask, (200, 112), 42, 255, -1)
    for x in (185, 215):
        cv2.circle(img, (x, 105), 7, dark, -1, cv2.LINE_AA)
    return _outline(img, mask, dark), mask, BUG_SKELETON


def _outline(img, mask, color):
    """Ink the mask's outline, as a child's line drawing would have it."""
    import cv2

    contours, _ = cv2.findContours((mask > 0).astype("uint8"), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    cv2.drawContours(img, contours, -1, color, 3, cv2.LINE_AA)
    return img


def char_cfg_text(skeleton, size) -> str:
    """An AnimatedDrawings char_cfg.yaml for a joint list and (W, H) image size."""
    lines = [f"height: {size[1]}", "skeleton:"]
    for name, (x, y), parent in skeleton:
        lines += [f"- loc:\n  - {x}\n  - {y}", f"  name: {name}", f"  parent: {parent if parent else 'null'}"]
    return "\n".join(lines + [f"width: {size[0]}", ""])


def _tuple_map(pairs: dict[str, tuple[str, str]]) -> list[str]:
    out = ["char_joint_bvh_joints_mapping:"]
    for k, (a, b) in pairs.items():
        out += [f"  {k}: !!python/tuple", f"  - {a}", f"  - {b}"]
    return out


def retarget_text(kind: str) -> str:
    """An AnimatedDrawings-format retarget config: 'four_legs' (as its four_legs.yaml) or 'six_arms'."""
    head = ["char_starting_location: [0.0, -0.2, -0.5]", "bvh_projection_bodypart_groups:",
            "- bvh_joint_names: [RightShoulder, RightArm, RightForeArm, RightHand, RightHandEnd, LeftShoulder, "
            "LeftArm, LeftForeArm, LeftHand, LeftHandEnd]", "  method: pca", "  name: Upper Limbs",
            "- bvh_joint_names: [RightUpLeg, RightLeg, RightFoot, RightToeBase, LeftUpLeg, LeftLeg, LeftFoot, "
            "LeftToeBase]", f"  method: {'sagittal' if kind == 'four_legs' else 'pca'}", "  name: Lower Limbs",
            "- bvh_joint_names: [Hips, Spine, Spine1, Spine2, Spine3, Neck, Head]",
            f"  method: {'sagittal' if kind == 'four_legs' else 'frontal'}", "  name: Trunk"]
    if kind == "four_legs":
        legs = [(s, e) for e in ("f", "b") for s in ("left", "right")]
        pairs = {f"{s}_{j}_{e}": (f"{s.title()}{a}", f"{s.title()}{b}") for s, e in legs
                 for j, a, b in (("knee", "UpLeg", "Leg"), ("foot", "Leg", "Foot"))}
        pairs["neck"] = ("Hips", "Neck")
        groups = [("Hips", ["right_hip_b", "left_hip_b", "right_hip_f", "left_hip_f", "hip", "torso", "neck"])] + [
            (f"{s.title()}Foot", [f"{s}_knee_{e}", f"{s}_foot_{e}"]) for s, e in legs]
        chains = [[f"{s}_foot_{e}", f"{s}_knee_{e}", f"{s}_hip_{e}"] for s, e in legs]
    else:
        pairs = {f"{s}_{j}{k}": (f"{s.title()}{a}", f"{s.title()}{b}") for s in ("left", "right") for k in (1, 2, 3)
                 for j, a, b in (("elbow", "Arm", "ForeArm"), ("hand", "ForeArm", "Hand"))}
        pairs.update({f"{s}_{j}": (f"{s.title()}{a}", f"{s.title()}{b}") for s in ("left", "right")
                      for j, a, b in (("knee", "UpLeg", "Leg"), ("foot", "Leg", "Foot"))})
        pairs.update(torso=("Hips", "Spine3"), neck=("Hips", "Neck"))
        groups = [("Hips", ["hip", "torso", "neck"] + [f"{s}_shoulder{k}" for s in ("left", "right") for k in (1, 2, 3)]
                   + ["left_hip", "right_hip"])] + [
            (f"{s.title()}Hand", [f"{s}_elbow{k}", f"{s}_hand{k}"]) for s in ("left", "right") for k in (1, 2, 3)] + [
            (f"{s.title()}Foot", [f"{s}_knee", f"{s}_foot"]) for s in ("left", "right")]
        chains = [[f"{s}_foot", f"{s}_knee", f"{s}_hip"] for s in ("left", "right")]
    body = ["char_bodypart_groups:"]
    for driver, joints in groups:
        body += [f"- bvh_depth_drivers: [{driver}]", f"  char_joints: [{', '.join(joints)}]"]
    body += ["char_bvh_root_offset:", "  bvh_projection_bodypart_group_for_offset: Lower Limbs",
             "  bvh_joints:", "  - [RightFoot, RightLeg, RightUpLeg]", "  - [LeftFoot, LeftLeg, LeftUpLeg]",
             "  char_joints:", *[f"  - [{', '.join(c)}]" for c in chains]]
    return "\n".join(head + body + _tuple_map(pairs) + ["char_runtime_checks: []", ""])


def write_character(directory: Path, kind: str) -> Path:
    """Write the pig ('pig') or the bug ('bug') with its char_cfg.yaml and retarget config into directory."""
    from tasks.common.raster import write_png

    directory.mkdir(parents=True, exist_ok=True)
    img, mask, skel = draw_pig() if kind == "pig" else draw_bug()
    write_png(directory / "texture.png", img)
    write_png(directory / "mask.png", mask > 0)
    (directory / "char_cfg.yaml").write_text(char_cfg_text(skel, (img.shape[1], img.shape[0])), encoding="utf-8")
    name = "four_legs.yaml" if kind == "pig" else "six_arms.yaml"
    (directory / name).write_text(retarget_text("four_legs" if kind == "pig" else "six_arms"), encoding="utf-8")
    return directory


if __name__ == "__main__":  # pragma: no cover
    out = Path(sys.argv[1] if len(sys.argv) > 1 else "examples/characters")
    for k in ("pig", "bug"):
        print(write_character(out / k, k))
