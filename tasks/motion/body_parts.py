"""Split a drawing into its trunk and its limbs, and skin each part to its own bones (issue 28).

Bone heat alone gives a big body to the limb bones that cross it: the drawing's shoulders and
hips sit deep inside a bulb, so a raised arm lifts the bulb's top into a lump. Here, in the image:

- each limb's thickness r_k is the median inscribed distance (distance to the mask's edge) along
  its distal segment (elbow -> hand, knee -> ankle);
- the trunk is the piece of the mask opened by a disc `opening` × the thickest limb's r (what no
  limb is thick enough to be) that holds the pelvis or chest; any other mask part belongs to a
  limb if that limb's distal segment runs through it (split between limbs by the nearest chain),
  else to the trunk (ears, hair, a neck);
- a limb leaves the trunk where its chain, walked from the shoulder or hip, first enters its own
  part: where the drawn shoulder / hip is buried in the body (deeper than 2 r_k from its edge), the
  rig's first bending joint goes there (tasks.motion.rig.exit_joints), and the bones left inside
  the body follow their parent (tasks.motion.rig.rigid_bones);
- membership m_k: 1 inside limb k, falling off with the distance from it by a smoothstep to 0 at
  `join` × r_k, and no less than RIM × the body's largest inscribed distance (a stick's own
  thickness would make its join one mesh edge wide): the band lies outside the limb (on the trunk, or on another limb the drawing
  joins it to), so the whole limb moves with its chain and the rim it leaves from bends with it;
- a limb whose drawn shoulder / hip is not buried (a human's, at the trunk's edge) also keeps
  m_k = 1 over the body's rim, fading to 0 from CORE - RIM_FADE to CORE × the largest inscribed
  distance: there bone heat's own blend stays, and only the thick core is the trunk's alone;
- weights: with s_k the share bone heat gives chain k and M_k = m_k · s_k,
  (1 - Σ M_k) · w(trunk bones) + Σ M_k · w(chain k bones), each w the bone-heat weights restricted
  to those bones and renormalised, with a little inverse-distance weight on the same bones mixed in
  so that a vertex bone heat gave none of them still gets an answer. Inside a limb and across a
  human's armpit or hip, bone heat's own blend stays; only the trunk beyond the join band loses
  its limb weight.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

RIM = 0.5  # a join is no narrower than this fraction of the body's inscribed radius (sticks on a big body)
CORE, RIM_FADE = 0.5, 0.35  # a human's core: inscribed distance >= CORE × its maximum, faded in over RIM_FADE
BURIED = 2.0  # a drawn shoulder / hip this many limb half-thicknesses inside the body: the limb starts elsewhere
TRUNK_BONES = ("Hips", "Spine", "Spine1", "Spine2", "Neck", "Head")
CHAINS: dict[str, tuple[str, ...]] = {
    **{f"{s}Arm": (f"{s}Shoulder", f"{s}Arm", f"{s}ForeArm", f"{s}Hand") for s in ("Left", "Right")},
    **{f"{s}Leg": (f"{s}UpLeg", f"{s}Leg", f"{s}Foot", f"{s}ToeBase") for s in ("Left", "Right")},
}
CHAIN_JOINTS: dict[str, tuple[str, ...]] = {  # drawing joints along each chain, proximal first
    **{f"{S}Arm": (f"{s}_shoulder", f"{s}_elbow", f"{s}_hand") for S, s in (("Left", "left"), ("Right", "right"))},
    **{f"{S}Leg": (f"{s}_hip", f"{s}_knee", f"{s}_foot") for S, s in (("Left", "left"), ("Right", "right"))},
}


@dataclass(frozen=True)
class Parts:
    """The part split of one drawing. label (R, R) int: 0 trunk, k + 1 chain k of `chains`, -1 off the mask;
    full (R, R): label, off the mask that of the nearest mask pixel;
    membership (K, R, R) float in [0, 1]; radius (K,) limb thickness, px; depth (K,) inscribed distance
    at the chain's drawn shoulder / hip, px; exits {chain: (2,) x, y pixel} where the chain leaves the
    trunk (None: the chain starts in its own part); kept: whether a trunk was found."""

    chains: tuple[str, ...]
    label: np.ndarray
    full: np.ndarray
    membership: np.ndarray
    radius: np.ndarray
    depth: np.ndarray
    exits: dict
    kept: bool


def _samples(a: np.ndarray, b: np.ndarray, step: float = 1.0) -> np.ndarray:
    """(S, 2) points every `step` px from a to b (x, y pixel coordinates)."""
    import numpy as np

    n = max(int(np.ceil(np.linalg.norm(b - a) / step)), 1)
    return a + (b - a) * (np.arange(n + 1) / n)[:, None]


def _inside(mask: np.ndarray, pts: np.ndarray) -> np.ndarray:
    import numpy as np

    c = np.clip(np.floor(pts[:, 0]).astype(int), 0, mask.shape[1] - 1)
    r = np.clip(np.floor(pts[:, 1]).astype(int), 0, mask.shape[0] - 1)
    return r, c


def split_parts(mask: np.ndarray, joints: dict[str, np.ndarray], opening: float = 1.6, join: float = 2.0) -> Parts:
    """Split the (R, R) bool mask into trunk and limbs from the drawing's 2D joints {name: (2,) x, y pixel}."""
    import numpy as np
    from scipy import ndimage as ndi
    from skimage.morphology import disk

    mask = np.asarray(mask, bool)
    dt = ndi.distance_transform_edt(mask)
    chains = tuple(CHAINS)
    radius = np.zeros(len(chains))
    pr, pc = _inside(mask, np.array([joints[CHAIN_JOINTS[ch][0]] for ch in chains], float))
    depth = dt[pr, pc]
    distal = []
    for k, ch in enumerate(chains):
        j = [np.asarray(joints[n], float) for n in CHAIN_JOINTS[ch]]
        pts = _samples(j[1], j[2])
        r, c = _inside(mask, pts)
        on = mask[r, c]
        radius[k] = float(np.median(dt[r[on], c[on]])) if on.any() else 1.0
        distal.append((r[on], c[on]))
    rho = max(1, int(round(opening * radius.max())))
    trunk = ndi.binary_opening(mask, structure=disk(rho))
    core = [np.asarray(joints[n], float) for n in ("root", "torso")]
    tr, tc = _inside(mask, np.array(core))
    label = np.where(mask, 0, -1)
    empty = Parts(chains, label, label, np.zeros((len(chains),) + mask.shape), radius, depth, {ch: None for ch in chains},
                  False)
    if not trunk[tr, tc].any():  # no part of the body is thicker than the limbs: nothing to split
        return empty
    # the trunk is the thick piece the pelvis or chest is in; another thick piece (a big foot, a
    # head on a thin neck) is sorted below like any other part the opening removed
    pieces, _ = ndi.label(trunk)
    trunk = np.isin(pieces, np.setdiff1d(pieces[tr, tc], [0]))
    comps, _ = ndi.label(mask & ~trunk)
    owners: dict[int, list[int]] = {}
    for k, (r, c) in enumerate(distal):
        for comp in np.unique(comps[r, c]):
            if comp > 0:
                owners.setdefault(int(comp), []).append(k)
    if not owners:
        return empty
    # pixels of a shared part go to the nearest chain (distance to its distal samples)
    near = np.stack([ndi.distance_transform_edt(~_seed(mask.shape, r, c)) for r, c in distal])
    for comp, ks in owners.items():
        sel = comps == comp
        best = np.asarray(ks)[np.argmin(near[ks][:, sel], axis=0)]
        label[sel] = best + 1
    member = np.zeros((len(chains),) + mask.shape)
    # off the mask (the mesh's rim), a pixel takes the part of the nearest mask pixel
    _, (ir, ic) = ndi.distance_transform_edt(~mask, return_indices=True)
    full, dt_full = label[ir, ic], dt[ir, ic]
    exits: dict = {}
    for k, ch in enumerate(chains):
        own = label == k + 1
        if not own.any():
            exits[ch] = None
            continue
        band = max(join * radius[k], RIM * float(dt.max()), 1.0)
        chain = [np.asarray(joints[n], float) for n in CHAIN_JOINTS[ch]]
        exits[ch] = _exit(own, chain) if depth[k] > BURIED * radius[k] else None
        u = np.clip(1.0 - ndi.distance_transform_edt(full != k + 1) / band, 0, 1)
        if exits[ch] is None:
            # a limb starting at the body's edge (a human's) keeps bone heat's blend on the trunk's
            # rim too; only the body's core, where the trunk is thickest, is the trunk's alone
            u = np.maximum(u, np.clip((CORE * dt_full.max() - dt_full) / (RIM_FADE * dt_full.max()), 0, 1))
        member[k] = u * u * (3 - 2 * u)
    return Parts(chains, label, full, member, radius, depth, exits, True)


def _seed(shape, r, c):
    import numpy as np

    m = np.zeros(shape, bool)
    m[r, c] = True
    return m


def _exit(own: np.ndarray, joints: list[np.ndarray]) -> np.ndarray | None:
    """Where the chain through `joints` (proximal first) first enters its own part `own`; None if it starts there."""
    import numpy as np

    pts = np.concatenate([_samples(a, b) for a, b in zip(joints, joints[1:])])
    r, c = _inside(own, pts)
    hit = np.flatnonzero(own[r, c])
    if len(hit) == 0 or hit[0] == 0:
        return None
    return pts[hit[0]]


def segment_distances(verts: np.ndarray, bones: list[dict]) -> np.ndarray:
    """(N, B) distance from each vertex to each bone segment."""
    import numpy as np

    h = np.array([b["head"] for b in bones])
    t = np.array([b["tail"] for b in bones])
    d = t - h
    s = np.clip(np.einsum("nbk,bk->nb", verts[:, None] - h[None], d) / np.maximum((d * d).sum(1), 1e-12), 0, 1)
    return np.linalg.norm(verts[:, None] - (h[None] + s[..., None] * d[None]), axis=2)


def part_weights(verts: np.ndarray, base: np.ndarray, bones: list[dict], parts: Parts, mix: float = 1e-3) -> np.ndarray:
    """(V, B) weights: each part's bones, blended by membership; (V, 3) rest verts, (V, B) base (bone heat) weights."""
    import numpy as np

    names = [b["name"] for b in bones]
    side = parts.label.shape[0]
    c = np.clip(np.floor(verts[:, 0]).astype(int), 0, side - 1)
    r = np.clip(np.floor(side - verts[:, 1]).astype(int), 0, side - 1)
    # a limb's share is what bone heat gives its chain, cut to its part: the joins stay bone heat's
    # (an armpit, a hip), only the trunk beyond the join band is taken from the limbs
    share = np.stack([base[:, [names.index(b) for b in CHAINS[ch] if b in names]].sum(1) for ch in parts.chains], 1)
    m = parts.membership[:, r, c].T * np.clip(share / np.maximum(base.sum(1, keepdims=True), 1e-12), 0, 1)  # (V, K)
    inv = 1.0 / np.maximum(segment_distances(verts, bones), 0.5) ** 4

    def restricted(group: tuple[str, ...]) -> np.ndarray:
        cols = [names.index(b) for b in group if b in names]
        w = np.zeros_like(base)
        d = inv[:, cols] / inv[:, cols].sum(1, keepdims=True)
        h = base[:, cols]
        g = h + mix * d
        w[:, cols] = g / g.sum(1, keepdims=True)
        return w

    trunk = restricted(TRUNK_BONES)
    out = (1.0 - m.sum(1, keepdims=True)) * trunk
    for k, ch in enumerate(parts.chains):
        out += m[:, k:k + 1] * restricted(CHAINS[ch])
    return out / out.sum(1, keepdims=True)
