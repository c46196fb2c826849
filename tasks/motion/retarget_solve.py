"""Retarget a BVH motion (motion.npz arrays) onto the 22-bone target rig (rig.json), numpy only.

Each target bone is made to point where its source bone points in world space (DESIGN.md,
"Retargeting: match directions"), after one fixed rotation M taking the source's up axis to +y and
its facing to +z (the character faces the viewer, its left at +x). Per output frame t and bone b:

    D_b(t) = R_min(Q s0 -> s(t)) · Q(t) · A_b        (world delta rotation, rest -> posed, about the head)

s0 / s(t): the source bone's rest / posed direction (aligned by M); Q(t): the source head joint's
world rotation relative to rest (M Q M^T); A_b: the minimal rotation from the target rest direction
t0 to s0 (twist thus comes from the source). Unmapped optional bones follow their parent: D_b = D_parent.

Quaternions are (w, x, y, z); target units are pixels, source units file units.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

from spinup.errors import InputError
from tasks.motion.consistency import consistency
from tasks.motion.kinematics import end_site_positions, forward_kinematics, rest_pose
from tasks.motion.quaternions import (
    continuous,
    matrix_to_quat,
    quat_between,
    quat_conj,
    quat_mul,
    quat_rotate,
    slerp,
    unit,
)
from tasks.motion.skeleton_map import REQUIRED, map_skeleton, source_ends
from tasks.motion.source_axes import align_axes, posed_axes, standing_rest

if TYPE_CHECKING:  # pragma: no cover
    import numpy as np

_FEET = ("LeftFoot", "LeftToeBase", "RightFoot", "RightToeBase")
MAX_CLIP_FRAMES = 36_000  # duration x fps of one retargeted clip: 10 minutes at 60 fps
_ENDS = ("Head", "Hand", "Foot", "ToeBase")


@dataclass(frozen=True)
class Retargeted:
    """A retargeted clip. B target bones in rig order, F output frames.

    bones (B,) names; times (F,) s; rotations (F, B, 4) world delta rotations D (w, x, y, z);
    hips (F, 3) posed Hips head, px; src_dirs (F, B, 3) aligned unit source directions (NaN where
    unmapped); mapped (B,) bool; heads / tails (F, B, 3) posed target bones, px; scale px per source
    unit; mapping {target bone: source joint}; table: which mapping table was used; axes (3, 3) M;
    consistency: tasks.motion.consistency.consistency of the solve.
    """

    bones: tuple[str, ...]
    times: np.ndarray
    rotations: np.ndarray
    hips: np.ndarray
    src_dirs: np.ndarray
    mapped: np.ndarray
    heads: np.ndarray
    tails: np.ndarray
    scale: float
    mapping: dict
    table: str
    axes: np.ndarray
    consistency: dict
    fps: float


# ----------------------------------------------------------------------------- source side


def resample(motion: Mapping, fps: float, start_s: float = 0.0, end_s: float | None = None):
    """Sample the motion at fps over [start_s, end_s]: times (F,), rotations (F, J, 4), translations (F, J, 3).

    Local rotations are slerped, translations lerped between the two nearest source frames; time 0
    is the first frame of motion.npz, end_s defaults to its last frame.
    """
    import numpy as np

    rot = np.asarray(motion["rotations"], float)
    trans = np.asarray(motion["translations"], float)
    dt = float(np.asarray(motion["frame_time"]))
    n = rot.shape[0]
    last = (n - 1) * dt
    end = last if end_s is None else float(end_s)
    if not (fps > 0 and np.isfinite(fps)):
        raise InputError(f"retarget: fps {fps} is not a positive number")
    if n == 0 or not (0 <= start_s <= end <= last + 1e-9):
        raise InputError(f"retarget: time range {start_s}..{end} s does not fit the motion's 0..{last:.6g} s "
                         f"({n} frames at {1 / dt:.6g} fps)")
    count = int(np.floor((end - start_s) * fps + 1e-6)) + 1
    if count > MAX_CLIP_FRAMES:  # checked before (count, J, 4) arrays are allocated
        raise InputError(f"retarget: {end - start_s:.6g} s at {fps:g} fps is {count} frames, over the limit of "
                         f"{MAX_CLIP_FRAMES}; expected a shorter clip (start_s, end_s) or a lower fps")
    times = start_s + np.arange(count) / fps
    u = np.clip(times / dt, 0, n - 1)
    u = np.where(np.abs(u - np.round(u)) < 1e-6, np.round(u), u)  # shared frames land exactly
    i0 = np.minimum(np.floor(u).astype(int), max(n - 2, 0))
    i1 = np.minimum(i0 + 1, n - 1)
    w = u - i0
    r = slerp(rot[i0], rot[i1], np.broadcast_to(w[:, None], (count, rot.shape[1])))
    t = trans[i0] * (1 - w)[:, None, None] + trans[i1] * w[:, None, None]
    return times, r, t


def _source_pose(motion: Mapping, rot: np.ndarray, trans: np.ndarray, M: np.ndarray):
    """Aligned world points (F, J+E, 3) (joints then End Sites) and joint rotations (F, J, 4) for local poses."""
    import numpy as np

    pos, wrot = forward_kinematics(motion["parents"], rot, trans)
    ends = end_site_positions(pos, wrot, motion["end_parents"], motion["end_offsets"])
    qm = matrix_to_quat(M)
    pts = np.concatenate([pos, ends], axis=1) @ M.T
    return pts, quat_mul(quat_mul(qm, wrot), quat_conj(qm))


# ----------------------------------------------------------------------------- target side


def rig_arrays(rig: Mapping):
    """Bone names (B,), parent index (B,) (-1 for a root), rest heads and tails (B, 3) of a rig.json."""
    import numpy as np

    bones = rig.get("bones") if isinstance(rig, Mapping) else None
    if not bones:
        raise InputError("retarget: rig has no bones, expected rig.json with a 'bones' list")
    names = tuple(str(b["name"]) for b in bones)
    index = {n: i for i, n in enumerate(names)}
    parents = []
    for i, b in enumerate(bones):
        p = b.get("parent")
        if p is not None and index.get(p, i) >= i:
            raise InputError(f"retarget: rig bone {b['name']!r} has parent {p!r}, which is not listed before it")
        parents.append(-1 if p is None else index[p])
    heads = np.array([b["head"] for b in bones], float).reshape(-1, 3)
    tails = np.array([b["tail"] for b in bones], float).reshape(-1, 3)
    return names, np.array(parents), heads, tails


def pose_target(rig: Mapping, D: np.ndarray, hips: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Posed heads and tails (F, B, 3) of the rig for world delta rotations D (F, B, 4) and root heads hips (F, 3).

    A bone's head is its parent's posed transform applied to its rest head
    (D_parent (h - h_parent) + h_parent_posed); tail = head + D_b (tail_rest - head_rest).
    """
    import numpy as np

    _, parents, h0, t0 = rig_arrays(rig)
    D = np.asarray(D, float)
    F, B = D.shape[:2]
    heads = np.empty((F, B, 3))
    root = int(np.flatnonzero(parents < 0)[0])
    for b, p in enumerate(parents):
        if p < 0:  # other roots keep their rest offset from the first
            heads[:, b] = np.asarray(hips, float) + (h0[b] - h0[root])
        else:
            heads[:, b] = heads[:, p] + quat_rotate(D[:, p], h0[b] - h0[p])
    tails = heads + quat_rotate(D, (t0 - h0)[None])
    return heads, tails


def _bone_rotations(pts, wq, rest_pts, t0dir, heads_j, ends, parents, leaf):
    """World deltas D (F, B, 4) and source directions (F, B, 3) (NaN if unmapped or a leaf) for every target bone.

    leaf: (B,) bool, bones whose source end is an End Site or a joint off the mapped chain (head,
    hands, feet, toes): where such an end points depends on how the file laid out its rest pose
    (Rokoko's head End Site lies across the head), so a leaf takes its own joint's rotation Q,
    aligned as its parent is: D_leaf = R_parent · Q_leaf · A_parent, D_parent = R_parent · Q_parent ·
    A_parent. At the reference pose Q_leaf = Q_parent = 1, so the leaf keeps the drawing's rest
    angle to its parent, whatever the End Site says.
    """
    import numpy as np

    F, B = pts.shape[0], len(parents)
    D = np.zeros((F, B, 4))
    dirs = np.full((F, B, 3), np.nan)
    corr = np.zeros((F, B, 4))  # R_b: the swing after Q·A that lands the bone on its source direction
    corr[..., 0] = 1.0
    align = np.zeros((B, 4))  # A_b: target rest direction -> source reference direction
    align[:, 0] = 1.0
    for b in range(B):
        h = heads_j[b]
        if h < 0:
            D[:, b] = D[:, parents[b]] if parents[b] >= 0 else [1.0, 0.0, 0.0, 0.0]
            continue
        Q = wq[:, h]
        e = ends[b]
        if leaf[b] and parents[b] >= 0:
            p = parents[b]
            corr[:, b], align[b] = corr[:, p], align[p]
            D[:, b] = quat_mul(corr[:, p], quat_mul(Q, np.broadcast_to(align[p], Q.shape)))
            continue
        # The root carries the pelvis orientation: its "bone" (hips to spine) has no meaningful direction
        # in BVH skeletons (FAIR's leans 34 degrees), and matching it would tilt the drawing's pelvis.
        if e < 0 or parents[b] < 0:
            D[:, b], dirs[:, b] = Q, quat_rotate(Q, t0dir[b])
            continue
        s0 = unit(rest_pts[e] - rest_pts[h])
        s = unit(pts[:, e] - pts[:, h])
        A = quat_between(t0dir[b], s0)
        QA = quat_mul(Q, A)
        corr[:, b], align[b] = quat_between(quat_rotate(QA, t0dir[b]), s), A
        D[:, b] = quat_mul(corr[:, b], QA)
        dirs[:, b] = s
    return continuous(D), dirs


def leaf_bones(bones: tuple[str, ...], index: Mapping[str, int], parents: Sequence[int]) -> np.ndarray:
    """(B,) bool: the chain ends (Head, Hand, Foot, ToeBase) with a mapped joint and no mapped joint below them.

    Only these end at a point whose direction the file chose freely (an End Site, a HeadTop or
    finger joint); a forearm whose hand is unmapped still points at the source's hand joint.
    """
    import numpy as np

    from tasks.motion.skeleton_map import SUCCESSOR

    def below(j: int, anc: int) -> bool:
        while j >= 0:
            j = parents[j]
            if j == anc:
                return True
        return False

    out = []
    for b in bones:
        nxt, found = SUCCESSOR.get(b), False
        while nxt is not None and not found:
            found = nxt in index and b in index and below(index[nxt], index[b])
            nxt = SUCCESSOR.get(nxt)
        out.append(b in index and not found and b.endswith(_ENDS))
    return np.array(out, bool)


def _leg_length(lengths: Mapping[str, float], what: str) -> float:
    sides = [lengths[f"{s}UpLeg"] + lengths[f"{s}Leg"] for s in ("Left", "Right")
             if f"{s}UpLeg" in lengths and f"{s}Leg" in lengths]
    if not sides or min(sides) <= 0:
        raise InputError(f"retarget: the {what} has no measurable legs (UpLeg + Leg), cannot scale the root motion")
    return sum(sides) / len(sides)


# ----------------------------------------------------------------------------- top level


def _ground_points(index: Mapping[str, int], ends: Mapping[str, int]) -> list[int]:
    """Source points (into [joints; End Sites]) of the feet: Foot/ToeBase heads and ends, else Leg ends."""
    pts = [p for b in _FEET if b in index for p in (index[b], ends[b]) if p >= 0]
    return pts or [ends[b] for b in ("LeftLeg", "RightLeg") if ends.get(b, -1) >= 0]


def _clip_ground(motion: Mapping, M: np.ndarray, gp: list[int], start_s: float, end_s: float) -> float:
    """Lowest aligned foot point over the source frames in [start_s, end_s] (native rate, so fps-independent)."""
    import numpy as np

    dt = float(np.asarray(motion["frame_time"]))
    n = np.asarray(motion["rotations"]).shape[0]
    i0, i1 = int(np.floor(start_s / dt + 1e-6)), min(int(np.ceil(end_s / dt - 1e-6)) + 1, n)
    sl = slice(i0, max(i1, i0 + 1))
    pts, _ = _source_pose(motion, np.asarray(motion["rotations"], float)[sl],
                          np.asarray(motion["translations"], float)[sl], M)
    return float(pts[:, gp, 1].min())


def _place(rig: Mapping, D: np.ndarray, src_hips: np.ndarray, src_low: np.ndarray, src_ground: float,
           scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Root heads (F, 3) and posed heads / tails (F, B, 3): scaled horizontal travel, feet on the ground.

    src_hips: (F, 3) aligned source hips; src_low: (F,) lowest aligned source foot height per frame.
    """
    import numpy as np

    bones, _, h0, t0 = rig_arrays(rig)
    hips = h0[bones.index("Hips")] + scale * (src_hips - src_hips[:1]) * [1.0, 0.0, 1.0]
    heads, tails = pose_target(rig, D, hips)
    feet = [i for i, b in enumerate(bones) if b in _FEET] or [i for i, b in enumerate(bones) if b.endswith("Leg")]
    low = np.minimum(heads[:, feet, 1].min(1), tails[:, feet, 1].min(1))
    ground = min(h0[feet, 1].min(), t0[feet, 1].min())
    lift = ground + scale * np.maximum(src_low - src_ground, 0.0) - low  # jumps rise, nothing sinks
    hips[:, 1] += lift
    heads[..., 1] += lift[:, None]
    tails[..., 1] += lift[:, None]
    return hips, heads, tails


def face_camera(motion: Mapping, rot: np.ndarray, trans: np.ndarray, M: np.ndarray, ix: Mapping[str, int]
                ) -> np.ndarray:
    """The turn (3, 3) about +y after which the aligned source faces +z in its first posed frame."""
    import numpy as np

    pts, _ = _source_pose(motion, rot[:1], trans[:1], M)
    left = pts[0, ix["LeftUpLeg"]] - pts[0, ix["RightUpLeg"]] + pts[0, ix["LeftArm"]] - pts[0, ix["RightArm"]]
    fx, fz = -left[2], left[0]  # forward = left x up
    if np.hypot(fx, fz) < 1e-9:
        return np.eye(3)
    a = -np.arctan2(fx, fz)
    return np.array([[np.cos(a), 0.0, np.sin(a)], [0.0, 1.0, 0.0], [-np.sin(a), 0.0, np.cos(a)]])


def retarget(motion: Mapping, rig: Mapping, mapping: Mapping[str, str | None] | None = None, fps: float = 30.0,
             start_s: float = 0.0, end_s: float | None = None, facing: str = "first_frame",
             reference: str = "auto") -> Retargeted:
    """Retarget motion.npz arrays onto a rig.json dict at fps over [start_s, end_s] seconds.

    motion: {names, parents, offsets, rotations (F0, J, 4), translations (F0, J, 3), end_parents,
    end_offsets, frame_time}; mapping: user overrides {target bone: source joint or None};
    facing: "first_frame" turns the motion so the character faces the front camera when the clip
    starts, "rest" keeps the facing of the source's rest pose. reference: what s0, Q and the up/facing
    axes are measured against: "rest" (the BVH's zero rotation), "first_frame" (the file's first posed
    frame: independent of how the file chose its joint frames; a Rokoko export's zero rotation is no
    T-pose), "auto" (the rest where it stands, `standing_rest`; else the first frame).
    """
    import numpy as np

    names = tuple(str(n) for n in np.asarray(motion["names"]).tolist())
    parents = [int(p) for p in np.asarray(motion["parents"])]
    end_parents = [int(p) for p in np.asarray(motion["end_parents"]).reshape(-1)]
    smap = map_skeleton(names, mapping)
    ix = smap.index
    rest_j, rest_e = rest_pose(parents, motion["offsets"], end_parents, np.asarray(motion["end_offsets"]).reshape(-1, 3))
    ends = source_ends(names, parents, end_parents, rest_j, rest_e, ix)
    if reference not in ("auto", "rest", "first_frame"):
        raise InputError(f"retarget: reference {reference!r}; expected auto, rest or first_frame")
    if reference == "auto":
        reference = "rest" if standing_rest(rest_j, ix) else "first_frame"
    ref_wq = None
    if reference == "rest":
        M = align_axes(rest_j, ix["Hips"], ix["Head"], ix["LeftUpLeg"], ix["RightUpLeg"])
        rest_pts = np.concatenate([rest_j, rest_e]) @ M.T
    else:  # up and facing from the posed skeleton
        r0, t0_ = np.asarray(motion["rotations"], float)[:1], np.asarray(motion["translations"], float)[:1]
        raw, _ = _source_pose(motion, r0, t0_, np.eye(3))
        M = posed_axes(raw[0], ix["Hips"], ix["Head"], [ix["LeftUpLeg"], ix["LeftArm"]],
                       [ix["RightUpLeg"], ix["RightArm"]])
        ref, ref_wq = _source_pose(motion, r0, t0_, M)
        rest_pts, ref_wq = ref[0], ref_wq[0]

    bones, bparents, h0, t0 = rig_arrays(rig)
    lacking = [b for b in REQUIRED if b not in bones]
    if lacking:
        raise InputError(f"retarget: the rig lacks bones {', '.join(lacking)}, expected the 22 Mixamo-named bones")
    if np.any(np.linalg.norm(t0 - h0, axis=1) <= 0):
        raise InputError("retarget: the rig has a zero-length bone")
    # a bone the rig marks follow_parent (an arm's clavicle buried in a big body) turns with its parent
    rigid = {str(b["name"]) for b in rig["bones"] if b.get("follow_parent")}
    heads_j = [-1 if b in rigid else ix.get(b, -1) for b in bones]
    times, rot, trans = resample(motion, fps, start_s, end_s)
    pts, wq = _source_pose(motion, rot, trans, M)
    if facing == "first_frame":
        # the turn acts on the posed source only: the rest alignment (and with it the twist) stays
        Y = face_camera(motion, rot, trans, M, ix)
        pts, wq = pts @ Y.T, quat_mul(np.broadcast_to(matrix_to_quat(Y), wq.shape), wq)
    if ref_wq is not None:  # joint rotations relative to the reference frame, not to the zero rotation
        wq = quat_mul(wq, quat_conj(np.broadcast_to(ref_wq, wq.shape)))
    leaf = leaf_bones(bones, ix, parents)
    D, dirs = _bone_rotations(pts, wq, rest_pts, unit(t0 - h0), heads_j, [ends.get(b, -1) for b in bones], bparents,
                              leaf)

    tlen = {b: float(np.linalg.norm(t0[i] - h0[i])) for i, b in enumerate(bones)}
    slen = {b: float(np.linalg.norm(rest_pts[ends[b]] - rest_pts[ix[b]])) for b in ix if ends[b] >= 0}
    scale = _leg_length(tlen, "target rig") / _leg_length(slen, "source skeleton")
    gp = _ground_points(ix, ends)
    hips, heads, tails = _place(rig, D, pts[:, ix["Hips"]], pts[:, gp, 1].min(1),
                                _clip_ground(motion, M, gp, start_s, times[-1]), scale)
    # the root is not a direction; a leaf follows its joint's rotation, not a direction (_bone_rotations)
    mapped = np.array([h >= 0 and p >= 0 and not lf for h, p, lf in zip(heads_j, bparents, leaf)])
    return Retargeted(bones=bones, times=times, rotations=D, hips=hips, src_dirs=dirs, mapped=mapped,
                      heads=heads, tails=tails, scale=float(scale), mapping=dict(smap.joints), table=smap.table,
                      axes=M, consistency=consistency(dirs, heads, tails, mapped, bones), fps=float(fps))
