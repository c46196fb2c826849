"""Filled closed shapes a child draws inside a character: a pen outline round crayon or marker colour.

`pen_fills(part, names, silhouette, albedo, rng)` returns (H, W) bool 1-px pen centre lines, the
albedo with the fills painted in, and whether it drew a face. Shapes: open mouths (dark red, red
or pink, sometimes a tongue or teeth), eyes with a coloured iris or a dark filled eye, noses as
filled ovals, cheeks, and on the torso pockets, patches, filled hearts/stars/circles/diamonds and
buttons. The lines are stroked with the contour's own pen but labelled *not* contour (texture,
issue 12's pen-fills fine-tune): a closed, filled shape inside the body is not by itself an occluding part.
The fills go into the albedo, so every re-stroking (which starts from albedo.png) keeps them; like
a child's colouring they vary in colour (contrasting or close to the part's), texture (flat,
crayon grain, hatching) and edge (exact, spilling 1-3 px past the pen line, or stopping short).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from tasks.synth.pen_lines import arc_points, draw_poly, mask_box, part_region

if TYPE_CHECKING:
    import numpy as np

MOUTHS = [(120, 20, 25), (150, 25, 30), (200, 35, 35), (225, 60, 60), (240, 130, 150), (60, 25, 25)]
TONGUES = [(240, 120, 140), (230, 90, 110), (250, 160, 170), (210, 60, 70)]
IRISES = [(40, 90, 200), (40, 140, 60), (110, 70, 35), (30, 30, 30), (120, 60, 170), (60, 170, 200)]
CHEEKS = [(245, 150, 160), (235, 110, 120), (250, 180, 190), (230, 80, 80)]
BRIGHT = [(220, 40, 40), (40, 90, 210), (40, 160, 70), (245, 200, 40), (240, 130, 30), (150, 60, 180),
          (240, 120, 170), (90, 200, 220), (130, 80, 40), (30, 30, 30), (250, 250, 250)]


def _jitter(rng, pts, amp: float):
    """Perturb a closed outline smoothly (a hand's uneven circle): radial noise of `amp` pixels."""
    n = len(pts)
    ph, k = rng.uniform(0, 2 * math.pi, 2), rng.uniform(-1, 1, 2) * amp
    cx, cy = sum(p[0] for p in pts) / n, sum(p[1] for p in pts) / n
    out = []
    for i, (x, y) in enumerate(pts):
        t = 2 * math.pi * i / n
        wave = k[0] * math.sin(2 * t + ph[0]) + k[1] * math.sin(3 * t + ph[1])
        d = 1.0 + wave / max(math.hypot(x - cx, y - cy), 1.0)
        out.append((cx + (x - cx) * d, cy + (y - cy) * d))
    return out


def _shape_mask(cv2, np, shape, pts) -> np.ndarray:
    """Rasterise the closed outline `pts` (sub-pixel) into an (H, W) bool mask."""
    m = np.zeros(shape, np.uint8)
    cv2.fillPoly(m, np.rint(np.asarray(pts, np.float64) * 16).astype(np.int32)[None], 255, cv2.LINE_8, shift=4)
    return m > 0


def _near(np, rng, col, amount: float):
    """Pick a colour close to `col` (darker, lighter or slightly shifted), as a child picks a near crayon."""
    c = np.asarray(col, np.float64)
    k = rng.integers(3)
    c = c * rng.uniform(0.55, 0.8) if k == 0 else c + (255 - c) * rng.uniform(0.3, 0.6) if k == 1 else \
        c + rng.uniform(-amount, amount, 3)
    return tuple(float(v) for v in np.clip(c, 0, 255))


class _Painter:
    """Paint fills into a float albedo, each clipped to its part, with a child's colouring habits."""

    def __init__(self, cv2, np, rng, albedo: np.ndarray, lines: np.ndarray):
        from tasks.synth.contour_strokes import value_noise

        self.cv2, self.np, self.rng, self.noise = cv2, np, rng, value_noise
        self.alb = albedo.astype(np.float32)
        self.lines = lines
        self.k = albedo.shape[0] / 512

    def colour(self, palette, region) -> tuple[float, float, float]:
        """Pick a colour from `palette`, or (a quarter of the time) one close to the part's own colour."""
        np = self.np
        if self.rng.random() < 0.25 and region.any():
            return _near(np, self.rng, np.median(self.alb[region], 0), 40.0)
        return tuple(float(v) for v in palette[self.rng.integers(len(palette))])

    def fill(self, pts, col, region, outline: bool = True, edge: str | None = None) -> np.ndarray:
        """Colour closed outline `pts` with `col` inside `region` (pen line if `outline`); return the (H, W) shape."""
        cv2, np, rng = self.cv2, self.np, self.rng
        h, w = region.shape
        shape = _shape_mask(cv2, np, (h, w), pts)
        if outline:
            draw_poly(cv2, np, self.lines, pts, True)
        area = shape
        edge = edge or ["exact", "exact", "spill", "short"][rng.integers(4)]
        reach = rng.uniform(1.0, 3.0) * max(self.k, 0.5)
        if edge == "spill":  # the crayon runs over the pen line, in patches
            out = cv2.distanceTransform((~shape).astype(np.uint8), cv2.DIST_L2, 3)
            amt = reach * np.clip(0.6 + 0.8 * self.noise(cv2, np, rng, (h, w), rng.uniform(6, 20) * self.k), 0, 1)
            area = shape | (out <= amt)
        elif edge == "short":  # the colouring stops before the line
            inside = cv2.distanceTransform(shape.astype(np.uint8), cv2.DIST_L2, 3)
            area = inside > reach * np.clip(0.6 + 0.8 * self.noise(cv2, np, rng, (h, w), rng.uniform(6, 20) * self.k),
                                            0, 1)
        area &= region
        if not area.any():
            return shape
        tex = rng.random()
        if tex < 0.45:  # marker: flat
            cov = np.full((h, w), rng.uniform(0.9, 1.0), np.float32)
        elif tex < 0.8:  # crayon: grainy streaks, some paper showing through
            g = cv2.GaussianBlur(rng.standard_normal((h, w)).astype(np.float32), (0, 0), 0.8)
            cov = np.clip(rng.uniform(0.6, 0.85) + 0.3 * g / (g.std() + 1e-6), 0.2, 1.0)
        else:  # hatching: parallel strokes at a random slant, gaps between them
            a, period = rng.uniform(0, math.pi), rng.uniform(2.5, 5.0) * max(self.k, 0.6)
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            s = np.sin((xx * math.cos(a) + yy * math.sin(a)) * 2 * math.pi / period)
            cov = np.clip(0.5 + 0.9 * s, rng.uniform(0.15, 0.4), 1.0).astype(np.float32)
        c = np.asarray(col, np.float32)
        m = area[:, :, None] * cov[:, :, None]
        self.alb = self.alb * (1 - m) + c * m
        return shape


def _ellipse(cx, cy, rx, ry, n=24):
    """Return `n` points of a closed ellipse."""
    return arc_points(cx, cy, rx, ry, 0, 2 * math.pi * (n - 1) / n, n)


def _mouth(p: _Painter, cx, my, mw, r, region) -> None:
    """Draw an open mouth 0.36-1.2 head half-widths across (D, O, grin or frown), maybe a tongue or teeth."""
    np, rng, u = p.np, p.rng, p.rng.uniform
    depth = mw * u(0.35, 1.0)
    kind = rng.integers(4)
    if kind == 0:  # D-shaped smile: slightly curved top, round bottom
        top = [(cx + mw * t, my + depth * 0.15 * (1 - t * t)) for t in np.linspace(-1, 1, 10)]
        bot = [(cx + mw * math.cos(a), my + depth * math.sin(a)) for a in np.linspace(0.05, math.pi - 0.05, 14)]
        pts = top + bot
    elif kind == 1:  # round "O"
        pts = _ellipse(cx, my + depth * 0.4, mw * u(0.4, 0.8), depth * 0.6)
    elif kind == 2:  # wide grin, crescent
        pts = ([(cx + mw * t, my - depth * 0.2 * (1 - t * t)) for t in np.linspace(-1, 1, 12)]
               + [(cx + mw * t, my + depth * (1 - t * t)) for t in np.linspace(1, -1, 12)])
    else:  # frown: the D upside down
        bot = [(cx + mw * t, my + depth * 0.6 - depth * 0.1 * (1 - t * t)) for t in np.linspace(1, -1, 10)]
        top = [(cx + mw * math.cos(a), my + depth * 0.6 - depth * math.sin(a))
               for a in np.linspace(math.pi - 0.05, 0.05, 14)]
        pts = bot[::-1] + top
    pts = _jitter(rng, pts, 0.06 * mw)
    mouth = p.fill(pts, p.colour(MOUTHS, region), region)
    if not mouth.any():
        return
    ys, xs = np.nonzero(mouth)
    y0, y1 = ys.min(), ys.max()
    inner = mouth & region
    if rng.random() < 0.35:  # tongue: a lighter blob in the bottom of the mouth, sometimes outlined
        ty, tw = y1 - (y1 - y0) * u(0.15, 0.3), mw * u(0.3, 0.6)
        tongue = _ellipse(cx + mw * u(-0.2, 0.2), ty, tw, (y1 - y0) * u(0.25, 0.45))
        col = TONGUES[rng.integers(len(TONGUES))]
        shape = _shape_mask(p.cv2, np, inner.shape, tongue) & inner
        p.fill(tongue, col, inner, outline=False, edge="exact")
        if rng.random() < 0.6 and shape.any():  # its top edge as a pen arc
            draw_poly(p.cv2, np, p.lines, arc_points(cx, ty, tw, (y1 - y0) * 0.35, 1.1 * math.pi, 1.9 * math.pi, 10))
    if rng.random() < 0.3:  # teeth: a white band along the top, maybe divided
        band = inner.copy()
        band[int(y0 + (y1 - y0) * u(0.2, 0.4)):] = False
        p.fill(_ellipse(cx, y0, mw * 1.2, (y1 - y0) * 0.5), (250, 250, 248), band, outline=False, edge="exact")
        if rng.random() < 0.6:
            dy = y0 + (y1 - y0) * 0.3
            draw_poly(p.cv2, np, p.lines, [(cx - mw * 0.85, dy), (cx + mw * 0.85, dy)])
            for t in np.linspace(-0.5, 0.5, int(rng.integers(2, 5))):
                draw_poly(p.cv2, np, p.lines, [(cx + mw * t, y0 + 1), (cx + mw * t, dy)])


def _eyes(p: _Painter, cx, ex, ey, er, region) -> None:
    """Draw two eyes (white with iris and pupil, an iris alone, or dark with a highlight), maybe lashes, brows."""
    np, rng, u = p.np, p.rng, p.rng.uniform
    kind = rng.integers(3)
    iris_col = IRISES[rng.integers(len(IRISES))]
    ry = er * u(0.8, 1.4)
    for s in (-1, 1):
        x = cx + s * ex
        if kind == 0:
            if rng.random() < 0.7:
                p.fill(_ellipse(x, ey, er, ry), (252, 252, 250), region, edge="exact")
            else:
                draw_poly(p.cv2, np, p.lines, _ellipse(x, ey, er, ry), True)
            ir = er * u(0.4, 0.7)
            ix = x + er * u(-0.25, 0.25)
            p.fill(_ellipse(ix, ey, ir, ir * u(0.9, 1.2), 14), iris_col, region, outline=rng.random() < 0.5)
            if rng.random() < 0.6:
                p.fill(_ellipse(ix, ey, ir * 0.45, ir * 0.45, 10), (20, 20, 20), region, outline=False, edge="exact")
        elif kind == 1:
            p.fill(_jitter(rng, _ellipse(x, ey, er * 0.8, ry * 0.8, 16), 0.1 * er), iris_col, region)
        else:
            p.fill(_ellipse(x, ey, er * 0.7, ry * 0.9, 16), (25, 25, 30), region)
            if rng.random() < 0.6:  # the highlight a child leaves white
                p.fill(_ellipse(x - er * 0.25, ey - ry * 0.3, er * 0.22, er * 0.22, 8), (252, 252, 250), region,
                       outline=False, edge="exact")
        if rng.random() < 0.2:  # lashes
            for a in np.linspace(1.2 * math.pi, 1.8 * math.pi, int(rng.integers(3, 6))):
                draw_poly(p.cv2, np, p.lines, [(x + er * math.cos(a), ey + ry * math.sin(a)),
                                           (x + 1.6 * er * math.cos(a), ey + 1.6 * ry * math.sin(a))])
        if rng.random() < 0.25:  # brows
            draw_poly(p.cv2, np, p.lines, arc_points(x, ey - ry * u(1.6, 2.4), er * u(1.1, 1.8), er * 0.5, 1.15 * math.pi,
                                           1.85 * math.pi, 8))


def _face(p: _Painter, head: np.ndarray) -> None:
    """Draw filled eyes, nose, cheeks and an open mouth on a head region (each by chance)."""
    cv2, np, rng, u = p.cv2, p.np, p.rng, p.rng.uniform
    y0, y1, x0, x1, cy, cx = mask_box(np, head)
    r = 0.5 * min(y1 - y0, x1 - x0)
    region = cv2.erode(head.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    ex, ey = r * u(0.22, 0.42), cy - r * u(-0.05, 0.3)
    er = max(r * u(0.09, 0.22), 1.5)
    if rng.random() < 0.75:
        _eyes(p, cx, ex, ey, er, region)
    else:  # plain dot eyes
        for s in (-1, 1):
            p.fill(_ellipse(cx + s * ex, ey, er * 0.45, er * 0.45, 8), (25, 25, 25), region, outline=rng.random() < 0.5)
    if rng.random() < 0.35:  # nose: a filled oval
        nr = r * u(0.06, 0.14)
        p.fill(_ellipse(cx, cy + r * u(-0.05, 0.15), nr * u(0.8, 1.3), nr), p.colour(CHEEKS + BRIGHT[:3], region),
               region, outline=rng.random() < 0.7)
    if rng.random() < 0.35:  # cheeks: pink ovals, outlined now and then
        cr, outline = r * u(0.08, 0.18), rng.random() < 0.4
        col = CHEEKS[rng.integers(len(CHEEKS))]
        for s in (-1, 1):
            p.fill(_ellipse(cx + s * (ex + r * u(0.05, 0.15)), ey + r * u(0.25, 0.4), cr * 1.2, cr), col, region,
                   outline=outline)
    if rng.random() < 0.85:
        _mouth(p, cx + r * u(-0.05, 0.05), cy + r * u(0.2, 0.45), r * u(0.18, 0.6), r, region)


def _symbol(np, kind: int, sx, sy, ss):
    """Return the outline of a star, heart, circle or diamond of radius `ss` px at (sx, sy)."""
    if kind == 0:  # star, outer and inner points
        return [(sx + ss * (1 if i % 2 == 0 else 0.45) * math.sin(i * math.pi / 5),
                 sy - ss * (1 if i % 2 == 0 else 0.45) * math.cos(i * math.pi / 5)) for i in range(10)]
    if kind == 1:  # heart
        return [(sx + ss * math.sin(t) ** 3, sy - ss * (13 * math.cos(t) - 5 * math.cos(2 * t) - 2 * math.cos(3 * t)
                 - math.cos(4 * t)) / 16) for t in np.linspace(0, 2 * math.pi, 28, endpoint=False)]
    if kind == 2:
        return _ellipse(sx, sy, ss, ss)
    return [(sx, sy - ss), (sx + ss * 0.7, sy), (sx, sy + ss), (sx - ss * 0.7, sy)]  # diamond


def _torso(p: _Painter, torso: np.ndarray) -> None:
    """Draw pockets, patches, filled symbols and buttons on a torso region (each by chance)."""
    cv2, np, rng, u = p.cv2, p.np, p.rng, p.rng.uniform
    y0, y1, x0, x1, cy, cx = mask_box(np, torso)
    h, w = y1 - y0, x1 - x0
    if min(h, w) < 12:
        return
    region = cv2.erode(torso.astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    if rng.random() < 0.35:  # pocket(s): a box, maybe a round bottom, maybe a flap line
        pw, ph = w * u(0.14, 0.32), h * u(0.12, 0.28)
        col = p.colour(BRIGHT, region)
        for px in ([cx + w * u(-0.35, 0.1)] if rng.random() < 0.7 else [cx - w * 0.3, cx + w * 0.3 - pw]):
            py = cy + h * u(-0.15, 0.2)
            box = [(px, py), (px + pw, py), (px + pw, py + ph), (px, py + ph)]
            pts = (box[:3] + [(px + pw / 2 + pw / 2 * math.cos(a), py + ph + ph * 0.3 * math.sin(a))
                              for a in np.linspace(0.1, math.pi - 0.1, 8)] + box[3:]) if rng.random() < 0.4 else box
            p.fill(_jitter(rng, pts, 0.04 * pw), col, region)
            if rng.random() < 0.4:
                draw_poly(cv2, np, p.lines, [(px, py + ph * 0.3), (px + pw, py + ph * 0.3)])
    if rng.random() < 0.25:  # a patch: a slanted quad or blob, maybe with stitches
        sx, sy, ss = cx + w * u(-0.25, 0.25), cy + h * u(-0.25, 0.25), min(w, h) * u(0.1, 0.3)
        a = rng.uniform(0, math.pi / 2)
        pts = ([(sx + ss * math.cos(a + i * math.pi / 2), sy + ss * math.sin(a + i * math.pi / 2)) for i in range(4)]
               if rng.random() < 0.6 else _jitter(rng, _ellipse(sx, sy, ss, ss * u(0.6, 1.0)), 0.2 * ss))
        p.fill(pts, p.colour(BRIGHT, region), region)
        if rng.random() < 0.4:
            for i in range(4):
                t = a + i * math.pi / 2 + math.pi / 4
                draw_poly(cv2, np, p.lines, [(sx + ss * 0.5 * math.cos(t), sy + ss * 0.5 * math.sin(t)),
                                         (sx + ss * 0.8 * math.cos(t), sy + ss * 0.8 * math.sin(t))])
    if rng.random() < 0.4:  # a filled symbol on the shirt, small to large
        ss = min(w, h) * u(0.08, 0.3)
        p.fill(_symbol(np, int(rng.integers(4)), cx + w * u(-0.15, 0.15), y0 + h * u(0.3, 0.55), ss),
               p.colour(BRIGHT, region), region)
    if rng.random() < 0.3:  # filled buttons
        rb = max(w * u(0.025, 0.07), 1.5)
        col, outline = p.colour(BRIGHT, region), rng.random() < 0.8
        bx = cx + w * u(-0.05, 0.05)
        for t in np.linspace(0.2, 0.75, int(rng.integers(2, 5))):
            p.fill(_ellipse(bx, y0 + h * t, rb, rb, 12), col, region, outline=outline)


def pen_fills(part: np.ndarray, names: dict[int, str], silhouette: np.ndarray, albedo: np.ndarray,
              rng: np.random.Generator, amount: float = 1.0) -> tuple[np.ndarray, np.ndarray, bool]:
    """Return pen centre lines (H, W) bool, the albedo with fills and whether a face was drawn (none: 1 - amount)."""
    import cv2
    import numpy as np

    lines = np.zeros(part.shape, np.uint8)
    if rng.random() >= amount:
        return lines > 0, albedo, False
    p = _Painter(cv2, np, rng, albedo, lines)
    head = part_region(np, part, names, lambda n: n == "head")
    face = bool(head.sum() > 150 and 0.5 * min(np.ptp(np.nonzero(head)[0]), np.ptp(np.nonzero(head)[1])) >= 8
                and rng.random() < 0.85)
    if face:
        _face(p, head)
    torso = part_region(np, part, names, lambda n: n == "torso")
    if torso.sum() > 300 and rng.random() < 0.8:
        _torso(p, torso)
    inner = cv2.erode(silhouette.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    alb = np.where(silhouette[:, :, None], np.clip(np.rint(p.alb), 0, 255), albedo).astype(np.uint8)
    return (lines > 0) & inner, alb, face
