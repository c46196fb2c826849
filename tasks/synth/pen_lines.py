"""Interior linework a child draws with the outline's own pen: faces, hair strands, clothing lines.

`pen_lines(part, names, silhouette, rng)` returns (H, W) bool 1-px centre lines of eyes, eyebrows,
noses, mouths (with teeth), freckles, whiskers, hair strands, clothing seams, belts, buttons,
pockets, collars, navels, skirt hems and pleats, cuffs and shirt symbols, placed on the render's
parts (`part` ids, `names` id -> primitive name). contour_strokes.stroke_sheet strokes them with
the very pen of the contour (same colour, width, pressure, wobble) but labels them *not* contour:
they are texture that must survive inpainting (issue 12, paper §3.1's premise). Lines may run into
the outline (belts, hems, whiskers): they are clipped to the silhouette shrunk by one pixel, and
the stroke footprint near the outline goes to whichever centre line is nearer.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np


def part_region(np, part, names: dict[int, str], want) -> np.ndarray:
    """Mask of the pixels of `part` (label image) whose part name `want(name)` accepts."""
    ids = [i for i, n in names.items() if want(n)]
    return np.isin(part, ids) if ids else np.zeros(part.shape, bool)


def mask_box(np, m):
    """Box and centre of mask `m`: (y0, y1, x0, x1, y mean, x mean) in pixels."""
    ys, xs = np.nonzero(m)
    return float(ys.min()), float(ys.max()), float(xs.min()), float(xs.max()), float(ys.mean()), float(xs.mean())


def draw_poly(cv2, np, img, pts, closed=False) -> None:
    """Draw a 1-px polyline through sub-pixel `pts` into `img` (255)."""
    p = np.rint(np.asarray(pts, np.float64) * 16).astype(np.int32)[None]
    cv2.polylines(img, p, closed, 255, 1, cv2.LINE_8, shift=4)


def arc_points(cx, cy, rx, ry, a0, a1, n=16):
    """Return `n` points of the elliptical arc about (cx, cy), radii (rx, ry), angles a0 to a1 (radians)."""
    return [(cx + rx * math.cos(a0 + (a1 - a0) * i / (n - 1)), cy + ry * math.sin(a0 + (a1 - a0) * i / (n - 1)))
            for i in range(n)]


def _face(cv2, np, img, head, rng) -> None:
    """Eyes, eyebrows, nose, mouth (maybe teeth), freckles, whiskers, hair strands on a head region."""
    y0, y1, x0, x1, cy, cx = mask_box(np, head)
    r = 0.5 * min(y1 - y0, x1 - x0)
    if r < 6:
        return
    u = rng.uniform
    ex, ey = r * u(0.22, 0.45), cy - r * u(-0.05, 0.3)
    er = max(r * u(0.05, 0.16), 1.0)
    kind = ["dot", "dot", "circle", "arc", "line", "x"][rng.integers(6)]
    for s in (-1, 1):
        x = cx + s * ex
        if kind == "dot":
            draw_poly(cv2, np, img, arc_points(x, ey, er * 0.4, er * 0.4, 0, 2 * math.pi, 8), True)
        elif kind == "circle":
            draw_poly(cv2, np, img, arc_points(x, ey, er, er * u(0.8, 1.3), 0, 2 * math.pi), True)
            if rng.random() < 0.6:
                draw_poly(cv2, np, img, arc_points(x, ey, er * 0.3, er * 0.3, 0, 2 * math.pi, 8), True)
        elif kind == "arc":
            draw_poly(cv2, np, img, arc_points(x, ey, er * 1.3, er * 0.9, math.pi, 2 * math.pi) if rng.random() < 0.5
                  else arc_points(x, ey, er * 1.3, er * 0.9, 0, math.pi))
        elif kind == "line":
            draw_poly(cv2, np, img, [(x, ey - er * 1.2), (x, ey + er * 1.2)])
        else:
            draw_poly(cv2, np, img, [(x - er, ey - er), (x + er, ey + er)])
            draw_poly(cv2, np, img, [(x - er, ey + er), (x + er, ey - er)])
        if rng.random() < 0.35:  # eyebrows
            draw_poly(cv2, np, img, arc_points(x, ey - er * u(1.8, 3.0), er * u(1.2, 2.0), er * u(0.4, 1.0), 1.15 * math.pi,
                                     1.85 * math.pi, 8))
    if rng.random() < 0.6:  # nose
        ny, nh = cy + r * u(-0.05, 0.15), r * u(0.1, 0.25)
        k = rng.integers(4)
        if k == 0:
            draw_poly(cv2, np, img, [(cx, ny - nh), (cx, ny + nh)])
        elif k == 1:
            draw_poly(cv2, np, img, [(cx, ny - nh), (cx - nh * 0.6, ny + nh), (cx + nh * 0.3, ny + nh)])
        elif k == 2:
            draw_poly(cv2, np, img, arc_points(cx, ny, nh * 0.5, nh * 0.5, 0, 2 * math.pi, 10), True)
        else:
            draw_poly(cv2, np, img, arc_points(cx, ny, nh * 0.6, nh * 0.5, 0.1 * math.pi, 0.9 * math.pi, 8))
    my, mw = cy + r * u(0.3, 0.62), r * u(0.2, 0.6)
    smile = r * u(-0.1, 0.3)
    k = rng.integers(5)
    if k <= 1:  # a smile (or frown) arc
        draw_poly(cv2, np, img, [(cx + mw * t, my + smile * (1 - t * t)) for t in np.linspace(-1, 1, 16)])
    elif k == 2:  # straight mouth
        draw_poly(cv2, np, img, [(cx - mw, my), (cx + mw, my)])
    else:  # open mouth, maybe with teeth
        top = [(cx + mw * t, my + 0.2 * abs(smile) * (1 - t * t)) for t in np.linspace(-1, 1, 12)]
        bot = [(cx + mw * t, my + (0.3 * r * u(0.4, 1.0) + 0.2 * abs(smile)) * (1 - t * t)) for t in np.linspace(1, -1, 12)]
        draw_poly(cv2, np, img, top + bot, True)
        if k == 4:
            dep = 0.3 * r * 0.5
            for t in np.linspace(-0.6, 0.6, int(rng.integers(2, 5))):
                draw_poly(cv2, np, img, [(cx + mw * t, my + 0.1 * abs(smile)), (cx + mw * t, my + dep)])
            if rng.random() < 0.5:
                draw_poly(cv2, np, img, [(cx - mw * 0.9, my + dep * 0.6), (cx + mw * 0.9, my + dep * 0.6)])
    if rng.random() < 0.2:  # freckles
        for s in (-1, 1):
            for _ in range(int(rng.integers(2, 5))):
                fx, fy = cx + s * (ex + r * u(-0.1, 0.15)), ey + r * u(0.2, 0.4)
                draw_poly(cv2, np, img, [(fx, fy), (fx + 0.5, fy + 0.5)])
    if rng.random() < 0.2:  # whiskers, may run out to the outline
        for s in (-1, 1):
            for dy in (-0.12, 0.0, 0.12):
                draw_poly(cv2, np, img, [(cx + s * r * 0.3, my - r * 0.15), (cx + s * r * u(0.9, 1.3), my - r * (0.15 + dy * 2))])
    if rng.random() < 0.3:  # hair strands / fringe on the forehead
        for _ in range(int(rng.integers(2, 6))):
            hx = cx + r * u(-0.6, 0.6)
            draw_poly(cv2, np, img, [(hx, y0 + r * 0.1), (hx + r * u(-0.15, 0.15), y0 + r * u(0.3, 0.6))])


def _clothes(cv2, np, img, torso, rng) -> None:
    """Seams, belts, buttons, pockets, collars, navels and symbols on a torso region."""
    y0, y1, x0, x1, cy, cx = mask_box(np, torso)
    h, w = y1 - y0, x1 - x0
    if min(h, w) < 10:
        return
    u = rng.uniform
    if rng.random() < 0.3:  # belt: two lines across, running into the outline
        by, bw = y0 + h * u(0.55, 0.85), h * u(0.03, 0.08)
        for yy in (by - bw, by + bw):
            draw_poly(cv2, np, img, [(x0 - 5, yy + u(-1, 1)), (x1 + 5, yy + u(-1, 1))])
        if rng.random() < 0.5:
            draw_poly(cv2, np, img, [(cx - bw, by - bw), (cx + bw, by - bw), (cx + bw, by + bw), (cx - bw, by + bw)], True)
    if rng.random() < 0.3:  # buttons
        rb = max(w * u(0.02, 0.05), 1.0)
        for t in np.linspace(0.2, 0.7, int(rng.integers(2, 5))):
            draw_poly(cv2, np, img, arc_points(cx, y0 + h * t, rb, rb, 0, 2 * math.pi, 10), True)
    if rng.random() < 0.25:  # centre seam / zip
        draw_poly(cv2, np, img, [(cx + u(-1, 1), y0 + h * u(0.05, 0.2)), (cx + u(-1, 1), y0 + h * u(0.7, 1.0))])
    if rng.random() < 0.2:  # pocket
        px, py, pw = cx + w * u(-0.3, 0.15), cy + h * u(-0.2, 0.2), w * u(0.12, 0.25)
        draw_poly(cv2, np, img, [(px, py), (px, py + pw), (px + pw, py + pw), (px + pw, py)])
    if rng.random() < 0.2:  # collar vee
        draw_poly(cv2, np, img, [(cx - w * 0.15, y0 + 1), (cx, y0 + h * u(0.1, 0.25)), (cx + w * 0.15, y0 + 1)])
    if rng.random() < 0.2:  # navel / nipples
        draw_poly(cv2, np, img, arc_points(cx, cy + h * 0.15, 1.5, 1.5, 0, 2 * math.pi, 8), True)
        if rng.random() < 0.5:
            for s in (-1, 1):
                draw_poly(cv2, np, img, arc_points(cx + s * w * 0.2, y0 + h * 0.3, 2, 1.5, 0, math.pi, 6))
    if rng.random() < 0.25:  # a symbol on the shirt: star, heart, circle, zigzag, letter
        sx, sy, ss = cx + w * u(-0.1, 0.1), y0 + h * u(0.3, 0.5), min(w, h) * u(0.1, 0.22)
        k = rng.integers(5)
        if k == 0:
            pts = [(sx + ss * math.sin(i * 4 * math.pi / 5), sy - ss * math.cos(i * 4 * math.pi / 5)) for i in range(5)]
            draw_poly(cv2, np, img, pts, True)
        elif k == 1:
            pts = [(sx + ss * 16 * math.sin(t) ** 3 / 16, sy - ss * (13 * math.cos(t) - 5 * math.cos(2 * t)
                    - 2 * math.cos(3 * t) - math.cos(4 * t)) / 16) for t in np.linspace(0, 2 * math.pi, 24)]
            draw_poly(cv2, np, img, pts, True)
        elif k == 2:
            draw_poly(cv2, np, img, arc_points(sx, sy, ss, ss, 0, 2 * math.pi), True)
        elif k == 3:
            draw_poly(cv2, np, img, [(sx - ss + i * ss / 3, sy + (ss / 2 if i % 2 else -ss / 2)) for i in range(7)])
        else:
            draw_poly(cv2, np, img, [(sx - ss / 2, sy + ss), (sx, sy - ss), (sx + ss / 2, sy + ss)])
            draw_poly(cv2, np, img, [(sx - ss / 4, sy), (sx + ss / 4, sy)])


def _skirt(cv2, np, img, skirt, rng) -> None:
    """A hem line near the bottom and pleats of a skirt region."""
    y0, y1, x0, x1, _, cx = mask_box(np, skirt)
    h, w = y1 - y0, x1 - x0
    if min(h, w) < 10:
        return
    if rng.random() < 0.5:
        hy = y1 - h * rng.uniform(0.08, 0.25)
        draw_poly(cv2, np, img, [(x, hy + 1.5 * math.sin(x / 7)) for x in np.linspace(x0 - 5, x1 + 5, 24)])
    if rng.random() < 0.5:
        for t in np.linspace(-0.35, 0.35, int(rng.integers(2, 6))):
            draw_poly(cv2, np, img, [(cx + t * w * 0.4, y0 + h * 0.25), (cx + t * w * 1.0, y1 - 2)])


def _limbs(cv2, np, img, limb, rng) -> None:
    """Cuffs: short lines across the far end of wide enough arm and leg parts."""
    n, lab, stats, cent = cv2.connectedComponentsWithStats(limb.astype(np.uint8))
    for i in range(1, n):
        x, y, w, h, area = stats[i]
        if area < 150 or rng.random() > 0.35:
            continue
        ys, xs = np.nonzero(lab == i)
        c = np.stack([xs, ys], 1).astype(np.float64)
        mu = c.mean(0)
        ev, vec = np.linalg.eigh(np.cov((c - mu).T))
        axis, across = vec[:, 1], vec[:, 0]
        t = (c - mu) @ axis
        thick = area / max(t.max() - t.min(), 1.0)
        if thick < 8:
            continue
        at = mu + axis * (t.max() if rng.random() < 0.5 else t.min()) * rng.uniform(0.5, 0.8)
        draw_poly(cv2, np, img, [at - across * thick, at + across * thick])


def pen_lines(part: np.ndarray, names: dict[int, str], silhouette: np.ndarray, rng: np.random.Generator,
              amount: float = 1.0, face: bool = True) -> np.ndarray:
    """(H, W) bool centre lines of interior pen linework on the visible parts; none with probability
    1 - amount; no face lines without `face` (pen_fills drew a filled face there instead)."""
    import cv2
    import numpy as np

    img = np.zeros(part.shape, np.uint8)
    if rng.random() >= amount:
        return img > 0
    head = part_region(np, part, names, lambda n: n == "head")
    if head.sum() > 150 and rng.random() < 0.9 and face:
        _face(cv2, np, img, head, rng)
    torso = part_region(np, part, names, lambda n: n == "torso")
    if torso.sum() > 300:
        _clothes(cv2, np, img, torso, rng)
    skirt = part_region(np, part, names, lambda n: n == "skirt")
    if skirt.sum() > 300:
        _skirt(cv2, np, img, skirt, rng)
    limb = part_region(np, part, names, lambda n: n.endswith("_arm") or n.endswith("_leg"))
    if limb.any():
        _limbs(cv2, np, img, limb, rng)
    inner = cv2.erode(silhouette.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    return (img > 0) & inner
