"""Estimate the 16 AnimatedDrawings joints of a frontal character from its mask alone.

The mask's skeleton (pruned of spurs) gives the extremities: the head is its highest central node,
hands and feet are end points picked by direction from the mask's centroid. Shortest skeleton
paths give the rest, following AnimatedDrawings' conventions (checked on examples/characters):
the legs' paths part at the crotch and the arms' paths join that trunk; shoulders and hips sit one
body radius out along the limb, hands and feet just short of its tip, elbows and knees half way;
root and hip lie between the hips, torso between the shoulders, and "neck" at the head's centre.
Any blob yields 16 joints inside the mask: missing end points fall back to the mask's extreme
pixels, and every joint is finally snapped onto the mask.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

from tasks.common.joints import JOINT_NAMES

if TYPE_CHECKING:
    import numpy as np

# Smoothing of the mask before thinning, fraction of the image side (removes jaggy-edge spurs).
SMOOTH_FRAC = 0.006
# A branch is a spur when it sticks out of the body's inscribed disc at its junction by less than
# this, fraction of the image side.
SPUR_FRAC = 0.04
# Shoulders and hips sit this many body radii (distance transform at the junction) out along the limb.
LIMB_ROOT_RADII = 1.0
# Hands and feet sit this fraction of the way along the limb's path (the path's end is the tip of
# the fingers or toes; AnimatedDrawings marks the wrist and ankle).
LIMB_END_FRAC = 0.9
# Head: the skeleton node maximising height above the centre minus this times its lateral offset.
HEAD_LATERAL_COST = 1.5
# The neck joint (AnimatedDrawings puts it at the head's centre) is the thickest point above a neck
# narrower than this fraction of it; without such a neck, this fraction of the way from the head
# end to the chest.
NECK_CONSTRICTION = 0.85
NECK_FRAC = 0.5


@dataclass
class Skeleton:
    """A skeleton as a graph: (N, 2) x, y pixel coordinates, sparse (N, N) step lengths, radii."""

    xy: np.ndarray
    graph: object  # scipy.sparse.csr_matrix
    radius: np.ndarray  # (N,) distance to the background at each node, pixels

    def ends(self) -> np.ndarray:
        """Indices of nodes with exactly one neighbour."""
        import numpy as np

        return np.flatnonzero(np.diff(self.graph.indptr) == 1)


def clean_mask(mask: np.ndarray) -> np.ndarray:
    """Keep the largest component of an (H, W) bool mask, hole-filled and smoothed; (H, W) bool."""
    import cv2
    import numpy as np
    from scipy import ndimage

    n, lab, stats, _ = cv2.connectedComponentsWithStats(mask.astype(np.uint8), connectivity=8)
    if n > 2:
        mask = lab == 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    mask = ndimage.binary_fill_holes(mask)
    sigma = SMOOTH_FRAC * max(mask.shape)
    smooth = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), sigma) > 0.5
    return smooth if smooth.sum() > 0.5 * mask.sum() else mask  # thin shapes would vanish


def skeleton_graph(skel: np.ndarray, dist: np.ndarray) -> Skeleton:
    """Turn an (H, W) bool one-pixel skeleton into a graph of 8-connected steps."""
    import numpy as np
    from scipy import sparse

    ys, xs = np.nonzero(skel)
    index = -np.ones(skel.shape, np.int64)
    index[ys, xs] = np.arange(len(xs))
    rows, cols, wts = [], [], []
    h, w = skel.shape
    for dy, dx in ((0, 1), (1, -1), (1, 0), (1, 1)):
        ny, nx = ys + dy, xs + dx
        ok = (ny >= 0) & (ny < h) & (nx >= 0) & (nx < w)
        ok[ok] = skel[ny[ok], nx[ok]]
        a, b = index[ys[ok], xs[ok]], index[ny[ok], nx[ok]]
        step = float(np.hypot(dx, dy))
        rows += [a, b]
        cols += [b, a]
        wts += [np.full(len(a), step)] * 2
    n = len(xs)
    g = sparse.csr_matrix((np.concatenate(wts), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
    return Skeleton(np.stack([xs, ys], 1).astype(np.float64), g, dist[ys, xs].astype(np.float64))


def thin(mask: np.ndarray) -> np.ndarray:
    """Thin an (H, W) bool mask to its one-pixel, 8-connected skeleton (Zhang); (H, W) bool."""
    from skimage.morphology import skeletonize

    return skeletonize(mask)


def spurs(sk: Skeleton, spur_px: float) -> list[tuple[list[int], int]]:
    """List (node path, junction) of end branches sticking out of their junction's disc by < `spur_px`."""
    import numpy as np

    deg = np.diff(sk.graph.indptr)
    out = []
    for e in sk.ends():
        path, prev, cur = [int(e)], -1, int(e)
        while deg[cur] <= 2:
            nbrs = [int(v) for v in sk.graph.indices[sk.graph.indptr[cur] : sk.graph.indptr[cur + 1]] if v != prev]
            if not nbrs:
                break  # a bare segment: nothing to prune
            prev, cur = cur, nbrs[0]
            path.append(cur)
        if deg[cur] <= 2:
            continue
        length = float(np.hypot(*np.diff(sk.xy[path], axis=0).T).sum())
        if length + sk.radius[e] - sk.radius[cur] < spur_px:
            out.append((path[:-1], cur))
    return out


def pruned_skeleton(mask: np.ndarray, spur_px: float) -> Skeleton:
    """Skeletonize an (H, W) bool mask and remove spurs, shortest first, until none is left."""
    import cv2
    import numpy as np

    dist = cv2.distanceTransform(np.pad(mask, 1).astype(np.uint8), cv2.DIST_L2, 5)[1:-1, 1:-1]
    skel = thin(mask)
    for _ in range(50):
        sk = skeleton_graph(skel, dist)
        found = spurs(sk, spur_px)
        if not found or len(sk.ends()) <= 2:
            break
        # One spur per junction per round, the shortest: two spurs of a fork each look like the
        # other's spur, and removing the shorter lets the longer become the main branch.
        seen: set[int] = set()
        for path, junction in sorted(found, key=lambda f: len(f[0])):
            if junction not in seen:
                seen.add(junction)
                xs, ys = sk.xy[path].T.astype(int)
                skel[ys, xs] = False
        skel = thin(skel)
    return skeleton_graph(skel, dist)


def pick_extremities(sk: Skeleton, centre: np.ndarray) -> dict[str, int]:
    """Choose skeleton nodes for head, hands and feet by their direction from `centre` (x, y)."""
    import numpy as np

    v_all = sk.xy - centre
    # The head is high and central; a head with hair or ears may end in a fork, not an end point.
    head = int(np.argmax(-v_all[:, 1] - HEAD_LATERAL_COST * np.abs(v_all[:, 0])))
    out = {"neck": head}
    rest = [int(e) for e in sk.ends() if e != head]
    v = {e: v_all[e] for e in rest}
    low = [e for e in rest if v[e][1] > 0]
    if low:
        first = max(low, key=lambda e: v[e][1])  # the lowest end point is a foot...
        other = [e for e in low if e != first and np.sign(v[e][0]) != np.sign(v[first][0])]
        feet = [first] + ([max(other, key=lambda e: v[e][1])] if other else [])  # ...and the lowest across
        feet.sort(key=lambda e: v[e][0])
        names = ("right_foot", "left_foot") if len(feet) == 2 else ("right_foot" if v[first][0] < 0 else "left_foot",)
        out.update(zip(names, feet))
        rest = [e for e in rest if e not in feet]
    for side, sign in (("right_hand", -1.0), ("left_hand", 1.0)):
        cand = [e for e in rest if np.sign(v[e][0]) == sign]
        if cand:
            out[side] = max(cand, key=lambda e: sign * v[e][0])  # the most lateral end point
    return out


def extreme_points(mask: np.ndarray, centre: np.ndarray) -> dict[str, np.ndarray]:
    """Fallback extremities: the mask's top, leftmost/rightmost upper and lowest side pixels, (x, y)."""
    import numpy as np

    ys, xs = np.nonzero(mask)
    cx = centre[0]
    top = np.argmin(ys + 0.5 * np.abs(xs - cx))
    upper = ys <= np.percentile(ys, 60)
    out = {"neck": np.array([xs[top], ys[top]], float)}
    for name, pick in (("right_hand", np.argmin), ("left_hand", np.argmax)):
        i = pick(np.where(upper, xs, xs.mean()))
        out[name] = np.array([xs[i], ys[i]], float)
    for name, side in (("right_foot", xs <= cx), ("left_foot", xs >= cx)):
        sel = side if side.any() else np.ones_like(side)
        i = np.flatnonzero(sel)[np.argmax(ys[sel])]
        out[name] = np.array([xs[i], ys[i]], float)
    return out


class Paths:
    """Shortest skeleton paths from a few source nodes."""

    def __init__(self, sk: Skeleton, sources: list[int]):
        from scipy.sparse.csgraph import dijkstra

        self.sk = sk
        self.sources = list(dict.fromkeys(sources))
        self.dist, self.pred = dijkstra(sk.graph, indices=self.sources, return_predecessors=True)

    def path(self, a: int, b: int) -> list[int]:
        """Nodes from source `a` to node `b`, both included."""
        row = self.sources.index(a)
        out = [b]
        while out[-1] != a and self.pred[row, out[-1]] >= 0:
            out.append(int(self.pred[row, out[-1]]))
        return out[::-1]

    def along(self, path: list[int], length: float) -> np.ndarray:
        """The (x, y) point at arc `length` along `path` (clamped to its ends), pixels."""
        import numpy as np

        pts = self.sk.xy[path]
        if len(pts) == 1:
            return pts[0].copy()
        cum = np.concatenate([[0.0], np.cumsum(np.hypot(*np.diff(pts, axis=0).T))])
        return np.array([np.interp(length, cum, pts[:, 0]), np.interp(length, cum, pts[:, 1])])

    def length(self, path: list[int]) -> float:
        """Arc length of `path`, pixels."""
        import numpy as np

        return float(np.hypot(*np.diff(self.sk.xy[path], axis=0).T).sum()) if len(path) > 1 else 0.0


def _largest_part(sk: Skeleton) -> Skeleton:
    """Keep the largest connected part of a skeleton graph."""
    import numpy as np
    from scipy.sparse.csgraph import connected_components

    n, lab = connected_components(sk.graph, directed=False)
    if n <= 1:
        return sk
    keep = np.flatnonzero(lab == np.argmax(np.bincount(lab)))
    return Skeleton(sk.xy[keep], sk.graph[keep][:, keep].tocsr(), sk.radius[keep])


def snap_inside(mask: np.ndarray, xy: np.ndarray) -> np.ndarray:
    """Move each of (N, 2) points not on an (H, W) bool mask pixel to the nearest one; (N, 2)."""
    import numpy as np
    from scipy import ndimage

    h, w = mask.shape
    _, (iy, ix) = ndimage.distance_transform_edt(~mask, return_indices=True)
    out = np.asarray(xy, np.float64).copy()
    for k, (x, y) in enumerate(out):
        r, c = int(np.clip(np.rint(y), 0, h - 1)), int(np.clip(np.rint(x), 0, w - 1))
        if not mask[r, c] or not (0 <= x <= w - 1 and 0 <= y <= h - 1):
            out[k] = (ix[r, c], iy[r, c])
    return out


def estimate_joints(mask: np.ndarray) -> np.ndarray:
    """Estimate the 16 joints (JOINT_NAMES order) of a frontal character's (H, W) bool mask; (16, 2) x, y."""
    import numpy as np

    if not mask.any():
        raise ValueError("estimate_joints needs a mask with at least one foreground pixel")
    body = clean_mask(mask)
    sk = _largest_part(pruned_skeleton(body, SPUR_FRAC * max(body.shape)))
    ys, xs = np.nonzero(body)
    centre = np.array([xs.mean(), ys.mean()])
    ends = pick_extremities(sk, centre)
    fallback = extreme_points(body, centre)
    tips = {n: sk.xy[ends[n]] if n in ends else fallback[n] for n in fallback}
    node = {n: ends[n] if n in ends else int(np.argmin(np.hypot(*(sk.xy - p).T))) for n, p in tips.items()}
    joints = place_joints(sk, node, tips)
    return snap_inside(mask, snap_inside(body, np.array([joints[n] for n in JOINT_NAMES])))


def place_joints(sk: Skeleton, node: dict[str, int], tips: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Place all 16 joints from the skeleton nodes of the 5 extremities and their (x, y) `tips`."""

    paths = Paths(sk, list(node.values()))
    head = node["neck"]
    to_feet = [paths.path(head, node[f]) for f in ("right_foot", "left_foot")]
    common = 0
    while common < min(map(len, to_feet)) and to_feet[0][common] == to_feet[1][common]:
        common += 1
    trunk = to_feet[0][:common]
    if common == len(to_feet[0]) or common == len(to_feet[1]):  # one leg, or feet on the trunk
        trunk = to_feet[0][: max(1, int(0.6 * len(to_feet[0])))]
    crotch = trunk[-1]
    on_trunk = {n: k for k, n in enumerate(trunk)}
    j: dict[str, np.ndarray] = {}
    arm_roots = {}
    for side in ("right", "left"):
        arm = paths.path(node[f"{side}_hand"], crotch)[::-1]  # crotch ... hand
        k = max((i for i, n in enumerate(arm) if n in on_trunk), default=0)
        arm_roots[side] = on_trunk.get(arm[k], len(trunk) - 1)
        j.update(limb(paths, sk, arm[k:], tips[f"{side}_hand"], f"{side}_shoulder", f"{side}_elbow", f"{side}_hand"))
        leg = paths.path(node[f"{side}_foot"], crotch)[::-1]
        j.update(limb(paths, sk, leg, tips[f"{side}_foot"], f"{side}_hip", f"{side}_knee", f"{side}_foot"))
    # AnimatedDrawings puts the pelvis between the hips and the chest between the shoulders.
    j["root"] = j["hip"] = 0.5 * (j["right_hip"] + j["left_hip"])
    j["torso"] = 0.5 * (j["right_shoulder"] + j["left_shoulder"])
    chest = trunk[min(arm_roots.values())]
    j["neck"] = head_centre(paths, trunk[: on_trunk[chest] + 1])
    return j


def head_centre(paths: Paths, neck_path: list[int]) -> np.ndarray:
    """Find the head's centre on the path from the head end to the chest: the thickest point above
    the neck's constriction, or a fixed fraction of the way down when there is no constriction."""
    import numpy as np

    r = paths.sk.radius[neck_path]
    narrow = int(np.argmin(r))
    if narrow > 0 and r[narrow] < NECK_CONSTRICTION * r[:narrow].max():
        return paths.sk.xy[neck_path[int(np.argmax(r[:narrow]))]].copy()
    return paths.along(neck_path, NECK_FRAC * paths.length(neck_path))


def limb(
    paths: Paths, sk: Skeleton, path: list[int], tip: np.ndarray, root: str, mid: str, end: str
) -> dict[str, np.ndarray]:
    """Place a limb's joints along `path` (body first): root one body radius out, end near the tip,
    middle half way between."""
    total = paths.length(path)
    a = min(LIMB_ROOT_RADII * sk.radius[path[0]], 0.45 * total)
    b = max(LIMB_END_FRAC * total, a)
    end_xy = paths.along(path, b) if b < total else tip
    return {root: paths.along(path, a), mid: paths.along(path, 0.5 * (a + b)), end: end_xy}
