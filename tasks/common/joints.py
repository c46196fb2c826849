"""The 16-joint skeleton of AnimatedDrawings: names, parents, reading char_cfg.yaml, drawing it.

Joint positions are (x, y) in pixels with pixel centres at integer coordinates; "right" is the
character's right, which is the viewer's left in a frontal drawing.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.errors import InputError, shown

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


def _parse_yaml(path: Path, role: str) -> Any:
    """Load a YAML (or JSON) file, or raise InputError with the parser's one-line reason."""
    import yaml

    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError(f"{role}: file {path} does not exist; expected a char_cfg.yaml") from None
    except (OSError, UnicodeDecodeError) as e:
        why = e.__class__.__name__
        raise InputError(f"{role}: cannot read {path} as text ({why}); expected a char_cfg.yaml") from None
    from tasks.common.joint_tree import check_yaml  # (joint_tree imports this module)

    try:
        check_yaml(text, role, "a char_cfg.yaml")
        return yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(e, "problem", None) or e.__class__.__name__).split())
        raise InputError(f"{role}: malformed YAML in {path}{where} ({problem}); expected a char_cfg.yaml") from None


def _as_point(value: Any, name: str, role: str) -> tuple[float, float]:
    """Check that `value` is an [x, y] pair of numbers."""
    ok = isinstance(value, (list, tuple)) and len(value) == 2
    ok = ok and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)
    if not ok:
        raise InputError(f"{role}: joint {name} has loc {shown(value)}; expected [x, y] in pixels")
    return float(value[0]), float(value[1])


def _locations(doc: Any, role: str) -> tuple[dict[str, tuple[float, float]], tuple[int, int] | None]:
    """Pull {name: (x, y)} and the declared (width, height) out of a char_cfg or joints.json document."""
    if not isinstance(doc, dict):
        raise InputError(f"{role}: top level is {type(doc).__name__}; expected a mapping with a 'skeleton' list")
    locs: dict[str, tuple[float, float]] = {}
    if isinstance(doc.get("joints"), dict):  # our own joints.json
        for name, loc in doc["joints"].items():
            locs[str(name)] = _as_point(loc, name, role)
        size = doc.get("size")
    elif isinstance(doc.get("skeleton"), list):  # AnimatedDrawings char_cfg.yaml
        for item in doc["skeleton"]:
            if not isinstance(item, dict) or "name" not in item or "loc" not in item:
                raise InputError(
                    f"{role}: skeleton entry {shown(item)} lacks 'name' or 'loc'; expected {{name, loc, parent}}"
                )
            locs[str(item["name"])] = _as_point(item["loc"], item["name"], role)
        size = [doc["width"], doc["height"]] if "width" in doc and "height" in doc else None
    else:
        keys = ", ".join(map(str, doc)) or "none"
        raise InputError(f"{role}: no 'skeleton' list (keys: {keys}); expected a char_cfg.yaml")
    if size is not None:
        try:
            size = (int(size[0]), int(size[1]))
        except (TypeError, ValueError, IndexError):
            raise InputError(f"{role}: width/height {shown(size)} are not integers; expected pixels") from None
    return locs, size


def read_joints(path: Path, image_size: tuple[int, int], role: str = "joints") -> dict[str, tuple[float, float]]:
    """Read the 16 joints of a char_cfg.yaml for an image of (W, H) `image_size`; check names and bounds."""
    locs, size = _locations(_parse_yaml(path, role), role)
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
