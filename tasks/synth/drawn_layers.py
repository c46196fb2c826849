"""Draw one procedural biped (tasks.synth.biped_model) as a character layer of a photo, in one of six kinds.

A `Layer` is what a drawing does to the paper under it: (h, w, 3) transmission T in [0, 1] (paper x T
is the drawn sheet: colouring and strokes only multiply the paper, see contour_strokes.stroke_sheet),
the (h, w) exact mask (silhouette ∪ every ink footprint of the character) and the 16 joints in layer
pixels, in AnimatedDrawings' conventions: neck at the head's centre, root = hip on the hip line, torso
half-way between the shoulders and the hips, hands at the wrists, feet at the ankles.

Kinds: filled (coloured + outline, as synth_bipeds), outline (paper inside, pen-lift gaps, single-line
antennae/whiskers/fingers), partial (some parts coloured), scribble (zig-zag crayon hatching that
overshoots the outline), pencil (faint grainy grey outline, little colour), faint (a light-blue
ballpoint, pink or light-grey pencil line, thin and half-transparent, as phone photos of children's
drawings show them).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

POSES = ("front", "front", "front", "arms_up", "step")


@dataclass
class Layer:
    """A drawn character: (h, w, 3) float32 transmission, (h, w) bool mask, joints {name: (x, y)}, meta."""

    trans: np.ndarray
    mask: np.ndarray
    joints: dict[str, tuple[float, float]]
    meta: dict[str, Any]


def ad_joints(sk: dict[str, np.ndarray], head: np.ndarray) -> dict[str, tuple[float, float]]:
    """Map 2D synth skeleton joints (pixels) to AnimatedDrawings' conventions, `head` = head centre."""
    from tasks.common.joints import JOINT_NAMES

    j = {n: (float(sk[n][0]), float(sk[n][1])) for n in JOINT_NAMES}
    root = (sk["left_hip"] + sk["right_hip"]) / 2
    sh = (sk["left_shoulder"] + sk["right_shoulder"]) / 2
    j["root"] = j["hip"] = (float(root[0]), float(root[1]))
    j["torso"] = tuple(float(v) for v in (sh + root) / 2)
    j["neck"] = (float(head[0]), float(head[1]))
    return j


def _cut_gaps(np, rng, edges: np.ndarray, n: int, length: float, width: float) -> tuple[np.ndarray, list]:
    """Lift the pen `n` times: remove centre-line pixels so that each visible gap is about `length` px."""
    ys, xs = np.nonzero(edges)
    out, where = edges.copy(), []
    if len(ys) == 0:
        return out, where
    r = length / 2 + width / 2
    for i in rng.choice(len(ys), size=min(n, len(ys)), replace=False):
        y, x = ys[i], xs[i]
        y0, y1, x0, x1 = int(max(y - r - 1, 0)), int(y + r + 2), int(max(x - r - 1, 0)), int(x + r + 2)
        yy, xx = np.mgrid[y0:min(y1, edges.shape[0]), x0:min(x1, edges.shape[1])]
        out[y0:y1, x0:x1] &= (yy - y) ** 2 + (xx - x) ** 2 > r * r
        where.append([int(x), int(y)])
    return out, where


def _attach(cv2, np, sil, part, albedo, depth, normal, most: int = 6) -> int:
    """Join pieces of the silhouette that float free of the body (a thin arm beside a narrow torso) to it
    with a short limb of their own colour, in place, so that the character is one piece; returns how many."""
    done = 0
    for _ in range(most):
        n, lab, stats, _ = cv2.connectedComponentsWithStats(sil.astype(np.uint8), connectivity=8)
        if n <= 2:
            break
        main = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        other = next(i for i in range(1, n) if i != main)
        comp = lab == other
        src = np.flatnonzero(lab == main)  # label l of distanceTransformWithLabels = l-th zero pixel
        dist, near = cv2.distanceTransformWithLabels((lab != main).astype(np.uint8), cv2.DIST_L2, 5,
                                                     labelType=cv2.DIST_LABEL_PIXEL)
        i = np.flatnonzero(comp)[int(np.argmin(dist[comp]))]
        j = src[near.reshape(-1)[i] - 1]
        (ya, xa), (yb, xb) = np.unravel_index(i, sil.shape), np.unravel_index(j, sil.shape)
        inner = cv2.distanceTransform(comp.astype(np.uint8), cv2.DIST_L2, 3)
        th = int(max(2, min(2 * inner.max(), 2 * inner[ya, xa] + 2)))
        buf = np.zeros(sil.shape, np.uint8)
        cv2.line(buf, (int(xa), int(ya)), (int(xb), int(yb)), 1, th)
        new = (buf > 0) & ~sil
        for img in (part, albedo, depth, normal):
            img[new] = img[ya, xa]
        sil |= new
        done += 1
    return done


def _march_out(sil, p, d, limit: int) -> tuple[float, float]:
    """First point from p along unit d (pixels) that is off the silhouette (or p + limit·d)."""
    h, w = sil.shape
    for t in range(limit):
        x, y = int(round(p[0] + d[0] * t)), int(round(p[1] + d[1] * t))
        if not (0 <= x < w and 0 <= y < h) or not sil[y, x]:
            return p[0] + d[0] * t, p[1] + d[1] * t
    return p[0] + d[0] * limit, p[1] + d[1] * limit


def appendages(cv2, np, rng, sil, joints, head_c, head_r: float) -> tuple[np.ndarray, list[str]]:
    """Single-stroke antennae, whiskers and fingers: 1-px centre lines starting inside the outline."""
    img = np.zeros(sil.shape, np.uint8)
    what = []

    def line(pts):
        p = np.rint(np.asarray(pts, np.float64) * 16).astype(np.int32)[None]
        cv2.polylines(img, p, False, 255, 1, cv2.LINE_8, shift=4)

    hc = np.asarray(head_c, float)
    if rng.random() < 0.45:
        what.append("antennae")
        for s in (-1, 1):
            a = math.radians(90 + s * rng.uniform(15, 40))
            d = np.array([math.cos(a), -math.sin(a)])
            p0 = np.array(_march_out(sil, hc, d, int(4 * head_r))) - 2 * d
            ln = head_r * rng.uniform(0.5, 0.9)
            bend = np.array([d[1], -d[0]]) * s * ln * rng.uniform(-0.3, 0.3)
            pts = [p0 + d * ln * t + bend * math.sin(math.pi * t) for t in np.linspace(0, 1, 8)]
            line(pts)
            if rng.random() < 0.5:
                cv2.circle(img, tuple(int(v) for v in np.rint(pts[-1])), max(int(head_r * 0.1), 2), 255, 1)
    if rng.random() < 0.3:
        what.append("whiskers")
        for s in (-1, 1):
            d0 = np.array([s, 0.15])
            p0 = np.array(_march_out(sil, hc + [0, head_r * 0.2], d0 / np.linalg.norm(d0), int(4 * head_r)))
            for dy in (-0.25, 0.0, 0.25):
                d = np.array([s, dy]) / math.hypot(1, dy)
                line([p0 - 3 * d, p0 + d * head_r * rng.uniform(0.4, 0.7)])
    if rng.random() < 0.35:
        what.append("fingers")
        for side in ("left", "right"):
            e, hnd = np.asarray(joints[f"{side}_elbow"]), np.asarray(joints[f"{side}_hand"])
            d = hnd - e
            if np.linalg.norm(d) < 1e-3:
                continue
            d = d / np.linalg.norm(d)
            tip = np.array(_march_out(sil, hnd, d, int(2 * head_r))) - 2 * d
            n = int(rng.integers(3, 6))
            for a in np.linspace(-0.7, 0.7, n):
                c, s_ = math.cos(a), math.sin(a)
                df = np.array([d[0] * c - d[1] * s_, d[0] * s_ + d[1] * c])
                line([tip, tip + df * head_r * rng.uniform(0.25, 0.45)])
    return img > 0, what


def _scribble(cv2, np, rng, albedo, part, sil, width: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """Zig-zag hatching in each part's colour, overshooting the outline here and there.

    Returns the (h, w, 3) transmission of the colouring, its (h, w) footprint (coverage >= 0.5) and meta."""
    h, w = sil.shape
    trans = np.ones((h, w, 3), np.float32)
    foot = np.zeros((h, w), bool)
    over = float(rng.uniform(2.0, 6.0) * width / 3.0)
    wild = cv2.resize(rng.standard_normal((h // 24 + 2, w // 24 + 2)).astype(np.float32), (w, h),
                      interpolation=cv2.INTER_CUBIC) > 0.6  # where the hand overshoots
    outside = (cv2.distanceTransform((~sil).astype(np.uint8), cv2.DIST_L2, 3) <= over) & ~sil & wild
    grain = np.clip(0.6 + 0.5 * rng.random((h, w)).astype(np.float32), 0, 1)
    lw = max(int(round(width)), 1)
    for pid in np.unique(part[part > 0]):
        region = part == pid
        col = albedo[region].astype(np.float32).mean(0)
        if col.min() > 235 or rng.random() < 0.1:  # white parts stay paper; children skip some parts
            continue
        ys, xs = np.nonzero(region)
        ang = rng.uniform(0, np.pi)
        du, dv = np.array([math.cos(ang), math.sin(ang)]), np.array([-math.sin(ang), math.cos(ang)])
        pts = np.stack([xs, ys], 1).astype(np.float64)
        pu, pv = pts @ du, pts @ dv
        cov = np.zeros((h, w), np.uint8)
        for _ in range(1 if rng.random() < 0.6 else 2):  # sometimes a second pass across the first
            gap = width * rng.uniform(0.8, 1.6)
            span = pu.max() - pu.min()
            zz = []
            for i, v in enumerate(np.arange(pv.min() - gap / 2, pv.max() + gap, gap)):
                u = pu.max() + over if i % 2 == 0 else pu.min() - over
                u -= (1 if i % 2 == 0 else -1) * abs(rng.normal(0, 0.06)) * span  # turns short of the edge
                zz.append(du * u + dv * (v + rng.normal(0, gap * 0.25)))
            cv2.polylines(cov, np.rint(np.array(zz) * 16).astype(np.int32)[None], False, 255, lw, cv2.LINE_AA,
                          shift=4)
            ang += rng.uniform(0.4, 1.2)
            du, dv = np.array([math.cos(ang), math.sin(ang)]), np.array([-math.sin(ang), math.cos(ang)])
            pu, pv = pts @ du, pts @ dv
        a = cov.astype(np.float32) / 255.0
        grown = cv2.dilate(region.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=int(over) + 1) > 0
        a = a * (region | (grown & outside))
        foot |= a >= 0.5
        a = a * grain * rng.uniform(0.75, 1.0)
        trans *= 1.0 - a[:, :, None] * (1.0 - col / 255.0)
    return trans, foot, {"scribble_width_px": width, "overshoot_px": over}


def draw_biped(seed: int, kind: str, rng, box: tuple[float, float], render_max: int, min_width: float = 0.0,
               spec: dict | None = None) -> Layer:
    """Draw the biped of `seed` as `kind`, sized for a photo where its silhouette may be `box` = (height,
    width) pixels at most: rendered at that size (at most `render_max`² px), outline strokes at least
    `min_width` photo px wide (except pencil); `rng` decides everything else."""
    import cv2
    import numpy as np

    from tasks.synth.biped_model import primitives, skeleton
    from tasks.synth.biped_spec import sample_character
    from tasks.synth.contour_strokes import contour_lines, sample_style, stroke_sheet
    from tasks.synth.pen_lines import pen_lines
    from tasks.synth.sdf_render import compile_prims, fit_view, render, trace

    spec = spec or sample_character(seed)
    pose = POSES[rng.integers(len(POSES))]
    prims, boxes = compile_prims(primitives(spec, pose))
    fit = fit_view(prims, boxes, 0.05)
    _, hit, _ = trace(prims, boxes, fit, 64, max_steps=48)  # the silhouette's aspect, cheaply
    m = hit.reshape(64, 64)
    fh, fw = ((np.ptp(np.nonzero(m.any(a))[0]) + 1) / 64 for a in (1, 0))
    need = min(box[0], box[1] * fh / fw) / fh  # render side at which the character needs no scaling
    resolution = int(min(render_max, max(need, 32)))
    min_width = min_width * resolution / need
    view = render(prims, resolution, fit=fit)
    R = resolution
    pad = int(0.12 * R)  # room for antennae and overshoot
    P = ((pad, pad), (pad, pad))
    sil = np.pad(view.silhouette, P)
    part = np.pad(view.part, P)
    albedo = np.pad(view.albedo, P + ((0, 0),), constant_values=255)
    interior = np.pad(view.interior, P)
    depth = np.pad(view.depth, P, constant_values=np.inf)
    normal = np.pad(view.normal, P + ((0, 0),))
    bridges = _attach(cv2, np, sil, part, albedo, depth, normal)
    edges = contour_lines(depth, normal, part, sil)
    sk_w = skeleton(spec, pose)
    names = list(sk_w)
    px = view.fit.to_pixels(np.array([sk_w[n] for n in names]), R) + pad
    sk = {n: px[i] for i, n in enumerate(names)}
    head = next(p for p in prims if p.name == "head")
    hc = view.fit.to_pixels(np.asarray(head.c, float)[None], R)[0] + pad
    head_r = float(max(head.size[0], head.size[1]) * R / view.fit.side)
    joints = ad_joints(sk, hc)
    style = sample_style(rng, R)
    if kind not in ("pencil", "faint"):  # a photo must show the outline: no hair-thin lines, pencils pressed hard
        style = dataclasses.replace(style, width=max(style.width, 1.5 * R / 512, min_width),
                                    opacity=max(style.opacity, 0.85 if style.medium == "pencil" else 0.0))
    meta: dict[str, Any] = {"pose": pose, "bridges": bridges, "render_px": R}
    lines = pen_lines(part, {int(q.part): q.name for q in prims}, sil, rng,
                      0.9 if kind in ("outline", "pencil", "partial", "faint") else 0.7) & ~edges
    base = np.full(sil.shape + (3,), 255.0, np.float32)
    if kind == "filled":
        alb = albedo
    elif kind == "partial":
        ids = np.unique(part[part > 0])
        blank = ids[rng.random(len(ids)) < rng.uniform(0.3, 0.7)]
        alb = albedo.copy()
        alb[np.isin(part, blank)] = 255
        meta["blank_parts"] = sorted({q.name for q in prims if q.part in set(blank.tolist())})
    else:
        alb = np.full_like(albedo, 255)
    if kind == "pencil":
        g = int(rng.integers(95, 160))
        style = dataclasses.replace(style, medium="pencil", color=(g, g, g + int(rng.integers(0, 8))),
                                    width=float(rng.uniform(0.8, 2.2) * R / 512 + 0.4), own_color=False,
                                    opacity=float(rng.uniform(0.5, 0.85)), gaps=0.0)
        if rng.random() < 0.35:  # a little pale colour on one or two parts
            ids = np.unique(part[part > 0])
            keep = rng.choice(ids, size=min(len(ids), int(rng.integers(1, 3))), replace=False)
            pale = albedo.astype(np.float32) * 0.5 + 127.5
            on = np.isin(part, keep)
            alb[on] = pale[on].astype(np.uint8)
            style = dataclasses.replace(style, fill="crayon")
    if kind == "faint":
        style = faint_style(rng, style, R)
        if rng.random() < 0.3:  # a pale colour on one part
            ids = np.unique(part[part > 0])
            on = part == int(rng.choice(ids))
            alb[on] = (albedo.astype(np.float32) * 0.35 + 165.0)[on].astype(np.uint8)
    if kind in ("outline", "pencil", "scribble", "partial", "faint"):
        ink = np.array(style.color, np.uint8)
        alb = alb.copy()
        alb[interior] = ink  # mouths and doodles stay drawn lines
    if kind == "outline":
        style = dataclasses.replace(style, gaps=0.0, own_color=False)
        char_h = float(np.ptp(np.nonzero(sil)[0]) + 1)
        n = int(rng.integers(0, 6))
        glen = float(rng.uniform(0.008, 0.03) * char_h)
        edges, where = _cut_gaps(np, rng, edges, n, glen, style.width)
        meta["gaps"] = {"count": len(where), "length_px": round(glen, 2)}
        if rng.random() < 0.6:
            extra, what = appendages(cv2, np, rng, sil, joints, hc, head_r)
            lines = lines | (extra & ~edges)
            meta["appendages"] = what
    scr_foot = np.zeros_like(sil)
    if kind == "scribble":
        tr, scr_foot, meta["scribble"] = _scribble(cv2, np, rng, albedo, part, sil,
                                                   float(rng.uniform(2.0, 6.0) * R / 512 + 0.5))
        base = base * tr
    sheet = stroke_sheet(alb, sil, edges, rng, style, pen=lines, paper=base, scan=False)
    trans = np.clip(sheet.drawing / 255.0, 0.0, 1.0).astype(np.float32)
    meta.update(kind=kind, style=style.meta(), stroke={"thickness_px": round(style.width, 4),
                                                      "color": list(style.color), "medium": style.medium})
    return Layer(trans, sheet.mask | scr_foot, joints, meta)


# Faint media of phone photos (light-blue ballpoint, pink or light-grey pencil): RGB ranges, low .. high.
FAINT_INKS = {
    "ballpoint": ((95, 140, 200), (165, 195, 245)),
    "pink_pencil": ((205, 120, 150), (245, 180, 205)),
    "grey_pencil": ((135, 135, 140), (185, 185, 190)),
}


def faint_style(rng, style, R: int):
    """Restyle `style` as a faint stroke: a light ballpoint or coloured pencil, thin, half-transparent."""
    import numpy as np

    medium = list(FAINT_INKS)[int(rng.integers(len(FAINT_INKS)))]
    lo, hi = (np.array(v) for v in FAINT_INKS[medium])
    colour = tuple(int(c) for c in np.rint(lo + rng.random() * (hi - lo)))
    return dataclasses.replace(style, medium="marker" if medium == "ballpoint" else "pencil", color=colour,
                               width=float(rng.uniform(0.7, 1.8) * R / 512 + 0.4), own_color=False,
                               opacity=float(rng.uniform(0.55, 0.9)), gaps=0.0)
