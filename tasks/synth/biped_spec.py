"""Sample a random cartoon biped's spec: proportions, which parts it has, colour scheme and textures.

`sample_character(seed)` returns a JSON-ready dict of every sampled number, one independent
random stream per seed; tasks.synth.biped_model turns a spec into joints and SDF primitives.
Lengths are in world units (a character is about one unit tall), angles in degrees, colours RGB 0-255.
"""

from __future__ import annotations

import math
from typing import Any

# Kid palettes, RGB 0-255: crayon/marker saturated, pale pastel, skin and hair tones.
SATURATED = [(230, 40, 40), (250, 140, 20), (250, 215, 30), (60, 170, 60), (30, 110, 220), (140, 60, 190),
             (240, 90, 160), (20, 170, 170), (150, 90, 40), (120, 200, 60), (200, 30, 90), (60, 60, 200)]
PASTEL = [(250, 200, 200), (255, 225, 170), (255, 245, 170), (200, 240, 200), (190, 215, 250), (220, 200, 245),
          (250, 210, 235), (200, 240, 240), (235, 225, 210)]
SKIN = [(255, 224, 196), (241, 194, 160), (224, 172, 125), (198, 134, 90), (141, 85, 56), (255, 236, 220)]
HAIR = [(40, 30, 25), (90, 55, 30), (160, 110, 50), (230, 200, 110), (200, 80, 30), (30, 30, 30), (120, 120, 130)]
DARK = [(25, 25, 25), (60, 40, 30), (30, 35, 70), (70, 20, 20)]


def _u(rng, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _pick(rng, items: list) -> Any:
    return items[int(rng.integers(len(items)))]


def _colour_scheme(rng) -> dict[str, Any]:
    """Choose which colour goes where: kid palettes, pale, one colour for everything, or uncoloured."""
    mode = _pick(rng, ["saturated", "saturated", "pastel", "mixed", "mono", "uncoloured", "uncoloured"])
    pal = {"saturated": SATURATED, "pastel": PASTEL}.get(mode, SATURATED + PASTEL)
    cols = {k: list(_pick(rng, pal)) for k in ("shirt", "pants", "shoes", "hat", "accent", "accent2", "dress")}
    cols["skin"] = list(_pick(rng, SKIN if rng.random() < 0.7 else pal))
    cols["hair"] = list(_pick(rng, HAIR if rng.random() < 0.7 else pal))
    cols["ink"] = list(_pick(rng, DARK))
    if mode == "mono":
        one = list(_pick(rng, SATURATED + PASTEL))
        cols = {k: (v if k in ("ink", "accent", "accent2") else one) for k, v in cols.items()}
    if mode == "uncoloured":
        cols = {k: (v if k == "ink" else [255, 255, 255]) for k, v in cols.items()}
        if rng.random() < 0.4:  # a few coloured bits on an otherwise uncoloured drawing
            cols[_pick(rng, ["hair", "shoes", "hat", "shirt"])] = list(_pick(rng, SATURATED))
    return {"mode": mode, "colors": cols}


def _texture(rng, where: str, cols: dict) -> dict[str, Any]:
    """Sample an interior texture for one part: stripes, dots, buttons, belt, face, wobbly lines."""
    c2 = _pick(rng, [cols["accent"], cols["accent2"], cols["ink"]])
    r = rng.random()
    if where == "head":
        return {"kind": "face", "eye_x": _u(rng, 0.22, 0.45), "eye_y": _u(rng, 0.0, 0.3), "eye_r": _u(rng, 0.05, 0.14),
                "sclera": bool(rng.random() < 0.35), "mouth_y": _u(rng, -0.55, -0.25), "mouth_w": _u(rng, 0.15, 0.45),
                "smile": _u(rng, -0.1, 0.3), "cheeks": bool(rng.random() < 0.3), "line_w": _u(rng, 0.025, 0.06),
                "ink": cols["ink"], "cheek": [250, 150, 160]}
    if where == "torso":
        kinds = ["plain", "stripes", "dots", "buttons", "belt", "lines", "lines", "buttons"]
    elif where in ("arm", "leg"):
        kinds = ["plain", "plain", "plain", "stripes", "dots", "lines"]
    else:
        kinds = ["plain", "plain", "plain", "stripes", "dots"]
    kind = _pick(rng, kinds) if r < 0.85 else "plain"
    tex: dict[str, Any] = {"kind": kind, "color2": list(c2)}
    if kind == "stripes":
        tex.update(period=_u(rng, 0.25, 0.7), duty=_u(rng, 0.25, 0.6), phase=_u(rng, 0, 1), tilt=_u(rng, -0.3, 0.3))
    elif kind == "dots":
        tex.update(period=_u(rng, 0.3, 0.7), radius=_u(rng, 0.07, 0.18), phase=[_u(rng, 0, 1) for _ in range(3)])
    elif kind == "buttons":
        tex.update(n=int(rng.integers(2, 5)), radius=_u(rng, 0.06, 0.12), top=_u(rng, 0.2, 0.6))
    elif kind == "belt":
        tex.update(y=_u(rng, -0.6, -0.2), width=_u(rng, 0.06, 0.16), buckle=bool(rng.random() < 0.6))
    elif kind == "lines":
        tex.update(curves=_curves(rng), width=_u(rng, 0.02, 0.05), color2=list(cols["ink"]))
    return tex


def _curves(rng) -> list[list[list[float]]]:
    """Wobbly polylines in a part's front (u, v) square |u|, |v| <= 0.6, like hand-drawn interior lines."""
    out = []
    for _ in range(int(rng.integers(1, 4))):
        shape = _pick(rng, ["zigzag", "wave", "seam", "circle", "vee"])
        t = [i / 15 for i in range(16)]
        cx, cy, s = _u(rng, -0.2, 0.2), _u(rng, -0.25, 0.25), _u(rng, 0.2, 0.35)
        if shape == "zigzag":
            pts = [(cx - s + 2 * s * k, cy + (0.12 if i % 3 == 1 else -0.05)) for i, k in enumerate(t)]
        elif shape == "wave":
            pts = [(cx - s + 2 * s * k, cy + 0.1 * math.sin(k * 9)) for k in t]
        elif shape == "seam":
            pts = [(cx + 0.04 * math.sin(k * 7), cy - s + 2 * s * k) for k in t]
        elif shape == "circle":
            pts = [(cx + 0.6 * s * math.cos(k * 6.2832), cy + 0.6 * s * math.sin(k * 6.2832)) for k in t]
        else:
            pts = [(cx - s + 2 * s * k, cy + s * (abs(2 * k - 1) - 0.5)) for k in t]
        jit = rng.normal(0, 0.012, (16, 2))
        out.append([[min(max(x + jx, -0.6), 0.6), min(max(y + jy, -0.6), 0.6)] for (x, y), (jx, jy) in zip(pts, jit)])
    return out


def sample_character(seed: int) -> dict[str, Any]:
    """Sample every parameter of character `seed` (independent of any other seed); JSON-ready dict."""
    import numpy as np

    rng = np.random.default_rng(seed)
    scheme = _colour_scheme(rng)
    cols = scheme["colors"]
    limb = _pick(rng, ["stick", "stick", "normal", "normal", "fat"])
    lr = {"stick": (0.012, 0.024), "normal": (0.028, 0.055), "fat": (0.05, 0.085)}[limb]
    s: dict[str, Any] = {"seed": int(seed), "scheme": scheme, "limb_style": limb}
    s["head_r"] = _u(rng, 0.09, 0.26)
    s["head_aspect"] = [_u(rng, 0.85, 1.2), _u(rng, 0.85, 1.15), _u(rng, 0.8, 1.0)]
    s["torso_len"] = _u(rng, 0.2, 0.42)
    s["torso_w"] = _u(rng, 0.06, 0.22) if limb != "stick" else _u(rng, 0.03, 0.16)
    s["torso_d"] = _u(rng, 0.55, 0.9)
    s["torso_shape"] = _pick(rng, ["round", "pear", "box", "bean"] + (["stick"] if limb == "stick" else []))
    s["leg_len"] = _u(rng, 0.2, 0.5)
    s["arm_len"] = _u(rng, 0.2, 0.45)
    s["arm_r"] = _u(rng, *lr)
    s["leg_r"] = s["arm_r"] * _u(rng, 1.0, 1.4)
    s["hip_w"] = _u(rng, 0.3, 0.8)
    s["arm_angle"] = [_u(rng, -10, 70)]
    s["arm_angle"].append(s["arm_angle"][0] + _u(rng, -12, 12))
    s["arm_forward"] = [_u(rng, 0, 25) if rng.random() < 0.35 else 0.0 for _ in range(2)]
    s["elbow"] = [_u(rng, -20, 30) for _ in range(2)]
    s["leg_angle"] = [_u(rng, 2, 16) for _ in range(2)]
    s["knee"] = [_u(rng, -6, 6) for _ in range(2)]
    s["neck"] = bool(rng.random() < 0.45)
    s["blend"] = 0.0 if rng.random() < 0.3 else _u(rng, 0.005, 0.035)
    s["hands"] = _pick(rng, ["none", "ball", "ball", "mitten"])
    s["feet"] = _pick(rng, ["none", "shoe", "shoe", "ball"])
    s["skirt"] = _pick(rng, ["none", "none", "none", "skirt", "dress"])
    s["skirt_len"], s["skirt_flare"] = _u(rng, 0.35, 0.8), _u(rng, 1.3, 2.4)
    s["hair"] = _pick(rng, ["none", "cap", "tufts", "buns", "spikes", "cap"])
    s["hair_n"] = int(rng.integers(3, 9))
    s["hair_seed"] = int(rng.integers(1 << 30))
    s["ears"] = _pick(rng, ["none", "none", "human", "cat", "bear", "bunny"])
    s["tail"] = bool(rng.random() < 0.2)
    s["tail_side"] = float(rng.choice([-1.0, 1.0]))
    s["hat"] = _pick(rng, ["none", "none", "none", "party", "top", "beanie", "cap"])
    s["hat_tilt"] = _u(rng, -20, 20)
    s["nose"] = _pick(rng, ["none", "none", "ball", "long"])
    s["arm_colour"] = _pick(rng, ["shirt", "skin", "skin"])
    s["leg_colour"] = _pick(rng, ["pants", "skin", "pants"])
    s["asym"] = [_u(rng, -0.02, 0.02) for _ in range(4)]
    s["textures"] = {w: _texture(rng, w, cols) for w in ("head", "torso", "arm", "leg", "skirt", "hat")}
    return s


def sample_occlusion(spec: dict[str, Any], rng, chance: float) -> dict[str, Any]:
    """Return `spec` posed, with chance `chance`, so that limbs overlap the body in the front view.

    Children draw an arm across the body, a hand on the belly or one leg over the other; the
    limb's outline inside the silhouette is then an occlusion contour (paper §3.1: it separates
    overlapping parts), which the plain A/T poses almost never produce. Adds `arm_cross` (per arm
    [on, across, height]: the hand's fraction of the way to the far side of the torso, and its
    height below the shoulder in torso lengths) and `leg_cross` ([side, across]: which leg crosses
    over the other and how far, in hip widths); tasks.synth.biped_model.skeleton reads them."""
    out = dict(spec)
    if chance <= 0 or rng.random() >= chance:
        return out
    kind = _pick(rng, ["one_arm", "one_arm", "both_arms", "leg", "arm_leg"])
    arms = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]
    if kind in ("one_arm", "arm_leg", "both_arms"):
        sides = [0, 1] if kind == "both_arms" else [int(rng.integers(2))]
        for k in sides:
            arms[k] = [1.0, _u(rng, 0.3, 1.3), _u(rng, 0.25, 0.85)]
    out["arm_cross"] = arms
    out["leg_cross"] = [float(rng.integers(2)), _u(rng, 0.6, 2.2)] if kind in ("leg", "arm_leg") else [0.0, 0.0]
    return out
