"""Map a source BVH skeleton onto the 22 Mixamo-named bones of the target rig.

A mapping is ``{target bone: source joint}``, the joint where that bone starts. The bone's source
direction runs from that joint to the joint mapped to its chain successor (Hips→Spine→Spine1→Spine2
→Neck→Head; Shoulder→Arm→ForeArm→Hand; UpLeg→Leg→Foot→ToeBase), or, for leaves and bones whose
successor is unmapped, to the joint's child along the chain (or its End Site): see ``source_ends``.

Sources of a mapping, weakest first: name similarity, the built-in table that matches best, a user
mapping file (TOML/JSON/YAML, ``load_mapping``).
"""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError, shown

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

_SIDED = ("Shoulder", "Arm", "ForeArm", "Hand", "UpLeg", "Leg", "Foot", "ToeBase")
TARGET_PARENTS: dict[str, str | None] = {
    "Hips": None, "Spine": "Hips", "Spine1": "Spine", "Spine2": "Spine1", "Neck": "Spine2", "Head": "Neck",
    **{f"{s}{b}": p for s in ("Left", "Right") for b, p in zip(
        _SIDED, ("Spine2", f"{s}Shoulder", f"{s}Arm", f"{s}ForeArm", "Hips", f"{s}UpLeg", f"{s}Leg", f"{s}Foot"))},
}
TARGET_BONES: tuple[str, ...] = tuple(TARGET_PARENTS)
SUCCESSOR: dict[str, str] = {
    "Hips": "Spine", "Spine": "Spine1", "Spine1": "Spine2", "Spine2": "Neck", "Neck": "Head",
    **{f"{s}{a}": f"{s}{b}" for s in ("Left", "Right") for a, b in
       (("Shoulder", "Arm"), ("Arm", "ForeArm"), ("ForeArm", "Hand"), ("UpLeg", "Leg"), ("Leg", "Foot"), ("Foot", "ToeBase"))},
}
REQUIRED: tuple[str, ...] = ("Hips", "Spine", "Head", "LeftArm", "LeftForeArm", "RightArm", "RightForeArm",
                             "LeftUpLeg", "LeftLeg", "RightUpLeg", "RightLeg")

# Built-in tables: (spine/head part, sided part with {S} = Left/Right {s} = l/r {C} = L/R, signature
# names that only help detection). Sided keys expand over _SIDED in order; ties go to the first table.
_MIXAMO_TRUNK = {b: b for b in ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head")}
_MIXAMO_LIMBS = tuple("{S}" + b for b in _SIDED)
_TABLES: dict[str, tuple[dict[str, str], tuple[str, ...], tuple[str, ...]]] = {
    "mixamo": (_MIXAMO_TRUNK, _MIXAMO_LIMBS, ("HeadTop_End", "LeftToe_End", "LeftHandMiddle1")),
    # FAIR / AnimatedDrawings: Mixamo names plus Spine3, which Spine2 (-> Neck) spans
    "fair": (_MIXAMO_TRUNK, _MIXAMO_LIMBS, ("Spine3", "LeftHandEnd", "RightHandEnd")),
    # cgspeed's CMU conversion: zero-length LowerBack and Neck, so Neck1 starts the neck bone
    "cmu": ({"Hips": "Hips", "Spine": "LowerBack", "Spine1": "Spine", "Spine2": "Spine1", "Neck": "Neck1", "Head": "Head"},
            _MIXAMO_LIMBS, ("LHipJoint", "RHipJoint", "LeftFingerBase")),
    "cmu_animated_drawings": (
        {"Hips": "Hips", "Spine": "lowerback", "Spine1": "Chest", "Spine2": "Chest2", "Neck": "Neck", "Head": "Head"},
        ("{S}Collar", "{S}Shoulder", "{S}Elbow", "{S}Wrist", "{S}Hip", "{S}Knee", "{S}Ankle", "{S}Toe"),
        ("LHipJoint", "RHipJoint", "lowerneck")),
    "cmu_asf": ({"Hips": "root", "Spine": "lowerback", "Spine1": "upperback", "Spine2": "thorax", "Neck": "lowerneck",
                 "Head": "head"},
                ("{s}clavicle", "{s}humerus", "{s}radius", "{s}wrist", "{s}femur", "{s}tibia", "{s}foot", "{s}toes"),
                ("lhipjoint", "rhipjoint", "upperneck")),
    "rokoko": ({"Hips": "Hips", "Spine": "Spine1", "Spine1": "Spine2", "Spine2": "Spine4", "Neck": "Neck", "Head": "Head"},
               ("{S}Shoulder", "{S}Arm", "{S}ForeArm", "{S}Hand", "{S}Thigh", "{S}Shin", "{S}Foot", "{S}Toe"),
               ("Spine3", "LeftThigh", "RightShin")),
}

# Name similarity: body word -> part class; classes fill target parts in priority order below.
_ALIASES = {
    "hips": "hips", "pelvis": "hips", "root": "root", "hipjoint": None, "spine": "spine", "chest": "spine",
    "back": "spine", "torso": "spine", "abdomen": "spine", "thorax": "spine", "neck": "neck", "head": "head",
    "clavicle": "clavicle", "collar": "clavicle", "collarbone": "clavicle", "shoulder": "shoulder",
    "arm": "arm", "uparm": "arm", "upperarm": "arm", "humerus": "arm", "forearm": "forearm", "lowerarm": "forearm",
    "elbow": "forearm", "radius": "forearm", "ulna": "forearm", "hand": "hand", "wrist": "hand",
    "upleg": "upleg", "upperleg": "upleg", "thigh": "upleg", "femur": "upleg", "hip": "upleg",
    "leg": "leg", "lowerleg": "leg", "shin": "leg", "calf": "leg", "knee": "leg", "tibia": "leg", "crus": "leg",
    "foot": "foot", "ankle": "foot", "toe": "toe", "toes": "toe", "toebase": "toe", "ball": "toe",
}
_UNSIDED = ("hips", "root", "spine", "neck", "head")
_LONGEST_FIRST = sorted(_ALIASES, key=len, reverse=True)
_SKIP_WORDS = {"end", "site", "nub", "top", "tip", "twist", "roll", "thumb", "index", "middle", "ring", "pinky",
               "finger", "fingers", "eye", "jaw", "dummy"}
_PRIORITY = {"Shoulder": ("clavicle", "shoulder"), "Arm": ("arm", "shoulder"), "ForeArm": ("forearm",),
             "Hand": ("hand",), "UpLeg": ("upleg",), "Leg": ("leg",), "Foot": ("foot",), "ToeBase": ("toe",)}
_CHILD_PREFERENCE = (("end", "top", "tip", "nub", "site"), ("middle",), ("finger", "index", "hand"))


@dataclass(frozen=True)
class SkeletonMap:
    """A resolved mapping: table ('fair', …, 'similarity', plus '+user'), target bone -> source joint."""

    table: str
    joints: dict[str, str] = field(default_factory=dict)
    index: dict[str, int] = field(default_factory=dict)


def _key(name: str) -> str:
    """Compare key of a joint name: no namespace/mixamorig prefix, lower case, no separators."""
    n = re.split(r"[:|]", name)[-1]
    n = re.sub(r"^mixamorig\d*_", "", n, flags=re.I)
    return re.sub(r"[\s_.\-]", "", n).lower()


def _expand(table: tuple[dict[str, str], tuple[str, ...], tuple[str, ...]]) -> dict[str, str]:
    """Target bone -> source name for one built-in table."""
    out = dict(table[0])
    for side, s, c in (("Left", "l", "L"), ("Right", "r", "R")):
        for bone, pat in zip(_SIDED, table[1]):
            out[side + bone] = pat.replace("{S}", side).replace("{s}", s).replace("{C}", c)
    return out


def _side_part(name: str) -> tuple[str | None, str | None]:
    """('Left'|'Right'|None, part class|None) read off a joint name."""
    n = re.split(r"[:|]", name)[-1]
    n = re.sub(r"^(mixamorig\d*_?|bip\d*|b_|def_?)", "", n, flags=re.I)
    toks = [t.lower() for t in re.findall(r"[A-Z]+(?=[A-Z][a-z])|[A-Z]?[a-z]+|[A-Z]+", n)]
    if any(t in _SKIP_WORDS for t in toks):
        return None, None
    side = None
    for i, t in enumerate(toks):
        if t in ("l", "left", "r", "right"):
            side = "Left" if t[0] == "l" else "Right"
            del toks[i]
            break
    body = "".join(toks)
    if side is None:  # glued side words: leftarm, thighright, lfemur, thighl
        for pat, g in ((r"(left|right)(.+)", 1), (r"(.+?)(left|right)", 2), (r"([lr])(.+)", 1), (r"(.+?)([lr])", 2)):
            m = re.fullmatch(pat, body)
            if m:
                sd, rest = m[g], m[3 - g]
                if len(sd) > 1 or rest in _ALIASES:
                    side, body = ("Left" if sd[0] == "l" else "Right"), rest
                    break
    part = _ALIASES[body] if body in _ALIASES else next((_ALIASES[a] for a in _LONGEST_FIRST if a in body), None)
    if part == "upleg" and side is None and body.startswith("hip"):
        part = "hips"
    if (side is None) != (part in _UNSIDED):  # a sided spine or an unsided arm is not what it seems
        return None, None
    return side, part


def _similarity(names: Sequence[str]) -> dict[str, str]:
    """Target bone -> source joint from name similarity alone (first joint in file order wins)."""
    by: dict[tuple[str | None, str], list[str]] = {}
    for n in names:
        side, part = _side_part(n)
        if part:
            by.setdefault((side, part), []).append(n)
    out: dict[str, str] = {}
    hips = by.get((None, "hips")) or by.get((None, "root")) or [names[0]]
    out["Hips"] = hips[0]
    spine = [n for n in by.get((None, "spine"), []) if n != out["Hips"]]
    for bone, k in (("Spine", 0), ("Spine2", len(spine) - 1), ("Spine1", len(spine) // 2)):
        if spine and spine[k] not in out.values():
            out[bone] = spine[k]
    for bone in ("Neck", "Head"):
        if by.get((None, bone.lower())):
            out[bone] = by[(None, bone.lower())][0]
    for side in ("Left", "Right"):
        for bone in _SIDED:
            cand = [n for cls in _PRIORITY[bone] for n in by.get((side, cls), []) if n not in out.values()]
            if cand:
                out[side + bone] = cand[0]
    return out


def load_mapping(path: str | Path) -> dict[str, str | None]:
    """Read a user mapping {target bone: source joint} from a .toml, .json or .yaml/.yml file."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as e:
        raise InputError(f"retarget: cannot read the mapping file {path.name!r} ({e.strerror or e})") from None
    suffix = path.suffix.lower()
    try:
        if suffix == ".toml":
            import tomllib
            doc = tomllib.loads(text)
        elif suffix in (".yaml", ".yml"):
            import yaml

            from tasks.common.char_cfg import check_yaml

            check_yaml(text, "retarget", "a bone mapping {target bone: source joint}")
            doc = yaml.safe_load(text)
        else:
            import json
            doc = json.loads(text)
    except InputError:
        raise
    except Exception as e:  # noqa: BLE001 - each parser has its own error type (RecursionError included)
        msg = shown(" ".join(str(e).split()) or type(e).__name__)
        raise InputError(f"retarget: mapping file {shown(path.name)!r} does not parse ({msg})") from None
    if isinstance(doc, dict) and isinstance(doc.get("mapping"), dict):
        doc = doc["mapping"]
    return check_user_mapping(doc, path.name)


def check_user_mapping(doc: object, where: str = "mapping") -> dict[str, str | None]:
    """Validate a user mapping: keys are target bones, values joint names (or null/'' to unmap)."""
    if not isinstance(doc, dict):
        raise InputError(f"retarget: {where} must be a table of target bone = source joint, got {type(doc).__name__}")
    bad = [str(k) for k in doc if k not in TARGET_PARENTS]
    if bad:
        raise InputError(f"retarget: {where} names unknown target bones {', '.join(bad)}; "
                         f"expected some of {', '.join(TARGET_BONES)}")
    badv = [str(k) for k, v in doc.items() if v is not None and not isinstance(v, str)]
    if badv:
        raise InputError(f"retarget: {where} gives non-string joints for {', '.join(badv)}")
    return {k: (v or None) for k, v in doc.items()}


def map_skeleton(names: Sequence[str], user: Mapping[str, str | None] | None = None) -> SkeletonMap:
    """Map source joint names onto the target bones: best built-in table, similarity for gaps, user overrides."""
    names = [str(n) for n in names]
    keys: dict[str, str] = {}
    for n in names:
        keys.setdefault(_key(n), n)
    best, best_score = "similarity", (-1, -1)
    found = {}
    for tname, table in _TABLES.items():
        m = {b: keys[_key(s)] for b, s in _expand(table).items() if _key(s) in keys}
        score = (sum(b in m for b in REQUIRED), len(m) + sum(_key(s) in keys for s in table[2]))
        if score > best_score:
            best, best_score, found = tname, score, m
    sim = _similarity(names)
    if best_score[0] < sum(b in sim for b in REQUIRED):
        best, found = "similarity", {}
    joints = dict(found)
    for b, n in sim.items():
        if b not in joints and n not in joints.values():
            joints[b] = n
    if user:
        user = check_user_mapping(dict(user))
        missing = [v for v in user.values() if v is not None and v not in names and _key(v) not in keys]
        if missing:
            raise InputError(f"retarget: the mapping names joints {', '.join(missing)} that this BVH skeleton does not have "
                             f"(joints: {_listing(names)})")
        for b, v in user.items():
            if v is None:
                joints.pop(b, None)
            else:
                joints[b] = v if v in names else keys[_key(v)]
        best += "+user"
    lost = [b for b in REQUIRED if b not in joints]
    if lost:
        unplaced = [n for n in names if n not in joints.values()]
        raise InputError(
            f"retarget: cannot map bones {', '.join(lost)} of the target onto this BVH skeleton "
            f"(joints it could not place: {_listing(unplaced)}); expected Mixamo, FAIR, CMU, Rokoko or similar "
            f"joint names; give a mapping file (target bone = source joint)")
    joints = {b: joints[b] for b in TARGET_BONES if b in joints}
    return SkeletonMap(best, joints, {b: names.index(n) for b, n in joints.items()})


def _listing(names: Sequence[str], limit: int = 16) -> str:
    shown = ", ".join(names[:limit])
    return (shown + f", … ({len(names)} in all)") if len(names) > limit else (shown or "none")


# ----------------------------------------------------------------------------- bone ends


def _descends(parents: Sequence[int], j: int, anc: int) -> bool:
    while j >= 0:
        if j == anc:
            return True
        j = parents[j]
    return False


def _preferred_child(names: Sequence[str], children: list[int]) -> int:
    """The child a leaf bone points at: End/Top/Tip, else middle finger, else finger/hand, else first non-thumb."""
    for words in _CHILD_PREFERENCE:
        for c in children:
            if any(w in names[c].lower() for w in words):
                return c
    return next((c for c in children if "thumb" not in names[c].lower()), children[0])


def source_ends(names: Sequence[str], parents: Sequence[int], end_parents: Sequence[int],
                rest: np.ndarray, rest_ends: np.ndarray, index: Mapping[str, int]) -> dict[str, int]:
    """End point of each mapped bone's source direction: index into [joints; End Sites], -1 = none.

    rest: (J, 3) rest joint positions; rest_ends: (E, 3) rest End Site positions. -1 means the
    segment to the successor joint has zero length (the bone then follows its joint's rotation).
    """
    import numpy as np

    J = len(names)
    pts = np.concatenate([np.asarray(rest, float).reshape(-1, 3), np.asarray(rest_ends, float).reshape(-1, 3)])
    eps = 1e-6 * max(float(np.ptp(pts, axis=0).max()), 1e-12)
    children: dict[int, list[int]] = {}
    for j, p in enumerate(parents):
        children.setdefault(int(p), []).append(j)
    site = {int(p): J + e for e, p in reversed(list(enumerate(end_parents)))}

    def far(a: int, b: int) -> bool:
        return float(np.linalg.norm(pts[a] - pts[b])) > eps

    def step(h: int, goal: int | None) -> int | None:
        """h's next point toward goal (a descendant joint), else its preferred child, else its End Site."""
        kids = children.get(h, [])
        if goal is not None:
            return next(c for c in kids if _descends(parents, goal, c))
        if kids:
            return _preferred_child(names, kids)
        return site.get(h)

    out: dict[str, int] = {}
    for bone, h in index.items():
        succ, goal = SUCCESSOR.get(bone), None
        while succ is not None and goal is None:
            k = index.get(succ)
            goal = k if k is not None and k != h and _descends(parents, k, h) else None
            succ = SUCCESSOR.get(succ) if goal is None else succ
        if goal is not None and SUCCESSOR[bone] in index and index[SUCCESSOR[bone]] == goal:
            out[bone] = goal if far(goal, h) else -1
            continue
        e = step(h, goal)
        while e is not None and e < J and not far(e, h):  # walk through zero-length links (hand, fingers)
            e = step(e, goal if goal is not None and e != goal else None)
        out[bone] = e if e is not None and far(e, h) else -1
    return out
