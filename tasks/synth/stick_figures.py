"""Draw a child's stick figure along a biped's skeleton: single strokes for the bones, a circle or disc head.

The bones come from tasks.synth.biped_model.skeleton (spec proportions and pose); the figure is
drawn as 1-px centre lines that contour_strokes.stroke_sheet strokes with one pen (2-8 px at 512).
Mask = stroke footprint ∪ the head's disc (a circle head's inside counts as the character, as
AnimatedDrawings fills holes there). Joints follow AnimatedDrawings: neck at the head's centre,
root = hip where the legs start, torso half-way between shoulders and hips, hands and feet at the
ends of the arm and leg lines (where fingers, hand circles or feet begin).
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from tasks.synth.drawn_layers import Layer


def _bowed(np, rng, a, b, amount: float, n: int = 10) -> list:
    """Points of a hand-drawn line a -> b, bowed sideways by a random fraction `amount` of its length."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    d = b - a
    nrm = np.array([-d[1], d[0]])
    bow = rng.normal(0, amount)
    return [a + d * t + nrm * bow * math.sin(math.pi * t) for t in np.linspace(0, 1, n)]


def draw_stick(seed: int, rng, resolution: int, spec: dict | None = None, min_width: float = 0.0) -> Layer:
    """Draw the stick figure of biped `seed` about `resolution` pixels tall (plus margins), strokes at
    least `min_width` px wide."""
    import cv2
    import numpy as np

    from tasks.synth.biped_model import skeleton
    from tasks.synth.biped_spec import sample_character
    from tasks.synth.contour_strokes import sample_style, stroke_sheet
    from tasks.synth.drawn_layers import POSES, Layer

    spec = spec or sample_character(seed)
    pose = POSES[rng.integers(len(POSES))]
    J = {k: np.array([v[0], -v[1]]) for k, v in skeleton(spec, pose).items()}  # y down
    N, Pv = J["neck"], J["root"]
    T = float(np.linalg.norm(Pv - N))
    r = max(spec["head_r"], 0.3 * T) * rng.uniform(0.8, 1.15)
    neck_len = 0.0 if rng.random() < 0.7 else rng.uniform(0.05, 0.2) * T
    C = N + [0, -(r + neck_len)]
    S = N + (Pv - N) * rng.uniform(0.05, 0.3)
    meta: dict[str, Any] = {"kind": "stick", "pose": pose}
    lower = _bowed(np, rng, S, Pv, 0.02, 11)
    strokes: list[list] = [_bowed(np, rng, C + [0, r], S, 0.02, 5)[:-1] + lower]  # spine from the head's bottom
    dsh = rng.uniform(0.15, 0.35) * T if rng.random() < 0.4 else 0.0
    dhp = rng.uniform(0.1, 0.3) * T if rng.random() < 0.4 else 0.0
    meta.update(shoulder_bar=dsh > 0, hip_bar=dhp > 0)
    if dsh:
        strokes.append(_bowed(np, rng, S - [dsh, 0], S + [dsh, 0], 0.02, 4))
    if dhp:
        strokes.append(_bowed(np, rng, Pv - [dhp, 0], Pv + [dhp, 0], 0.02, 4))
    j: dict[str, np.ndarray] = {"neck": C, "root": Pv, "hip": Pv}
    spread = rng.uniform(4, 22)  # stick legs stand wider apart than the bodies' legs (an inverted V)
    for side, sx in (("right", -1.0), ("left", 1.0)):
        sh = S + [sx * dsh, 0]
        el = sh + (J[f"{side}_elbow"] - J[f"{side}_shoulder"])
        ha = el + (J[f"{side}_hand"] - J[f"{side}_elbow"])
        hp = Pv + [sx * dhp, 0]
        t = math.radians(-sx * spread)
        rot = np.array([[math.cos(t), -math.sin(t)], [math.sin(t), math.cos(t)]])
        kn = hp + rot @ (J[f"{side}_knee"] - J[f"{side}_hip"])
        ft = kn + rot @ (J[f"{side}_foot"] - J[f"{side}_knee"])
        j.update({f"{side}_shoulder": sh, f"{side}_elbow": el, f"{side}_hand": ha, f"{side}_hip": hp,
                  f"{side}_knee": kn, f"{side}_foot": ft})
        for a, b, c in ((sh, el, ha), (hp, kn, ft)):
            strokes.append(_bowed(np, rng, a, b, 0.03, 6)[:-1] + _bowed(np, rng, b, c, 0.03, 6))
    j["torso"] = lower[5]  # half-way between shoulders and hips, on the drawn spine
    height = float(max(p[1] for p in (j["left_foot"], j["right_foot"])) - (C[1] - r))
    hands = ["none", "none", "circle", "fingers", "fingers", "mitten"][rng.integers(6)]
    feet = ["none", "line", "line", "oval", "oval"][rng.integers(5)]
    blobs: list[tuple] = []  # filled shapes (centre, radii, angle)
    for side in ("right", "left"):
        ha, d = j[f"{side}_hand"], j[f"{side}_hand"] - j[f"{side}_elbow"]
        d = d / (np.linalg.norm(d) + 1e-9)
        rh = height * rng.uniform(0.02, 0.035)
        if hands == "circle":
            strokes.append([ha + d * rh + rh * np.array([math.cos(t), math.sin(t)]) for t in np.linspace(0, 6.6, 24)])
        elif hands == "mitten":
            blobs.append((ha + d * rh * 0.8, (rh, rh * 0.8), math.degrees(math.atan2(d[1], d[0]))))
        elif hands == "fingers":
            for a in np.linspace(-0.8, 0.8, int(rng.integers(3, 6))):
                df = np.array([d[0] * math.cos(a) - d[1] * math.sin(a), d[0] * math.sin(a) + d[1] * math.cos(a)])
                strokes.append([ha, ha + df * height * rng.uniform(0.03, 0.05)])
        ft = j[f"{side}_foot"]
        out = -1.0 if side == "right" else 1.0
        if feet == "line":
            strokes.append([ft, ft + [out * height * rng.uniform(0.04, 0.07), rng.normal(0, 0.005) * height]])
        elif feet == "oval":
            rf = height * rng.uniform(0.025, 0.04)
            blobs.append((ft + [out * rf * 0.7, rf * 0.3], (rf, rf * 0.55), 0.0))
    disc = rng.random() < 0.3
    a0 = rng.uniform(0, 2 * np.pi)
    circle = [C + r * (1 + rng.normal(0, 0.015)) * np.array([math.cos(t), math.sin(t)])
              for t in a0 + np.linspace(0, 2 * np.pi * rng.uniform(1.0, 1.06), 40)]
    strokes.append(circle)
    face: list[list] = []
    if not disc and rng.random() < 0.85:
        for sx in (-1, 1):
            e = C + [sx * r * 0.35, -r * 0.15]
            face.append([e + r * 0.06 * np.array([math.cos(t), math.sin(t)]) for t in np.linspace(0, 6.3, 8)])
        sm = rng.uniform(-0.1, 0.25) * r
        face.append([C + [r * 0.45 * t, r * 0.35 + sm * (1 - t * t)] for t in np.linspace(-1, 1, 10)])
    if rng.random() < 0.35:
        meta["hair"] = True
        for t in np.linspace(-0.9, 0.9, int(rng.integers(3, 8))):
            dh = np.array([math.sin(t), -math.cos(t)])
            strokes.append([C + dh * r * 0.97, C + dh * r * rng.uniform(1.25, 1.5)])
    meta.update(hands=hands, feet=feet, head="disc" if disc else "circle")
    # To pixels: scale so that the figure is `resolution` px tall, then pad.
    allp = np.concatenate([np.array(s) for s in strokes] + [np.array([b[0] for b in blobs]).reshape(-1, 2)])
    lo, hi = allp.min(0), allp.max(0)
    k = resolution / max(hi[1] - lo[1], (hi[0] - lo[0]) * 0.8, 1e-6)
    pad = int(0.08 * resolution) + 4
    w, h = (int(math.ceil(v)) + 2 * pad for v in (hi - lo) * k)

    def px(p):
        return (np.asarray(p, float) - lo) * k + pad

    lines = np.zeros((h, w), np.uint8)
    for s in strokes:
        cv2.polylines(lines, np.rint(px(s) * 16).astype(np.int32)[None], False, 255, 1, cv2.LINE_8, shift=4)
    pen = np.zeros((h, w), np.uint8)
    for s in face:
        cv2.polylines(pen, np.rint(px(s) * 16).astype(np.int32)[None], True, 255, 1, cv2.LINE_8, shift=4)
    sil = np.zeros((h, w), np.uint8)
    cv2.fillPoly(sil, np.rint(px(circle) * 16).astype(np.int32)[None], 255, cv2.LINE_8, shift=4)
    style = sample_style(rng, resolution)
    style = dataclasses.replace(style, width=max(float(rng.uniform(2.0, 8.0) * resolution / 512), min_width), gaps=0.0,
                                own_color=False, underfill=0.0, fill="flat", opacity=max(style.opacity, 0.8),
                                pressure=min(style.pressure, 0.1))
    style = dataclasses.replace(style, wobble=min(style.wobble, 0.3 * style.width))  # joints stay on the line
    albedo = np.full((h, w, 3), 255, np.uint8)
    if disc:
        albedo[sil > 0] = style.color
    for c, (ra, rb), ang in blobs:
        q, ax = tuple(int(v) for v in np.rint(px(c) * 16)), (int(max(ra * k, 1.5) * 16), int(max(rb * k, 1.5) * 16))
        cv2.ellipse(sil, q, ax, ang, 0, 360, 255, -1, cv2.LINE_8, 4)
        cv2.ellipse(albedo, q, ax, ang, 0, 360, tuple(int(v) for v in style.color), -1, cv2.LINE_8, 4)
    sheet = stroke_sheet(albedo, sil > 0, lines > 0, rng, style, pen=(pen > 0) & (lines == 0),
                         paper=np.full((h, w, 3), 255.0, np.float32), scan=False)
    joints = {n: tuple(float(v) for v in px(p)) for n, p in j.items()}
    meta.update(style=style.meta(), stroke={"thickness_px": round(style.width, 4), "color": list(style.color),
                                            "medium": style.medium})
    return Layer(np.clip(sheet.drawing / 255.0, 0, 1).astype(np.float32), sheet.mask, joints, meta)
