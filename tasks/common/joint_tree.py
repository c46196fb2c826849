"""Any AnimatedDrawings joint tree (pigs, six-armed bugs, ...) and AnimatedDrawings retarget configs.

A char_cfg.yaml ``skeleton`` is a list of {name, loc: [x, y] pixels, parent: name or null}. The
16-joint biped (tasks.common.joints) stays the default; any other tree is a JointTree here.

AnimatedDrawings writes its retarget configs with ``!!python/tuple`` tags; they are read with a
SafeLoader subclass that knows that one tag (a sequence becomes a tuple), never with the unsafe loader.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from spinup.errors import InputError, shown
from tasks.common.char_cfg import as_point, check_yaml, joint_locations, parse_yaml, safe_yaml_loader
from tasks.common.joints import JOINT_NAMES, PARENTS


def load_yaml(text: str, role: str, what: str) -> Any:
    """Parse YAML text with the tuple-aware safe loader, within check_yaml's bounds; InputError with the
    parser's reason."""
    import yaml

    try:
        check_yaml(text, role, what)
        return yaml.load(text, Loader=safe_yaml_loader())  # noqa: S506 - a SafeLoader subclass
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = " ".join(str(getattr(e, "problem", None) or e.__class__.__name__).split())
        raise InputError(f"{role}: malformed YAML{where} ({problem}); expected {what}") from None


@dataclass(frozen=True)
class JointTree:
    """names (J,) in parent-first order, parents {name: parent or None}, locs {name: (x, y)} pixels."""

    names: tuple[str, ...]
    parents: dict[str, str | None]
    locs: dict[str, tuple[float, float]]

    @property
    def is_biped(self) -> bool:
        return set(self.names) == set(JOINT_NAMES) and all(self.parents[n] == PARENTS[n] for n in JOINT_NAMES)

    def children(self, name: str) -> list[str]:
        return [n for n in self.names if self.parents[n] == name]


def _order(parents: dict[str, str | None], role: str) -> tuple[str, ...]:
    """Parent-first order of a joint tree with exactly one root; InputError on cycles or unknown parents."""
    roots = [n for n, p in parents.items() if p is None]
    bad = [f"{n} -> {p}" for n, p in parents.items() if p is not None and p not in parents]
    if bad:
        raise InputError(f"{role}: joints name parents that are not joints ({', '.join(bad)}); expected a joint tree")
    if len(roots) != 1:
        raise InputError(f"{role}: the skeleton has {len(roots)} root joints ({', '.join(roots) or 'none'}); "
                         "expected exactly one joint with parent null")
    out, seen = [], set()
    frontier = roots
    while frontier:
        out += frontier
        seen.update(frontier)
        frontier = [n for n, p in parents.items() if p in frontier and n not in seen]
    lost = [n for n in parents if n not in seen]
    if lost:
        raise InputError(f"{role}: joints {', '.join(lost)} are not connected to the root (a parent cycle)")
    return tuple(out)


def tree_from_doc(doc: Any, image_size: tuple[int, int], role: str) -> JointTree:
    """A JointTree from a char_cfg.yaml document or our joints.json ({joints, parents}); checks bounds."""
    if not isinstance(doc, dict):
        raise InputError(f"{role}: top level is {type(doc).__name__}; expected a mapping with a 'skeleton' list")
    locs: dict[str, tuple[float, float]] = {}
    parents: dict[str, str | None] = {}
    if isinstance(doc.get("joints"), dict):
        for name, loc in doc["joints"].items():
            locs[str(name)] = as_point(loc, name, role)
        given = doc.get("parents") if isinstance(doc.get("parents"), dict) else PARENTS
        parents = {n: (None if given.get(n) is None else str(given.get(n))) for n in locs}
    elif isinstance(doc.get("skeleton"), list):
        for item in doc["skeleton"]:
            if not isinstance(item, dict) or "name" not in item or "loc" not in item:
                raise InputError(f"{role}: skeleton entry {shown(item)} lacks 'name' or 'loc'; expected {{name, loc, parent}}")
            name = str(item["name"])
            if name in locs:
                raise InputError(f"{role}: joint {name} appears twice; expected unique joint names")
            locs[name] = as_point(item["loc"], name, role)
            p = item.get("parent")
            parents[name] = None if p in (None, "", "null") else str(p)
    else:
        keys = ", ".join(map(str, doc)) or "none"
        raise InputError(f"{role}: no 'skeleton' list (keys: {keys}); expected a char_cfg.yaml")
    names = _order(parents, role)
    w, h = image_size
    for name in names:
        x, y = locs[name]
        if not (-0.5 <= x <= w - 0.5 and -0.5 <= y <= h - 0.5):
            raise InputError(f"{role}: joint {name} at ({x:g}, {y:g}) lies outside the {w}x{h} drawing; "
                             f"expected 0 <= x < {w}, 0 <= y < {h}")
    if len(names) < 3:
        raise InputError(f"{role}: the skeleton has {len(names)} joint(s); expected at least a root and two more")
    return JointTree(names, {n: parents[n] for n in names}, {n: locs[n] for n in names})


def read_tree(path: Path, image_size: tuple[int, int], role: str = "joints") -> JointTree:
    """Read any joint tree from a char_cfg.yaml (or joints.json) for a (W, H) image."""
    doc = parse_yaml(path, role)
    _, size = joint_locations(doc, role)  # the same checks and messages as the biped reader
    if size is not None and size != tuple(image_size):
        raise InputError(f"{role}: char_cfg is for a {size[0]}x{size[1]} image but the drawing is "
                         f"{image_size[0]}x{image_size[1]}; expected the same size")
    return tree_from_doc(doc, image_size, role)


def joint_names(path: Path, role: str = "joints") -> list[str]:
    """The joint names of a char_cfg.yaml / joints.json, unchecked (to tell the biped from other trees)."""
    return list(joint_locations(parse_yaml(path, role), role)[0])


def tree_array(tree: JointTree):
    """(J, 2) float64 joint positions in tree.names order."""
    import numpy as np

    return np.array([tree.locs[n] for n in tree.names], np.float64)


def draw_tree(rgb, names, parents, xy, radius: int = 4):
    """Draw any joint tree (bones green, left joints red, right blue, others yellow) on a copy of `rgb`."""
    import cv2

    from tasks.common.joints import SIDE_COLORS

    out = rgb.copy()
    pts = {n: (int(round(x)), int(round(y))) for n, (x, y) in zip(names, xy)}
    for n in names:
        if parents[n] is not None:
            cv2.line(out, pts[n], pts[parents[n]], (0, 200, 0), 2, cv2.LINE_AA)
    for n in names:
        color = SIDE_COLORS.get(n.split("_")[0], (255, 200, 0))
        cv2.circle(out, pts[n], radius, color, -1, cv2.LINE_AA)
        cv2.circle(out, pts[n], radius, (0, 0, 0), 1, cv2.LINE_AA)
    return out


# ----------------------------------------------------------------------------- retarget configs


@dataclass(frozen=True)
class RetargetConfig:
    """An AnimatedDrawings retarget config: char joint -> (bvh joint a, bvh joint b) and the rest as read."""

    mapping: dict[str, tuple[str, str]]
    bodypart_groups: tuple[dict, ...] = ()
    root_offset: dict | None = None
    projection_groups: tuple[dict, ...] = ()
    source: str = "config"

    @property
    def profile(self) -> bool:
        """True when most projected BVH joints use the 'sagittal' plane: the character is seen from the side."""
        n = {"sagittal": 0, "other": 0}
        for g in self.projection_groups:
            n["sagittal" if g.get("method") == "sagittal" else "other"] += len(g.get("bvh_joint_names") or ())
        return n["sagittal"] > n["other"]


def parse_retarget_config(doc: Any, where: str) -> RetargetConfig:
    """Validate an AnimatedDrawings retarget document (as AnimatedDrawings' RetargetConfig checks it)."""
    role = f"retarget: {where}"
    if not isinstance(doc, dict) or not isinstance(doc.get("char_joint_bvh_joints_mapping"), dict):
        raise InputError(f"{role}: no 'char_joint_bvh_joints_mapping' table; expected an AnimatedDrawings retarget config")
    mapping = {}
    for k, v in doc["char_joint_bvh_joints_mapping"].items():
        if not (isinstance(v, (tuple, list)) and len(v) == 2 and all(isinstance(s, str) for s in v)):
            raise InputError(f"{role}: char joint {k} maps to {shown(v)}; expected a pair of BVH joint names")
        mapping[str(k)] = (v[0], v[1])
    groups = doc.get("char_bodypart_groups") or []
    proj = doc.get("bvh_projection_bodypart_groups") or []
    off = doc.get("char_bvh_root_offset")
    for what, val, typ in (("char_bodypart_groups", groups, list), ("bvh_projection_bodypart_groups", proj, list),
                           ("char_bvh_root_offset", off if off is not None else {}, dict)):
        if not isinstance(val, typ):
            raise InputError(f"{role}: {what} is a {type(val).__name__}; expected a {typ.__name__}")
    return RetargetConfig(mapping, tuple(g for g in groups if isinstance(g, dict)), off,
                          tuple(g for g in proj if isinstance(g, dict)), where)


def read_retarget_config(path: str | Path) -> RetargetConfig:
    """Read an AnimatedDrawings retarget YAML (tuple tags allowed, loaded safely)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise InputError(f"retarget: cannot read the retarget config {path.name!r} ({e.__class__.__name__})") from None
    return parse_retarget_config(load_yaml(text, f"retarget: {path.name}", "an AnimatedDrawings retarget config"),
                                 path.name)
