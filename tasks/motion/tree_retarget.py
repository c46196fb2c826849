"""Retarget a biped BVH onto any joint tree (quadrupeds, six-armed bugs, ...): direction matching, numpy only.

A tree rig (rig.json with "tree": true) has one bone per drawn joint, named by the joint it ends at
(AnimatedDrawings' convention: a char_joint_bvh_joints_mapping key names the *distal* joint of the
bone it drives), plus the root bone (named by the root joint), which carries the pelvis orientation.

Each mapped bone b, driven by the BVH pair (a, e), points where the source segment a -> e points
in world space after one up/facing alignment; twist follows joint a:

    D_b(t) = R_min(Q_a(t) s0 -> s(t)) · Q_a(t) · A_b,   A_b = R_min(t0_b -> s0)

with s0 / s(t) the segment's direction in the *reference frame* (the file's first frame) / at t,
Q_a(t) = W_a(t) W_a(ref)^-1 the joint's world rotation relative to the reference. Nothing reads
the zero-rotation rest of the BVH, so the result does not depend on how the file chose its joint
frames (a Rokoko export's zero rotation is no T-pose). The alignment (source up to +y, the
source's facing to the character's facing: +z towards the camera, or along +-x for a character
drawn in profile) is read off the posed reference frame too. Unmapped bones follow their parent.

Several bones may share one source segment (six arms from two): they move in parallel.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.motion.consistency import consistency
from tasks.motion.kinematics import end_site_positions, forward_kinematics
from tasks.motion.quaternions import continuous, matrix_to_quat, quat_between, quat_conj, quat_mul, quat_rotate, unit
from tasks.motion.retarget_solve import Retargeted, pose_target, resample, rig_arrays
from tasks.motion.skeleton_map import map_skeleton
from tasks.motion.source_axes import posed_axes

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

    from tasks.common.joint_tree import RetargetConfig

SPINE_WORDS = ("root", "hip", "torso", "neck")


# ----------------------------------------------------------------------------- source axes from the posed skeleton


def _turn_y(forward: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """(3, 3) turn about +y taking the horizontal part of `forward` to the horizontal unit `goal`."""
    import numpy as np

    a = np.arctan2(forward[0], forward[2])
    b = np.arctan2(goal[0], goal[2])
    t = b - a
    return np.array([[np.cos(t), 0.0, np.sin(t)], [0.0, 1.0, 0.0], [-np.sin(t), 0.0, np.cos(t)]])


def _pose(motion: Mapping, rot: np.ndarray, trans: np.ndarray, R: np.ndarray):
    """World points (F, J+E, 3) (joints then End Sites) and joint world rotations (F, J, 4), turned by R."""
    pos, wrot = forward_kinematics(motion["parents"], rot, trans)
    ends = end_site_positions(pos, wrot, motion["end_parents"], motion["end_offsets"])
    import numpy as np

    qr = matrix_to_quat(R)
    pts = np.concatenate([pos, ends], axis=1) @ R.T
    return pts, quat_mul(np.broadcast_to(qr, wrot.shape), wrot)


# ----------------------------------------------------------------------------- mapping


def _resolve(name: str, names: list[str], end_names: dict[str, int], smap_joints: Mapping[str, str]) -> int | None:
    """Index into [joints; End Sites] of a BVH joint name: exact, case/separator-blind, via the Mixamo table."""
    import re

    def key(n: str) -> str:
        return re.sub(r"[\s_.\-]", "", re.split(r"[:|]", n)[-1]).lower()

    if name in names:
        return names.index(name)
    keys = {key(n): i for i, n in reversed(list(enumerate(names)))}
    if key(name) in keys:
        return keys[key(name)]
    alias = {"Spine3": "Spine2"}.get(name, name)  # FAIR's Spine3 is the top of the spine, Mixamo's Spine2
    if alias in smap_joints:
        return names.index(smap_joints[alias])
    if key(name) in end_names:
        return end_names[key(name)]
    return None


def limb_chains(bones: tuple[str, ...], parents: list[int]) -> list[list[int]]:
    """Chains of bones from a spine bone (root/hip/torso/neck names) out to a leaf, one per limb."""
    children: dict[int, list[int]] = {}
    for b, p in enumerate(parents):
        children.setdefault(p, []).append(b)

    def spine(b: int) -> bool:
        return parents[b] < 0 or bones[b] in SPINE_WORDS

    chains = []
    for b, p in enumerate(parents):
        if p >= 0 and spine(p) and not spine(b):
            chain = [b]
            while len(children.get(chain[-1], [])) == 1:
                chain.append(children[chain[-1]][0])
            if len(chain) >= 2:  # one-bone chains (ears, a tail) are no limbs: they follow the spine
                chains.append(chain[1:] if len(chain) >= 3 else chain)  # drop the girdle (shoulder, hip) bone
    return chains


def default_mapping(rig: Mapping, smap_joints: Mapping[str, str]) -> tuple[dict[str, tuple[str, str]], str]:
    """A mapping {bone: (source joint a, source joint b)} for a tree rig without a retarget config.

    Limbs are chains from the spine (root, hip, torso, neck) to a leaf; a limb whose tip is below
    the root is a leg, else an arm. Left/right come from the names (else the side of the root the
    limb lies on). A quadruped (four or more legs, no arms): back legs from the source's legs on the
    same side, front legs (the ones nearer the neck) from the *opposite* leg, so diagonal pairs move
    together (a trot) — the source's arms hang and swing far less than legs; tail, ears, torso and
    neck follow the spine (unmapped: they turn with the pelvis). Anything else: arms from arms, legs
    from legs, the torso from hips -> neck and the neck from neck -> head where the neck is above the root.
    Returns (mapping, kind) with kind 'quadruped' or 'limbs'.
    """
    import numpy as np

    bones, parents, h0, t0 = rig_arrays(rig)
    plist = [int(p) for p in parents]
    root = plist.index(-1)
    size = float(np.ptp(np.concatenate([h0, t0])[:, 1])) or 1.0
    legs, arms = [], []
    for ch in limb_chains(bones, plist):
        (legs if t0[ch[-1], 1] < h0[root, 1] - 0.05 * size else arms).append(ch)

    def side(ch: list[int]) -> str:
        n = bones[ch[0]].lower()
        if "left" in n or n.startswith("l_"):
            return "Left"
        if "right" in n or n.startswith("r_"):
            return "Right"
        return "Left" if t0[ch[-1], 0] >= h0[root, 0] else "Right"

    def need(*bs: str) -> bool:
        return all(b in smap_joints for b in bs)

    out: dict[str, tuple[str, str]] = {}

    def assign(ch: list[int], segs: list[tuple[str, str]]) -> None:
        for b, (a, e) in zip(ch, segs):
            if need(a, e):
                out[bones[b]] = (smap_joints[a], smap_joints[e])

    def leg_segs(s: str) -> list[tuple[str, str]]:
        return [(f"{s}UpLeg", f"{s}Leg"), (f"{s}Leg", f"{s}Foot"), (f"{s}Foot", f"{s}ToeBase")]

    def arm_segs(s: str) -> list[tuple[str, str]]:
        return [(f"{s}Arm", f"{s}ForeArm"), (f"{s}ForeArm", f"{s}Hand")]

    if len(legs) >= 4 and not arms:
        neck = next((i for i, b in enumerate(bones) if b == "neck"), None)
        head_x = t0[neck, 0] if neck is not None else max(t0[:, 0])
        dist = {id(ch): abs(h0[ch[0], 0] - head_x) for ch in legs}
        order = sorted(legs, key=lambda ch: dist[id(ch)])
        front = order[: len(order) // 2]
        for ch in legs:
            s = side(ch)
            if any(ch is f for f in front):
                s = "Right" if s == "Left" else "Left"
            assign(ch, leg_segs(s))
        return out, "quadruped"
    for ch in legs:
        assign(ch, leg_segs(side(ch)))
    for ch in arms:
        assign(ch, arm_segs(side(ch)))
    if "neck" in bones and h0[bones.index("neck"), 1] > h0[root, 1]:
        for b, (a, e) in (("torso", ("Hips", "Neck")), ("neck", ("Neck", "Head"))):
            if b in bones and need(a, e):
                out[b] = (smap_joints[a], smap_joints[e])
    return out, "limbs"


# ----------------------------------------------------------------------------- solve


def _leg_ratio(offset: dict | None, bones: tuple[str, ...], t0: np.ndarray, resolve, ref: np.ndarray
               ) -> float | None:
    """Mean length of the config's char_joints chains over its bvh_joints chains (AnimatedDrawings'
    char_bvh_root_offset), or None when the config has none or names a joint this rig or BVH lacks."""
    import numpy as np

    if not offset or not offset.get("bvh_joints") or not offset.get("char_joints"):
        return None

    def length(points: list) -> float:
        return float(sum(np.linalg.norm(b - a) for a, b in zip(points, points[1:])))

    src, tgt = [], []
    for chain in offset["bvh_joints"]:
        idx = [resolve(str(n)) for n in chain]
        if any(i is None for i in idx):
            return None
        src.append(length([ref[i] for i in idx]))
    for chain in offset["char_joints"]:
        if any(str(n) not in bones for n in chain):  # a joint is the tail of the bone named after it
            return None
        tgt.append(length([t0[bones.index(str(n))] for n in chain]))
    s, t = float(np.mean(src)), float(np.mean(tgt))
    return t / s if s > 0 and t > 0 else None


def retarget_tree(motion: Mapping, rig: Mapping, config: RetargetConfig | None = None, fps: float = 30.0,
                  start_s: float = 0.0, end_s: float | None = None, facing: str = "first_frame") -> Retargeted:
    """Retarget motion.npz arrays onto a tree rig.json dict; config: an AnimatedDrawings retarget config.

    facing: "first_frame" turns the source so that in the file's first frame it faces the
    character's own facing (the camera, or along +-x for a profile character: the config's
    projection groups are mostly 'sagittal', or a quadruped without a config); "rest" keeps the
    source's facing as its up/left axes give it.
    """
    import numpy as np

    names = [str(n) for n in np.asarray(motion["names"]).tolist()]
    end_parents = [int(p) for p in np.asarray(motion["end_parents"]).reshape(-1)]
    smap = map_skeleton(names)
    ix = smap.index
    end_names = {}
    for e, p in enumerate(end_parents):
        end_names.setdefault(f"{names[p]}end".lower().replace("_", ""), len(names) + e)
    bones, bparents, h0, t0 = rig_arrays(rig)
    if np.any(np.linalg.norm(t0 - h0, axis=1) <= 0):
        raise InputError("retarget: the rig has a zero-length bone")
    if config is not None:
        wanted, table, profile = dict(config.mapping), f"config:{config.source}", config.profile
        kind = "config"
    else:
        wanted, kind = default_mapping(rig, smap.joints)
        table, profile = f"default:{kind}", kind == "quadruped"
    pairs: dict[str, tuple[int, int]] = {}
    unknown = []
    for b, (a, e) in wanted.items():
        if b not in bones:  # a joint that coincides with its parent has no bone, AnimatedDrawings' hip often
            continue
        ia, ie = (_resolve(n, names, end_names, smap.joints) for n in (a, e))
        if ia is None or ie is None:
            unknown += [n for n, i in ((a, ia), (e, ie)) if i is None]
            continue
        pairs[b] = (ia, ie)
    if unknown:
        shown = ", ".join(names[:16]) + (f", … ({len(names)} in all)" if len(names) > 16 else "")
        raise InputError(f"retarget: the retarget config names BVH joints {', '.join(sorted(set(unknown)))} "
                         f"that this motion does not have (joints: {shown})")

    rot_all = np.asarray(motion["rotations"], float)
    trans_all = np.asarray(motion["translations"], float)
    raw_ref, _ = _pose(motion, rot_all[:1], trans_all[:1], np.eye(3))
    lefts = [ix[b] for b in ("LeftUpLeg", "LeftArm") if b in ix]
    rights = [ix[b] for b in ("RightUpLeg", "RightArm") if b in ix]
    M = posed_axes(raw_ref[0], ix["Hips"], ix["Head"], lefts, rights)
    root = int(np.flatnonzero(bparents < 0)[0])
    goal = np.array([0.0, 0.0, 1.0])
    if profile:  # the character's facing: from its root towards its neck (else its highest point)
        ahead = [i for i, b in enumerate(bones) if b == "neck"]
        tip = t0[ahead[0]] if ahead else t0[np.argmax(t0[:, 1])]
        goal = np.array([1.0 if tip[0] >= h0[root, 0] else -1.0, 0.0, 0.0])
    R = _turn_y(np.array([0.0, 0.0, 1.0]), goal) @ M if facing == "first_frame" else M
    ref_pts, ref_wq = _pose(motion, rot_all[:1], trans_all[:1], R)
    times, rot, trans = resample(motion, fps, start_s, end_s)
    pts, wq = _pose(motion, rot, trans, R)

    F, B = len(times), len(bones)
    t0dir = unit(t0 - h0)
    D = np.zeros((F, B, 4))
    dirs = np.full((F, B, 3), np.nan)
    mapped = np.zeros(B, bool)
    for b in range(B):
        if b == root:
            q = quat_mul(wq[:, ix["Hips"]], quat_conj(ref_wq[0, ix["Hips"]]))  # the pelvis, relative to the reference
            D[:, b] = q
            continue
        if bones[b] not in pairs:
            D[:, b] = D[:, bparents[b]]
            continue
        a, e = pairs[bones[b]]
        if a >= len(names):
            raise InputError(f"retarget: bone {bones[b]} is driven from an End Site; expected a joint first")
        s0 = unit(ref_pts[0, e] - ref_pts[0, a])
        s = unit(pts[:, e] - pts[:, a])
        Q = quat_mul(wq[:, a], quat_conj(ref_wq[0, a]))
        QA = quat_mul(Q, quat_between(t0dir[b], s0))
        D[:, b] = quat_mul(quat_between(quat_rotate(QA, t0dir[b]), s), QA)
        dirs[:, b] = s
        mapped[b] = True
    D = continuous(D)

    # root travel and ground: scaled as AnimatedDrawings' char_bvh_root_offset says (the character's
    # leg chains over the BVH's) when the config has one, else by the root's height over the lowest
    # point (target) / the hips' height over the lowest foot point (source), in the reference frame
    feet = [p for j in ("LeftFoot", "RightFoot", "LeftToeBase", "RightToeBase", "LeftLeg", "RightLeg") if j in ix
            for p in [ix[j]]]
    kids = {int(p) for p in np.asarray(motion["parents"])}
    feet += [len(names) + e for e, p in enumerate(end_parents) if p in feet and p not in kids]
    src_h = float(ref_pts[0, ix["Hips"], 1] - ref_pts[0, feet, 1].min())
    lowest = min(h0[:, 1].min(), t0[:, 1].min())
    tgt_h = float(h0[root, 1] - lowest)
    if src_h <= 0 or tgt_h <= 0:
        raise InputError("retarget: cannot measure the root's height over the feet; cannot scale the root motion")
    scale = tgt_h / src_h
    legs = None if config is None else _leg_ratio(config.root_offset, bones, t0,
                                                  lambda n: _resolve(n, names, end_names, smap.joints), ref_pts[0])
    scale = legs if legs is not None else scale
    hips = h0[root] + scale * (pts[:, ix["Hips"]] - pts[:1, ix["Hips"]]) * [1.0, 0.0, 1.0]
    heads, tails = pose_target(rig, D, hips)
    src_ground = float(ref_pts[0, feet, 1].min())
    clip_ground = min(src_ground, float(pts[:, feet, 1].min()))
    low = np.minimum(heads[..., 1].min(1), tails[..., 1].min(1))
    lift = lowest + scale * np.maximum(pts[:, feet, 1].min(1) - clip_ground, 0.0) - low
    hips[:, 1] += lift
    heads[..., 1] += lift[:, None]
    tails[..., 1] += lift[:, None]
    mapping = {bones[b]: [names[a] if a < len(names) else f"{names[end_parents[a - len(names)]]} End Site",
                          names[e] if e < len(names) else f"{names[end_parents[e - len(names)]]} End Site"]
               for b, (a, e) in ((b, pairs[bones[b]]) for b in range(B) if bones[b] in pairs)}
    return Retargeted(bones=bones, times=times, rotations=D, hips=hips, src_dirs=dirs, mapped=mapped,
                      heads=heads, tails=tails, scale=float(scale), mapping=mapping, table=table, axes=R,
                      consistency=consistency(dirs, heads, tails, mapped, bones), fps=float(fps))
