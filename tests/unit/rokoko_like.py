"""Rokoko-like BVH fixtures: a rest skeleton along +X, 100 fps, End Sites that point anywhere.

A standard upright T-pose (y up, facing +z, the character's left at +x, cm) is re-expressed in
joint frames G_j of the file's own choosing: each joint's frame turns +X onto its (first) child's
bone, with a random twist about it, so every single-child offset lies along +X (the rest skeleton
is a line along +X, as a Rokoko Studio export's is). World poses stay those of the standard
skeleton: L'_j = G_parent^-1 L_j G_j, offset'_j = G_parent^-1 o_j. End Sites, in the leaf's file
frame, point along the bone (+X), across it (+Y) or backwards (-X).
"""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

SKELETON = [  # (name, parent, standard offset, cm)
    ("Hips", None, (0, 100, 0)), ("Spine1", "Hips", (0, 10, 0)), ("Spine2", "Spine1", (0, 10, 0)),
    ("Spine3", "Spine2", (0, 10, 0)), ("Spine4", "Spine3", (0, 10, 0)), ("Neck", "Spine4", (0, 12, 0)),
    ("Head", "Neck", (0, 10, 0)),
    *[j for s, x in (("Left", 1), ("Right", -1)) for j in (
        (f"{s}Shoulder", "Spine4", (4 * x, 8, 0)), (f"{s}Arm", f"{s}Shoulder", (12 * x, 0, 0)),
        (f"{s}ForeArm", f"{s}Arm", (26 * x, 0, 0)), (f"{s}Hand", f"{s}ForeArm", (24 * x, 0, 0)),
        (f"{s}Thigh", "Hips", (9 * x, -5, 0)), (f"{s}Shin", f"{s}Thigh", (0, -42, 0)),
        (f"{s}Foot", f"{s}Shin", (0, -40, 0)), (f"{s}Toe", f"{s}Foot", (0, -6, 12)))],
]
LEAF_DIR = {"Head": (0, 18, 0), "LeftHand": (10, 0, 0), "RightHand": (-10, 0, 0), "LeftToe": (0, 0, 6),
            "RightToe": (0, 0, 6)}
END_SITES = {"along": (1.0, 0.0, 0.0), "across": (0.0, 1.0, 0.0), "backwards": (-1.0, 0.0, 0.0)}


def _frame_onto(d: np.ndarray, twist: float) -> Rotation:
    """A rotation taking +X onto unit(d), then twisted by `twist` radians about d."""
    d = np.asarray(d, float) / np.linalg.norm(d)
    base, _ = Rotation.align_vectors([d], [[1.0, 0.0, 0.0]])
    return Rotation.from_rotvec(twist * d) * base


def rokoko_like_bvh(end_sites: str = "across", frames: int = 6, seed: int = 0, head_nod_deg: float = 25.0,
                    head_roll_deg: float = 0.0) -> str:
    """BVH text: the first frame stands in the standard T-pose, later frames nod and roll the head and move the rest."""
    rng = np.random.default_rng(seed)
    names = [n for n, _, _ in SKELETON]
    parent = {n: p for n, p, _ in SKELETON}
    off = {n: np.asarray(o, float) for n, _, o in SKELETON}
    kids = {n: [c for c, p, _ in SKELETON if p == n] for n in names}
    G = {n: _frame_onto(off[kids[n][0]] if kids[n] else np.asarray(LEAF_DIR[n], float), rng.uniform(-np.pi, np.pi))
         for n in names}
    # standard local rotations: frame 0 the T-pose, then small random turns everywhere plus a head nod / roll
    local = {n: [Rotation.identity()] for n in names}
    for f in range(1, frames):
        k = f / max(frames - 1, 1)
        for n in names:
            local[n].append(Rotation.from_rotvec(rng.normal(0, 0.15, 3)))
        local["Head"][f] = Rotation.from_euler("xz", [head_nod_deg * k, head_roll_deg * k], degrees=True)
    lines = ["HIERARCHY"]

    def write(n: str, depth: int) -> None:
        pad = "  " * depth
        o = off[n] if parent[n] is None else G[parent[n]].inv().apply(off[n])
        lines.append(f"{pad}{'ROOT' if parent[n] is None else 'JOINT'} {n}")
        lines.append(pad + "{")
        lines.append(f"{pad}  OFFSET {' '.join(f'{v:.6f}' for v in (o if parent[n] else (0, 0, 0)))}")
        ch = "Xposition Yposition Zposition Zrotation Xrotation Yrotation" if parent[n] is None else \
            "Zrotation Xrotation Yrotation"
        lines.append(f"{pad}  CHANNELS {6 if parent[n] is None else 3} {ch}")
        for c in kids[n]:
            write(c, depth + 1)
        if not kids[n]:
            e = np.asarray(END_SITES[end_sites]) * np.linalg.norm(LEAF_DIR[n])
            lines.extend([f"{pad}  End Site", pad + "  {", f"{pad}    OFFSET {' '.join(f'{v:.6f}' for v in e)}", pad + "  }"])
        lines.append(pad + "}")

    write("Hips", 0)
    lines += ["MOTION", f"Frames: {frames}", "Frame Time: 0.01"]
    for f in range(frames):
        row = [*off["Hips"]]
        for n in names:
            gp = G[parent[n]] if parent[n] else Rotation.identity()
            row += list((gp.inv() * local[n][f] * G[n]).as_euler("ZXY", degrees=True))
        lines.append(" ".join(f"{v:.6f}" for v in row))
    return "\n".join(lines) + "\n"
