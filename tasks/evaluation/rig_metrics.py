"""Score a rig and its posed clips (issue 28): what the trunk gives the limbs, what limbs keep, stretch, folds, head roll.

- core limb weight: the mean skin weight on arm and leg bones (Shoulder, Arm, ForeArm, Hand,
  UpLeg, Leg, Foot, ToeBase) of the vertices in the body's core, the core being where the mask's
  inscribed distance (distance to the mask's edge) is at least half its maximum; vertices are
  placed on the mask by their rest (x, y);
- own-chain share: the mean weight that a limb's vertices give to that limb's chain (the worst
  limb); a limb's vertices are those nearest (in the image) to its forearm or shin bones, where the
  mask is no thicker than 1.5 × the limb's median inscribed distance along that bone;
- edge stretch: the largest posed / rest length of any mesh edge over the clip's frames;
- flipped faces: faces whose posed normal points against their rest normal turned by the face's
  blended bone rotation (a fold), counted over the clip (the largest count of any frame);
- head roll: the angle, about the viewing axis, of the head's world rotation relative to the neck's.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

ARM = ("Shoulder", "Arm", "ForeArm", "Hand")
LEG = ("UpLeg", "Leg", "Foot", "ToeBase")
CHAINS = {f"{s}{part}": tuple(f"{s}{b}" for b in bones) for s in ("Left", "Right")
          for part, bones in (("Arm", ARM), ("Leg", LEG))}
DISTAL = {f"{s}Arm": (f"{s}ForeArm", f"{s}Hand") for s in ("Left", "Right")} | {
    f"{s}Leg": (f"{s}Leg", f"{s}Foot") for s in ("Left", "Right")}  # the first of each sets the limb's thickness


def dense_weights(index: np.ndarray, weight: np.ndarray, n_bones: int) -> np.ndarray:
    """(V, B) weights from (V, K) bone indices and weights."""
    import numpy as np

    w = np.zeros((len(index), n_bones))
    np.add.at(w, (np.arange(len(index))[:, None], index), weight)
    return w


def vertex_pixels(verts: np.ndarray, side: int) -> tuple[np.ndarray, np.ndarray]:
    """(V,) row and column of the mask pixel under each (V, 3) rest vertex (world x right, y up, pixels)."""
    import numpy as np

    c = np.clip(np.floor(verts[:, 0]).astype(int), 0, side - 1)
    r = np.clip(np.floor(side - verts[:, 1]).astype(int), 0, side - 1)
    return r, c


def core_vertices(verts: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(V,) bool: rest vertices over the mask pixels whose inscribed distance is >= half its maximum."""
    from scipy import ndimage as ndi

    dt = ndi.distance_transform_edt(mask)
    r, c = vertex_pixels(verts, mask.shape[0])
    return dt[r, c] >= 0.5 * dt.max()


def limb_vertices(verts: np.ndarray, bones: list[dict], mask: np.ndarray) -> dict[str, np.ndarray]:
    """{chain: (V,) bool}: vertices whose nearest bone in the image is the chain's forearm/hand or shin/foot, over
    mask pixels no thicker than 1.5 × that limb (local thickness: outside the mask opened by a disc that big)."""
    import numpy as np
    from scipy import ndimage as ndi
    from skimage.morphology import disk

    from tasks.motion.body_parts import segment_distances

    dt = ndi.distance_transform_edt(mask)
    r, c = vertex_pixels(verts, mask.shape[0])
    thin = {}
    for ch, (a, _b) in DISTAL.items():
        seg = [bb for bb in bones if bb["name"] == a][0]
        n = 32
        t = np.linspace(0, 1, n)[:, None]
        pts = np.asarray(seg["head"])[None, :2] * (1 - t) + np.asarray(seg["tail"])[None, :2] * t
        pr, pc = vertex_pixels(np.column_stack([pts, np.zeros(n)]), mask.shape[0])
        on = mask[pr, pc]
        rad = float(np.median(dt[pr[on], pc[on]])) if on.any() else 1.0
        thin[ch] = ~ndi.binary_opening(mask, structure=disk(max(1, int(round(1.5 * rad)))))[r, c]

    names = [b["name"] for b in bones]
    flat = [dict(b, head=[*b["head"][:2], 0.0], tail=[*b["tail"][:2], 0.0]) for b in bones]
    p = np.column_stack([verts[:, :2], np.zeros(len(verts))])
    nearest = segment_distances(p, flat).argmin(1)
    return {ch: np.isin(nearest, [names.index(b) for b in DISTAL[ch]]) & thin[ch] for ch in CHAINS}


def rig_scores(verts: np.ndarray, bones: list[dict], index: np.ndarray, weight: np.ndarray, mask: np.ndarray) -> dict:
    """Core limb weight, own-chain share (worst and per chain) of a rig; (V, 3) rest verts, (R, R) bool mask."""
    import numpy as np

    names = [b["name"] for b in bones]
    w = dense_weights(index, weight, len(names))
    core = core_vertices(verts, mask)
    limb_cols = [i for i, n in enumerate(names) if n.endswith(ARM + LEG)]
    own = {}
    for ch, sel in limb_vertices(verts, bones, mask).items():
        if sel.any():
            own[ch] = float(w[np.ix_(sel, [names.index(b) for b in CHAINS[ch]])].sum(1).mean())
    return {"core_limb_weight": float(w[core][:, limb_cols].sum(1).mean()) if core.any() else 0.0,
            "core_vertices": int(core.sum()), "own_chain_share": min(own.values()) if own else 1.0,
            "own_chain": own}


def pose_scores(rest: np.ndarray, posed: np.ndarray, faces: np.ndarray, blend_rot: np.ndarray | None = None) -> dict:
    """Largest edge stretch (posed / rest length) and flipped-face count of (V, 3) rest / (F, V, 3) posed frames.

    blend_rot: (F, V, 3, 3) per-vertex blended bone rotations; a face flips when its posed normal
    points against its rest normal turned by its vertices' mean rotation (without it: the rest normal).
    """
    import numpy as np

    e = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1), axis=0)
    rest_len = np.linalg.norm(rest[e[:, 0]] - rest[e[:, 1]], axis=1)
    ok = rest_len > 1e-6
    n0 = np.cross(rest[faces[:, 1]] - rest[faces[:, 0]], rest[faces[:, 2]] - rest[faces[:, 0]])
    big = np.linalg.norm(n0, axis=1) > 1e-6 * max(float(np.median(np.linalg.norm(n0, axis=1))), 1e-12)
    stretch, flips = 1.0, 0
    for f in range(posed.shape[0]):
        p = posed[f]
        ln = np.linalg.norm(p[e[ok, 0]] - p[e[ok, 1]], axis=1)
        stretch = max(stretch, float((ln / rest_len[ok]).max()))
        n1 = np.cross(p[faces[:, 1]] - p[faces[:, 0]], p[faces[:, 2]] - p[faces[:, 0]])
        ref = n0 if blend_rot is None else np.einsum("fij,fj->fi", blend_rot[f][faces].mean(1), n0)
        flips = max(flips, int(((np.einsum("fi,fi->f", n1, ref) < 0) & big).sum()))
    return {"max_edge_stretch": stretch, "flipped_faces": flips}


def head_roll_deg(rotations: np.ndarray, bones: tuple[str, ...] | list[str]) -> np.ndarray:
    """(F,) signed degrees: the head's world delta rotation relative to the neck's, its twist about the view axis (z).

    rotations: (F, B, 4) world delta rotations (w, x, y, z) of the rig's bones, rest -> posed; the
    drawing's own head roll (rest) is 0.
    """
    import numpy as np

    from tasks.motion.quaternions import quat_conj, quat_mul

    bones = list(bones)
    rel = quat_mul(quat_conj(rotations[:, bones.index("Neck")]), rotations[:, bones.index("Head")])
    rel = rel * np.where(rel[:, :1] < 0, -1.0, 1.0)
    return np.degrees(2 * np.arctan2(rel[:, 3], rel[:, 0]))
