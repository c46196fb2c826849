"""The 16-joint skeleton of AnimatedDrawings: names, parents, reading char_cfg.yaml, drawing it.

Joint positions are (x, y) in pixels with pixel centres at integer coordinates; "right" is the
character's right, which is the viewer's left in a frontal drawing.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.common.char_cfg import joint_locations, parse_yaml

if TYPE_CHECKING:
    import numpy as np

PARENTS: dict[str, str | None] = {
    "root": None,
    "hip": "root",
    "torso": "hip",
    "neck": "torso",
    "right_shoulder": "torso",
    "right_elbow": "right_shoulder",
    "right_hand": "right_elbow",
    "left_shoulder": "torso",
    "left_elbow": "left_shoulder",
    "left_hand": "left_elbow",
    "right_hip": "root",
    "right_knee": "right_hip",
    "right_foot": "right_knee",
    "left_hip": "root",
    "left_knee": "left_hip",
    "left_foot": "left_knee",
}
JOINT_NAMES: tuple[str, ...] = tuple(PARENTS)
SIDE_COLORS = {"right": (40, 80, 255), "left": (255, 40, 40)}  # RGB; the spine is yellow


def read_joints(path: Path, image_size: tuple[int, int], role: str = "joints") -> dict[str, tuple[float, float]]:
    """Read the 16 joints of a char_cfg.yaml for an image of (W, H) `image_size`; check names and bounds."""
    locs, size = joint_locations(parse_yaml(path, role), role)
    w, h = image_size
    if size is not None and size != (w, h):
        raise InputError(
            f"{role}: char_cfg is for a {size[0]}x{size[1]} image but the drawing is {w}x{h}; expected the same size"
        )
    missing = [n for n in JOINT_NAMES if n not in locs]
    if missing:
        raise InputError(
            f"{role}: {len(missing)} joint(s) missing ({', '.join(missing)}); expected all of {', '.join(JOINT_NAMES)}"
        )
    for name in JOINT_NAMES:
        x, y = locs[name]
        # Half a pixel of slack: annotators click on the last pixel's far edge.
        if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
            raise InputError(
                f"{role}: joint {name} at ({x:g}, {y:g}) lies outside the {w}x{h} drawing; "
                f"expected 0 <= x < {w}, 0 <= y < {h}"
            )
    return {n: locs[n] for n in JOINT_NAMES}


def joints_array(joints: dict[str, tuple[float, float]]) -> np.ndarray:
    """Stack joints in JOINT_NAMES order; returns (16, 2) float64."""
    import numpy as np

    return np.array([joints[n] for n in JOINT_NAMES], np.float64)


def joints_dict(xy: np.ndarray, decimals: int = 3) -> dict[str, list[float]]:
    """Name the rows of a (16, 2) array, rounded to `decimals` for stable JSON bytes."""
    return {n: [round(float(x), decimals), round(float(y), decimals)] for n, (x, y) in zip(JOINT_NAMES, xy)}


def draw_skeleton(rgb: np.ndarray, xy: np.ndarray, radius: int = 4) -> np.ndarray:
    """Draw bones and (16, 2) joints on a copy of (H, W, 3) uint8 `rgb`: right side blue, left red."""
    import cv2

    out = rgb.copy()
    index = {n: i for i, n in enumerate(JOINT_NAMES)}
    pts = [(int(round(x)), int(round(y))) for x, y in xy]
    for name, parent in PARENTS.items():
        if parent is not None:
            cv2.line(out, pts[index[name]], pts[index[parent]], (0, 200, 0), 2, cv2.LINE_AA)
    for name, p in zip(JOINT_NAMES, pts):
        color = SIDE_COLORS.get(name.split("_")[0], (255, 200, 0))
        cv2.circle(out, p, radius, color, -1, cv2.LINE_AA)
        cv2.circle(out, p, radius, (0, 0, 0), 1, cv2.LINE_AA)
    return out
