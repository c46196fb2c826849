"""Clean up the ink of a drawing photographed on paper: half-coverage edges, ruled lines, pen-lift gaps.

Pure array functions used by tasks.image.segment, on the darkest of the three channels (so yellow
crayon counts as ink).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np

# local_mean blurs wider than this many pixels on a grid coarsened by sigma // COARSE_SIGMA (same result
# to a fraction of a level: the mean is smooth at that scale; 12x faster at the paper's 50 px).
COARSE_SIGMA = 6.0
# Ink closer than this to a stroke's strongest pixel, in units of that contrast, is the stroke's soft edge.
HALF_COVERAGE = 0.5
# Connected ink smaller than this share of the working image's area is paper grain or JPEG noise.
SPECK_FRAC = 2e-5
# Straight ink with this share of the image's shorter side on one line is a ruled or squared paper line ...
RULED_FRAC = 0.5
# ... within this many degrees of the image's axes (a photo is rarely turned more), in families of this many.
RULED_TILT = 12.0
RULED_FAMILY = 3
# ... with ink along at least this share of its length across the sheet.
RULED_COVER = 0.7
# A line where a family's spacing predicts one is ruled when ink lies along this share of it.
LATTICE_COVER = 0.35
# Hough lines this close (pixels) are one ruling; rulings closer than this (pixels) are no lattice.
LATTICE_MERGE, LATTICE_MIN_STEP = 6.0, 10.0


def local_mean(img: np.ndarray, known: np.ndarray, sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Interpolate an (H, W) or (H, W, C) image from its (H, W) bool `known` pixels: a Gaussian-weighted
    mean `sigma` pixels wide; returns the float32 mean (shape of `img`) and the (H, W) weight there."""
    import cv2
    import numpy as np

    w = known.astype(np.float32)
    wimg = img.astype(np.float32) * (w[:, :, None] if img.ndim == 3 else w)
    f = int(sigma // COARSE_SIGMA)
    if f >= 2:  # a wide mean is as well taken on a coarse grid: blur there, interpolate back
        h, w_ = known.shape
        size = (max(w_ // f, 1), max(h // f, 1))
        small_w, small_img = (cv2.resize(a, size, interpolation=cv2.INTER_AREA) for a in (w, wimg))
        wsum = cv2.resize(cv2.GaussianBlur(small_w, (0, 0), sigma / f), (w_, h), interpolation=cv2.INTER_LINEAR)
        acc = cv2.resize(cv2.GaussianBlur(small_img, (0, 0), sigma / f), (w_, h),
                         interpolation=cv2.INTER_LINEAR).reshape(img.shape)
    else:
        wsum = cv2.GaussianBlur(w, (0, 0), sigma)
        acc = cv2.GaussianBlur(wimg, (0, 0), sigma).reshape(img.shape)
    den = np.maximum(wsum, 1e-6)
    return acc / (den[:, :, None] if img.ndim == 3 else den), wsum


def snap_edge(dark: np.ndarray, mask: np.ndarray, reach: int = 2) -> np.ndarray:
    """Move the edge of (H, W) bool `mask` to where the ink covers half a pixel; (H, W) bool.

    Within `reach` pixels of the edge, a pixel is kept when it is at least half way from the paper
    just outside (a local mean of the darkest channel `dark` over clearly-outside pixels) to the ink
    just inside (the darkest pixel within two pixels): the outer edge of the outline stroke, or of
    an unoutlined fill, as a person would trace it. Works under lighting gradients and shadows,
    because both levels are measured a few pixels away.
    """
    import cv2
    import numpy as np

    m8 = mask.astype(np.uint8)
    k = np.ones((3, 3), np.uint8)
    grown = cv2.dilate(m8, k, iterations=reach) > 0
    core = cv2.erode(m8, k, iterations=reach) > 0
    outside = ~cv2.dilate(m8, k, iterations=reach + 1).astype(bool)
    d = dark.astype(np.float32)
    paper, wsum = local_mean(d, outside, 2.0 + reach)
    inkl = cv2.erode(np.where(mask, d, 255.0).astype(np.float32), np.ones((5, 5), np.uint8))
    half = (paper - d) >= HALF_COVERAGE * (paper - inkl)
    # Where no outside paper is near (deep inside, or a crowded edge) the mask stays as it is.
    known = wsum > 0.02
    return core | (grown & np.where(known, half & (paper - inkl > 4), mask))


def drop_specks(ink: np.ndarray, min_area: int) -> np.ndarray:
    """Remove 8-connected components of (H, W) bool `ink` smaller than `min_area` pixels."""
    import cv2
    import numpy as np

    n, lab, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[1:] = stats[1:, cv2.CC_STAT_AREA] >= min_area
    return keep[lab]


def ruled_lines(ink: np.ndarray, sheet: np.ndarray | None = None, fill: bool = False) -> np.ndarray:
    """Find the straight lines of (H, W) bool `ink` that run across most of the sheet (ruled or squared
    paper, a margin); returns their (H, W) bool footprint, less where drawn ink crosses them.

    A homography keeps lines straight, so a full-image Hough transform finds them even on a photo
    taken at a slant; a character's straight stroke is rarely that long, and never one of a family
    of parallels. Coverage is measured on the (H, W) bool `sheet` (None: the whole photo). With
    `fill`, a family's missing members (lines faded in a shadow, cut by the drawing) are added where
    the ruling's spacing predicts them and some ink lies along them (`lattice`; on bold drawings it
    removed more of the drawing than of the ruling, so only the faint path asks for it).
    """
    import cv2
    import numpy as np

    h, w = ink.shape
    votes = int(RULED_FRAC * min(h, w))
    lines = cv2.HoughLines(ink.astype(np.uint8), 1, np.pi / 720, votes)
    out = np.zeros((h, w), np.uint8)
    if lines is None:
        return out > 0
    rho, theta = lines[:, 0, 0], lines[:, 0, 1]
    tilt = np.degrees(np.minimum(theta % (np.pi / 2), np.pi / 2 - theta % (np.pi / 2)))
    ok = tilt <= RULED_TILT
    deg = np.degrees(theta)
    near = cv2.dilate(ink.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    on = np.ones((h, w), bool) if sheet is None else sheet
    kept = []
    for i in np.flatnonzero(ok):
        # A sheet's lines come in families of parallels; a character's long straight stroke stands alone.
        if (ok & (np.abs((deg - deg[i] + 90.0) % 180.0 - 90.0) <= 2.0)).sum() < RULED_FAMILY:
            continue
        cover = line_cover(near, on, rho[i], theta[i], votes)
        # Lines through a dense drawing collect votes too; a sheet's line has ink along most of its length.
        if cover is not None and cover >= RULED_COVER:
            kept.append((float(rho[i]), float(theta[i])))
    for r, t in kept + (lattice(kept, near, on, votes) if fill else []):
        c, s_ = np.cos(t), np.sin(t)
        far = max(h, w) * 2
        a = (int(round(c * r - far * s_)), int(round(s_ * r + far * c)))
        b = (int(round(c * r + far * s_)), int(round(s_ * r - far * c)))
        cv2.line(out, a, b, 1, 3)
    line = (out > 0) & ink
    # Where a drawn stroke or fill crosses the line, the ink on either side keeps the crossing.
    rest = cv2.dilate((ink & ~line).astype(np.uint8), np.ones((3, 3), np.uint8), iterations=2) > 0
    return line & ~rest


def line_cover(near: np.ndarray, on: np.ndarray, rho: float, theta: float, least: int) -> float | None:
    """Share of the line (rho, theta)'s pixels on the (H, W) bool `on` region that the (H, W) bool
    `near` ink covers; None when fewer than `least` of its pixels lie on the region."""
    import numpy as np

    h, w = near.shape
    c, s_ = np.cos(theta), np.sin(theta)
    t = np.arange(-2 * max(h, w), 2 * max(h, w), 1.0)
    xs, ys = np.rint(c * rho - t * s_).astype(int), np.rint(s_ * rho + t * c).astype(int)
    inside = (xs >= 0) & (xs < w) & (ys >= 0) & (ys < h)
    xs, ys = xs[inside], ys[inside]
    sel = on[ys, xs]
    if sel.sum() < least:
        return None
    return float(near[ys[sel], xs[sel]].mean())


def lattice(kept: list[tuple[float, float]], near: np.ndarray, on: np.ndarray, least: int
            ) -> list[tuple[float, float]]:
    """The missing members of each family of ruled lines in `kept` [(rho, theta)]: lines interpolated
    (or extrapolated by one spacing at a time) where the family's median spacing predicts one and
    the ink covers at least LATTICE_COVER of it."""
    import numpy as np

    found: list[tuple[float, float]] = []
    rest = sorted(kept, key=lambda rt: rt[1])
    while rest:
        t0 = rest[0][1]
        fam = [rt for rt in rest if abs((np.degrees(rt[1] - t0) + 90.0) % 180.0 - 90.0) <= 2.0]
        rest = [rt for rt in rest if rt not in fam]
        # One line per ruling: Hough votes several (rho, theta) per drawn line.
        fam.sort()
        groups: list[list[tuple[float, float]]] = []
        for r, t in fam:  # both edges of a thick ruling: one line, their mean
            if groups and r - groups[-1][-1][0] < LATTICE_MERGE:
                groups[-1].append((r, t))
            else:
                groups.append([(r, t)])
        lines = [(float(np.mean([r for r, _ in g])), float(np.mean([t for _, t in g]))) for g in groups]
        if len(lines) < 2:
            continue
        gaps = np.diff([r for r, _ in lines])
        step = float(np.median(gaps))
        if step < LATTICE_MIN_STEP:
            continue
        for (r0, t0_), (r1, t1), g in zip(lines, lines[1:], gaps):
            n = int(round(g / step))
            if n >= 2 and abs(g / n - step) < 0.25 * step:
                for k in range(1, n):
                    r, t = r0 + (r1 - r0) * k / n, t0_ + (t1 - t0_) * k / n
                    if (line_cover(near, on, r, t, least) or 0.0) >= LATTICE_COVER:
                        found.append((r, t))
        for (r, t), sign in ((lines[0], -1), (lines[-1], 1)):
            for k in range(1, 200):  # out to where the lines leave the sheet
                cover = line_cover(near, on, r + sign * k * step, t, least)
                if cover is None:
                    break
                if cover >= LATTICE_COVER:
                    found.append((r + sign * k * step, t))
    return found


def bridge_gaps(ink: np.ndarray, reach: float) -> np.ndarray:
    """Draw the pen-lift gaps of (H, W) bool `ink` shut; returns the (H, W) bool bridges.

    From each stroke end, a bridge goes to the nearest ink within `reach` pixels that lies ahead of
    the stroke (within 70 degrees of its direction) and is not the same stroke close by (further than
    three reaches along the skeleton), so single strokes (antennae, stick limbs) stay open and only
    gaps where the pen lifted are closed.
    """
    import cv2
    import numpy as np
    from scipy import ndimage as ndi
    from scipy.sparse.csgraph import dijkstra
    from scipy.spatial import cKDTree
    from skimage.morphology import skeletonize

    from tasks.image.joint_estimate import skeleton_graph

    out = np.zeros(ink.shape, np.uint8)
    skel = skeletonize(ink)
    if reach < 2 or skel.sum() < 3:
        return out > 0
    sk = skeleton_graph(skel, ndi.distance_transform_edt(ink))
    ends = sk.ends()
    if len(ends) == 0 or len(ends) > 4000:
        return out > 0
    along = dijkstra(sk.graph, indices=ends, limit=3 * reach)
    xy = sk.xy
    tree = cKDTree(xy)
    for k, e in enumerate(ends):
        near = np.array(tree.query_ball_point(xy[e], reach), np.int64)
        far = near[~np.isfinite(along[k, near])]
        back = np.flatnonzero((along[k] >= 3) & (along[k] <= 8))
        if len(far) == 0 or len(back) == 0:
            continue
        heading = xy[e] - xy[back].mean(0)
        to = xy[far] - xy[e]
        dist = np.linalg.norm(to, axis=1)
        ok = to @ heading / np.maximum(dist * np.linalg.norm(heading), 1e-9) > np.cos(np.radians(70))
        if ok.any():
            j = far[ok][np.argmin(dist[ok])]
            thick = max(2, int(round(2 * sk.radius[e])))
            cv2.line(out, tuple(int(v) for v in xy[e]), tuple(int(v) for v in xy[j]), 1, thick)
    return out > 0
