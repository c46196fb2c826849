"""rig: lift the drawing's 2D joints into the mesh, build a Mixamo-named armature, skin it (paper §3.3).

Joints are lifted along the front camera's rays to the midpoint between the front and back
surface (a joint off the mesh snaps to the nearest covered pixel first). Bones follow the
AnimatedDrawings joints; the spine is split into Hips/Spine/Spine1/Spine2, the head bone runs from
the neck to the top of the head, hands and feet get short end bones (feet point at the viewer).
Weights are Blender's bone heat; where it fails (silently, headless: unweighted vertices) the
vertices take libigl biharmonic weights instead. Then each part of the drawing keeps to its own
bones (tasks.motion.body_parts): a limb's bones move the drawn limb, the trunk follows hips,
spine, neck and head; a limb drawn outside the body bends where it leaves the trunk. Every vertex ends with <= 4 influences, >= 0,
summing to 1.

Writes rig.json, weights.npz (layout and reader: tasks.motion.rig_format), rig.glb, rig.fbx, rig.png.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.task import Field, Params, TaskContext, task
from tasks.motion.body_parts import segment_distances
from tasks.motion.rig_format import RIG_FORMAT

if TYPE_CHECKING:
    import numpy as np

BONE_PARENTS: dict[str, str | None] = {
    "Hips": None, "Spine": "Hips", "Spine1": "Spine", "Spine2": "Spine1", "Neck": "Spine2", "Head": "Neck",
    **{f"{s}{b}": p for s in ("Left", "Right") for b, p in (
        ("Shoulder", "Spine2"), ("Arm", f"{s}Shoulder"), ("ForeArm", f"{s}Arm"), ("Hand", f"{s}ForeArm"))},
    **{f"{s}{b}": p for s in ("Left", "Right") for b, p in (
        ("UpLeg", "Hips"), ("Leg", f"{s}UpLeg"), ("Foot", f"{s}Leg"), ("ToeBase", f"{s}Foot"))},
}
BONES: tuple[str, ...] = tuple(BONE_PARENTS)
MAX_INFLUENCES = 4


class RigParams(Params):
    """Lengths are fractions of a bone or pixels of a 512-pixel image, scaled with the image side."""

    hand_length: float = Field(0.35, gt=0, le=1, description="hand bone length, fraction of the forearm")
    foot_length: float = Field(0.18, gt=0, le=1, description="foot bone length towards the viewer, fraction of the leg")
    head_margin: float = Field(4.0, ge=0, le=64, description="head bone tail sits this far below the top of the head, pixels")
    weights: str = Field("bone-heat", pattern="^(bone-heat|biharmonic)$",
                         description="skinning: Blender bone heat (biharmonic where it fails) or biharmonic only")
    parts: bool = Field(True, description="part-aware skinning (tasks.motion.body_parts): each limb moves only "
                        "the drawn limb, the trunk follows the spine, neck and head")
    trunk_opening: float = Field(1.6, gt=0, le=8, description="the trunk is the mask opened by a disc this many "
                                 "times the thickest limb's inscribed distance, ratio")
    join_width: float = Field(2.0, ge=0, le=16, description="width of the limb-trunk join, in the limb's "
                              "inscribed distances (its half-thickness), ratio")
    exit_limit: float = Field(0.75, ge=0, le=0.95, description="a limb's first bending joint moves at most this "
                              "far along its upper bone to where the limb leaves the trunk, fraction of the bone")


def lift_joints(joints: np.ndarray, zf: np.ndarray, zb: np.ndarray) -> np.ndarray:
    """Lift (J, 2) pixel joints to (J, 3) world points midway through the mesh; zf/zb (R, R) NaN off it."""
    import numpy as np
    from scipy import ndimage as ndi

    side = zf.shape[0]
    covered = np.isfinite(zf) & np.isfinite(zb)
    _, (ir, ic) = ndi.distance_transform_edt(~covered, return_indices=True)
    c = np.clip(np.rint(joints[:, 0]).astype(int), 0, side - 1)
    r = np.clip(np.rint(joints[:, 1]).astype(int), 0, side - 1)
    off = ~covered[r, c]
    x = np.where(off, ic[r, c], joints[:, 0])
    y = np.where(off, ir[r, c], joints[:, 1])
    r2, c2 = ir[r, c], ic[r, c]
    z = 0.5 * (zf[r2, c2] + zb[r2, c2])
    return np.stack([x + 0.5, side - y - 0.5, z], 1)


def march(start: np.ndarray, direction: np.ndarray, covered: np.ndarray, limit: float) -> np.ndarray:
    """Walk from world (3,) `start` along (3,) `direction` (x, y only) while inside `covered` (R, R)."""
    import numpy as np

    side = covered.shape[0]
    d = np.array([direction[0], direction[1], 0.0])
    d /= max(np.linalg.norm(d), 1e-9)
    last = np.array(start, np.float64)
    for step in np.arange(1.0, limit, 1.0):
        p = start + step * d
        c, r = int(np.floor(p[0])), int(np.floor(side - p[1]))
        if not (0 <= r < side and 0 <= c < side and covered[r, c]):
            break
        last = p
    return last


def bone_layout(j3: dict[str, np.ndarray], covered: np.ndarray, zf: np.ndarray, params: RigParams
                ) -> list[dict]:
    """Place the 22 bones from lifted joints {name: (3,)}; returns [{name, parent, head, tail}]."""
    import numpy as np

    k = covered.shape[0] / 512
    pelvis, chest, neck = j3["root"], j3["torso"], j3["neck"]
    up = neck - pelvis
    seg: dict[str, tuple] = {
        "Hips": (pelvis, pelvis + 0.2 * (chest - pelvis)),
        "Spine": (pelvis + 0.2 * (chest - pelvis), pelvis + 0.55 * (chest - pelvis)),
        "Spine1": (pelvis + 0.55 * (chest - pelvis), chest),
        "Spine2": (chest, chest + 0.6 * (neck - chest)),
        "Neck": (chest + 0.6 * (neck - chest), neck),
    }
    top = march(neck, up, covered, covered.shape[0])
    top = neck + (top - neck) * max(0.2, 1 - params.head_margin * k / max(np.linalg.norm(top - neck), 1e-9))
    seg["Head"] = (neck, top)
    leg_len = np.mean([np.linalg.norm(j3[f"{s}_knee"] - j3[f"{s}_hip"]) + np.linalg.norm(j3[f"{s}_foot"] - j3[f"{s}_knee"])
                       for s in ("left", "right")])
    base = chest + 0.5 * (neck - chest)
    for side, s in (("Left", "left"), ("Right", "right")):
        sh, el, ha = j3[f"{s}_shoulder"], j3[f"{s}_elbow"], j3[f"{s}_hand"]
        seg[f"{side}Shoulder"] = (base + 0.2 * (sh - base), sh)
        seg[f"{side}Arm"], seg[f"{side}ForeArm"] = (sh, el), (el, ha)
        reach = params.hand_length * np.linalg.norm(ha - el)
        seg[f"{side}Hand"] = (ha, march(ha, ha - el, covered, max(reach, 2.0)) if reach >= 2 else ha + (ha - el) * 0.3)
        hip, knee, foot = j3[f"{s}_hip"], j3[f"{s}_knee"], j3[f"{s}_foot"]
        seg[f"{side}UpLeg"], seg[f"{side}Leg"] = (hip, knee), (knee, foot)
        c, r = int(np.clip(foot[0], 0, zf.shape[0] - 1)), int(np.clip(zf.shape[0] - foot[1], 0, zf.shape[0] - 1))
        front = zf[r, c] if np.isfinite(zf[r, c]) else foot[2] + 1
        reach = float(np.clip(min(front - foot[2], params.foot_length * leg_len), 2.0, None))
        toe = foot + np.array([0.0, 0.0, 0.6 * reach])
        seg[f"{side}Foot"], seg[f"{side}ToeBase"] = (foot, toe), (toe, toe + np.array([0.0, 0.0, 0.4 * reach]))
    out = []
    for name in BONES:
        head, tail = (np.asarray(p, np.float64) for p in seg[name])
        if np.linalg.norm(tail - head) < 1.0:  # Blender drops zero-length bones
            tail = head + np.array([0.0, 1.0, 0.0])
        out.append({"name": name, "parent": BONE_PARENTS[name], "head": head.round(4).tolist(),
                    "tail": tail.round(4).tolist()})
    return out


def biharmonic_weights(verts: np.ndarray, faces: np.ndarray, bones: list[dict]) -> np.ndarray:
    """(N, B) skin weights: biharmonic interpolation (libigl, k = 2) of one-hot handles near each bone,
    clamped to >= 0 and normalised."""
    import igl
    import numpy as np

    dist = segment_distances(verts, bones)
    nearest = dist.argmin(1)
    b_idx, bc_col = [], []
    for b in range(len(bones)):
        own = np.flatnonzero(nearest == b)
        if len(own) == 0:
            own = np.array([dist[:, b].argmin()])
        cut = np.quantile(dist[own, b], 0.1)
        sel = own[dist[own, b] <= cut]
        b_idx.append(sel)
        bc_col.append(np.full(len(sel), b))
    # Every connected piece of the mesh needs a handle, or libigl's system is singular (a stick limb
    # of a thin drawing can come off the body as its own piece): give each piece its nearest bone.
    piece = mesh_pieces(len(verts), faces)
    for k in np.setdiff1d(np.unique(piece), piece[np.concatenate(b_idx)]):
        own = np.flatnonzero(piece == k)
        v, b = np.unravel_index(np.argmin(dist[own]), (len(own), len(bones)))
        b_idx.append(own[[v]])
        bc_col.append(np.array([b]))
    bi, bcol = np.concatenate(b_idx), np.concatenate(bc_col)
    bc = np.zeros((len(bi), len(bones)))
    bc[np.arange(len(bi)), bcol] = 1.0
    w = igl.harmonic(np.ascontiguousarray(verts, np.float64), np.ascontiguousarray(faces, np.int64),
                     bi.astype(np.int64), bc, 2)
    w = np.clip(w, 0, None)
    return w / np.maximum(w.sum(1, keepdims=True), 1e-12)


def mesh_pieces(n: int, faces: np.ndarray) -> np.ndarray:
    """Label each of `n` vertices with its connected piece of the (F, 3) triangle mesh; (n,) int."""
    import numpy as np
    from scipy import sparse
    from scipy.sparse.csgraph import connected_components

    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]]])
    adj = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    return connected_components(adj, directed=False)[1]


def limit_influences(w: np.ndarray, k: int = MAX_INFLUENCES) -> tuple[np.ndarray, np.ndarray]:
    """Keep each row's k largest weights of (N, B) `w`, renormalised; returns (N, k) index and weight."""
    import numpy as np

    idx = np.argsort(-w, axis=1)[:, :k]
    top = np.take_along_axis(w, idx, 1)
    top = np.where(top > 1e-4, top, 0.0)
    s = top.sum(1, keepdims=True)
    if (s <= 0).any():
        raise ValueError("limit_influences: a vertex has no weight")
    return idx.astype(np.int64), top / s


def exit_joints(joints: np.ndarray, parts, limit: float) -> tuple[np.ndarray, set[str]]:
    """(16, 2) joints with each buried shoulder / hip moved along its upper bone to where its limb leaves the
    trunk, and the chains whose limb leaves it past `limit` of that bone (at the elbow or knee, or beyond).

    The rig's first bending joint of a limb drawn outside the body (tasks.motion.body_parts.Parts.exits)
    sits where the drawn limb starts, at most `limit` of the way to the elbow / knee; joints.json
    keeps the drawing's joints.
    """
    import numpy as np

    from tasks.common.joints import JOINT_NAMES
    from tasks.motion.body_parts import CHAIN_JOINTS

    out, past = np.array(joints, np.float64), set()
    for ch, e in parts.exits.items():
        if e is None:  # the drawn joint is where the limb starts (a human's shoulder at the trunk's edge)
            continue
        a, b = (JOINT_NAMES.index(n) for n in CHAIN_JOINTS[ch][:2])
        d = out[b] - out[a]
        t = float(np.dot(np.asarray(e) - out[a], d) / max(float(d @ d), 1e-9))
        if t > limit:
            past.add(ch)
        out[a] = out[a] + float(np.clip(t, 0.0, limit)) * d
    return out, past


def rigid_bones(bones: list[dict], parts, past: set[str]) -> list[dict]:
    """Mark `follow_parent` the bones of a limb drawn outside the body that lie inside it.

    An arm's Shoulder bone starts deep in the chest: any turn of it would swing the whole arm, and
    its join, about the chest. Where the limb leaves the body at its elbow or knee (`past`), the
    upper bone is inside the body too, and its turn would pull the visible limb off the rim.
    retarget turns such a bone with its parent (tasks.motion.retarget_solve).
    """
    rigid = {f"{ch[:-3]}Shoulder" for ch in parts.chains if ch.endswith("Arm") and parts.exits[ch] is not None}
    rigid |= {f"{ch[:-3]}{'Arm' if ch.endswith('Arm') else 'UpLeg'}" for ch in past}
    return [dict(b, follow_parent=True) if b["name"] in rigid else b for b in bones]


def skin(verts, faces, bones, mesh_ob, arm_ob, method: str, parts=None) -> tuple[np.ndarray, np.ndarray, str, int]:
    """Weight the mesh: (N, 4) index, (N, 4) weight, the method used, vertices bone heat missed.

    parts: a tasks.motion.body_parts.Parts split of the drawing; each part then keeps to its own bones."""
    from tasks.blender.bpy_scene import auto_weights

    names = [b["name"] for b in bones]
    if method == "biharmonic":
        w, missed, used = biharmonic_weights(verts, faces, bones), len(verts), "biharmonic"
    else:
        w, report = auto_weights(mesh_ob, arm_ob, names)
        empty = w.sum(1) <= 1e-6
        missed, used = int(empty.sum()), "bone-heat"
        if missed:
            w[empty] = biharmonic_weights(verts, faces, bones)[empty]
            used = f"bone-heat, biharmonic for {missed} vertices" + (f" ({report})" if report else "")
    if parts is not None and parts.kept:
        from tasks.motion.body_parts import part_weights

        w, used = part_weights(verts, w, bones, parts), used + ", part-aware"
    idx, wt = limit_influences(w)
    return idx, wt, used, missed


@task(
    params=RigParams, inputs=("prepared", "mesh"),
    outputs=("rig.json", "weights.npz", "rig.glb", "rig.fbx", "rig.png"),
    libraries=("numpy", "scipy", "libigl", "bpy"),
)
def rig(ctx: TaskContext, params: RigParams, prepared: Path, mesh: Path) -> None:
    """Build and skin the armature of the coloured mesh; write it as JSON, GLB, FBX and a preview."""
    import numpy as np

    from tasks.blender import bpy_scene
    from tasks.common.joints import JOINT_NAMES, joints_array, read_joints
    from tasks.common.mesh_io import read_ply
    from tasks.common.mesh_raster import depth_maps
    from tasks.common.npz import write_npz
    from tasks.common.raster import read_prepared, write_png

    verts, faces, colors = read_ply(Path(mesh) / "mesh.ply", "mesh/mesh.ply")
    rgb, mask = read_prepared(prepared)
    side = rgb.shape[0]
    zf, zb = depth_maps(verts, faces, side)
    doc_j = json.loads((Path(prepared) / "joints.json").read_text(encoding="utf-8"))
    tree, parts = None, None
    if doc_j.get("tree"):  # any other joint tree: one bone per drawn joint (tasks.motion.tree_rig)
        from tasks.common.joint_tree import tree_array, tree_from_doc
        from tasks.motion.tree_rig import tree_layout

        tree = tree_from_doc(doc_j, (side, side), "prepared/joints.json")
        j3 = dict(zip(tree.names, lift_joints(tree_array(tree), zf, zb)))
        bones = tree_layout(tree.names, tree.parents, j3, np.isfinite(zf))
    else:
        joints = joints_array(read_joints(Path(prepared) / "joints.json", (side, side), "prepared/joints.json"))
        if params.parts:
            from tasks.motion.body_parts import split_parts

            parts = split_parts(mask > 0, dict(zip(JOINT_NAMES, joints)), params.trunk_opening, params.join_width)
            joints, past = exit_joints(joints, parts, params.exit_limit)
        j3 = dict(zip(JOINT_NAMES, lift_joints(joints, zf, zb)))
        bones = bone_layout(j3, np.isfinite(zf), zf, params)
        if parts is not None:
            bones = rigid_bones(bones, parts, past)
    print(f"rig: {len(bones)} bones, {len(verts)} vertices", flush=True)
    bpy_scene.reset()
    mesh_ob = bpy_scene.add_mesh("character", verts, faces, {"color": colors / 255.0}, "color")
    arm_ob = bpy_scene.add_armature("rig", bones)
    idx, wt, used, missed = skin(verts, faces, bones, mesh_ob, arm_ob, params.weights, parts)
    bpy_scene.bind(mesh_ob, arm_ob, [b["name"] for b in bones], idx, wt)
    bpy_scene.export(ctx.out / "rig.glb", "glb", animated=False)
    bpy_scene.export(ctx.out / "rig.fbx", "fbx", animated=False)
    write_npz(ctx.out / "weights.npz", index=idx, weight=wt)
    doc = {"format": RIG_FORMAT, "side": side, "bones": bones, "weights": used, "unweighted_by_bone_heat": missed}
    if tree is not None:
        doc["tree"] = True
    if parts is not None:
        doc["parts"] = {"trunk_found": parts.kept, **{ch: {
            "radius_px": round(float(parts.radius[k]), 3),
            "exit": None if parts.exits[ch] is None else [round(float(v), 3) for v in parts.exits[ch]]}
            for k, ch in enumerate(parts.chains)}}
    (ctx.out / "rig.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    write_png(ctx.out / "rig.png", weight_preview(verts, faces, side, bones, idx, wt))


def weight_preview(verts, faces, side: int, bones: list[dict], idx: np.ndarray, wt: np.ndarray) -> np.ndarray:
    """(R, R, 3) uint8 front view of the mesh coloured by its skin weights, with the bones drawn."""
    import cv2
    import numpy as np

    from tasks.common.mesh_io import world_to_pixel
    from tasks.common.mesh_raster import shade

    hue = (np.arange(len(bones)) * 37 % 180).astype(np.uint8)
    palette = cv2.cvtColor(np.stack([hue, np.full_like(hue, 200), np.full_like(hue, 255)], 1)[None],
                           cv2.COLOR_HSV2RGB)[0].astype(np.float64)
    colors = np.einsum("nk,nkc->nc", wt, palette[idx])
    img = np.ascontiguousarray(shade(verts, faces, side, 0.0, colors))
    for b in bones:
        (c0, r0), (c1, r1) = world_to_pixel(np.array([b["head"], b["tail"]]), side)
        cv2.line(img, (int(c0), int(r0)), (int(c1), int(r1)), (0, 0, 0), max(1, side // 256), cv2.LINE_AA)
        cv2.circle(img, (int(c0), int(r0)), max(2, side // 128), (255, 255, 255), -1)
    return img
