"""Build a biped from its spec: the 16 joints in a pose and the smooth-blended SDF primitives of its body.

World frame: x to the viewer's right, y up, z towards the front camera; the feet stand near y = 0
and a character is about one unit tall. "right" is the character's right (the viewer's left, x < 0).
`skeleton` and `primitives` turn a spec (tasks.synth.biped_spec.sample_character), a pose name
and a camera azimuth into joints and SDF primitives.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

POSES = ("front", "arms_up", "step")


@dataclass
class Prim:
    """One SDF primitive: kind, geometry in world units, blend radius and texture.

    kinds: "ellipsoid" (c, rot, size = radii), "box" (c, rot, size = half extents, rnd = rounding),
    "cone" (round cone a -> b with radii r1, r2), "capcone" (flat-capped cone a -> b, radii r1, r2,
    rounding rnd). `frame` = (origin (3,), rot (3, 3) columns = local u, v, w axes, scale (3,)) maps
    world points to texture coordinates q = rot.T (p - origin) / scale.
    """

    kind: str
    part: int
    name: str
    blend: float
    color: tuple[int, int, int]
    texture: dict[str, Any]
    c: tuple = (0.0, 0.0, 0.0)
    rot: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    size: tuple = (1.0, 1.0, 1.0)
    a: tuple = (0.0, 0.0, 0.0)
    b: tuple = (0.0, 0.0, 0.0)
    r1: float = 0.0
    r2: float = 0.0
    rnd: float = 0.0
    frame: tuple = field(default=None)  # type: ignore[assignment]


def _deg(x: float) -> float:
    return math.radians(x)


def skeleton(s: dict[str, Any], pose: str = "front") -> dict[str, tuple[float, float, float]]:
    """Return the 16 AnimatedDrawings joints of spec `s` in `pose`, world coordinates (x, y, z)."""
    L, T, A = s["leg_len"], s["torso_len"], s["arm_len"]
    stick = s["torso_shape"] == "stick"
    # Stick bodies grow every limb from the spine itself, as children draw them.
    hw = s["leg_r"] * 0.5 if stick else max(s["torso_w"] * s["hip_w"], s["leg_r"] * 1.1)
    root = (s["asym"][0], L + s["leg_r"], 0.0)
    j: dict[str, tuple[float, float, float]] = {"root": root, "hip": (root[0], root[1] + 0.1 * T, 0.0)}
    j["torso"] = (root[0], root[1] + 0.55 * T, 0.0)
    j["neck"] = (root[0] + s["asym"][1], root[1] + T, 0.0)
    sw = s["arm_r"] * 0.5 if stick else max(s["torso_w"] * 0.9, 0.04)
    for k, (side, sx) in enumerate((("right", -1.0), ("left", 1.0))):
        sh = (root[0] + sx * sw, root[1] + T * 0.88, 0.0)
        ang, fwd, elb = s["arm_angle"][k], s["arm_forward"][k], s["elbow"][k]
        if pose == "arms_up":
            ang, elb = -_clamp(50 + 25 * s["asym"][2] * 50, 25, 75), -elb * 0.5
        j[f"{side}_shoulder"] = sh
        cross = s.get("arm_cross", [[0.0] * 3] * 2)[k] if pose == "front" else [0.0] * 3
        if cross[0]:
            # The forearm reaches across the front of the body: elbow out and forward, hand in
            # front of the torso (clear of it by more than the blend, so it stays a separate part).
            j[f"{side}_elbow"] = _limb(sh, sx, max(ang, 35.0), 30.0, 0.5 * A)
            j[f"{side}_hand"] = (root[0] + sx * sw * (1.0 - 2.0 * cross[1]), sh[1] - cross[2] * T, _front(s))
        else:
            j[f"{side}_elbow"] = _limb(sh, sx, ang, fwd, 0.5 * A)
            j[f"{side}_hand"] = _limb(j[f"{side}_elbow"], sx, ang + elb, fwd, 0.5 * A)
        hp = (root[0] + sx * hw, root[1], 0.0)
        la, kn, lift = s["leg_angle"][k], s["knee"][k], 0.0
        if pose == "step" and side == "right":
            la, kn, lift = la + 25.0, -35.0, 45.0
        j[f"{side}_hip"] = hp
        j[f"{side}_knee"] = _leg(hp, sx, la, lift, 0.5 * L)
        j[f"{side}_foot"] = _leg(j[f"{side}_knee"], sx, la + kn, lift * 0.3, 0.5 * L)
        lc = s.get("leg_cross", [0.0, 0.0]) if pose == "front" else [0.0, 0.0]
        if lc[1] and int(lc[0]) == k:
            # One leg over the other: the foot lands past the other leg, the shin well in front of it.
            z = 2.4 * s["leg_r"] + s["blend"] + 0.01
            j[f"{side}_knee"] = (hp[0] - sx * 0.3 * lc[1] * hw, hp[1] - 0.5 * L, z)
            j[f"{side}_foot"] = (hp[0] - sx * lc[1] * hw * 2.0, hp[1] - L * 0.97, z)
    return j


def _front(s: dict[str, Any]) -> float:
    """Depth (z) at which a hand passes clear in front of the torso, skirt and a hand ball."""
    reach = max(s["torso_w"], s["torso_w"] * s["torso_d"]) * (1.5 if s["skirt"] == "dress" else 1.1)
    return reach + 3.0 * max(s["arm_r"] * 1.7, 0.022) + s["blend"] + 0.01


def _clamp(x: float, lo: float, hi: float) -> float:
    return min(max(x, lo), hi)


def _limb(p, sx, down_deg, fwd_deg, length):
    """Step `length` from p outwards (side sx), `down_deg` below horizontal, tilted `fwd_deg` to the camera."""
    a, f = _deg(down_deg), _deg(fwd_deg)
    d = (sx * math.cos(a) * math.cos(f), -math.sin(a), math.cos(a) * math.sin(f) + 0.3 * math.sin(f))
    n = math.sqrt(sum(v * v for v in d))
    return tuple(p[i] + length * d[i] / n for i in range(3))


def _leg(p, sx, out_deg, fwd_deg, length):
    """Step `length` down from p, `out_deg` outwards from vertical and `fwd_deg` towards the camera."""
    a, f = _deg(out_deg), _deg(fwd_deg)
    d = (sx * math.sin(a), -math.cos(a) * math.cos(f), math.cos(a) * math.sin(f))
    return tuple(p[i] + length * d[i] for i in range(3))


def _frame_axis(np, a, b, r):
    """Texture frame of a limb-like primitive from a to b: v along it, w towards the camera."""
    v = b - a
    ln = float(np.linalg.norm(v)) or 1e-6
    v = v / ln
    w = np.array([0.0, 0.0, 1.0]) - v[2] * v
    if np.linalg.norm(w) < 1e-3:
        w = np.array([0.0, -1.0, 0.0]) - v[1] * v
    w = w / np.linalg.norm(w)
    u = np.cross(v, w)
    return ((a + b) / 2, np.stack([u, v, w], 1), np.array([r, ln / 2 + r, r]))


def primitives(s: dict[str, Any], pose: str = "front", azimuth: float = 0.0) -> list[Prim]:
    """Build the SDF primitives of spec `s` in `pose`, seen from `azimuth` degrees (90 = its left side)."""
    import numpy as np

    J = {k: np.array(v, float) for k, v in skeleton(s, pose).items()}
    cols, tex, k = s["scheme"]["colors"], s["textures"], s["blend"]
    hr, T, tw = s["head_r"], s["torso_len"], s["torso_w"]
    td = tw * s["torso_d"]
    plain: dict[str, Any] = {"kind": "plain"}
    out: list[Prim] = []
    parts: dict[str, int] = {}

    def add(kind, name, colour, texture=plain, blend=0.0, **g):
        part = parts.setdefault(name, len(parts) + 1)
        g = {key: (np.asarray(v, float) if isinstance(v, (tuple, list, np.ndarray)) else v) for key, v in g.items()}
        p = Prim(kind, part, name, float(blend), tuple(int(c) for c in colour), texture, **g)
        if kind in ("cone", "capcone"):
            p.frame = _frame_axis(np, p.a, p.b, max(p.r1, p.r2))
        else:
            p.rot = np.asarray(p.rot, float)
            p.frame = (p.c, p.rot, np.asarray(p.size, float))
        out.append(p)

    root, neck = J["root"], J["neck"]
    mid = (root + neck) / 2
    body_col = cols["dress"] if s["skirt"] == "dress" else cols["shirt"]
    shape = s["torso_shape"]
    if shape == "round":
        add("ellipsoid", "torso", body_col, tex["torso"], c=mid, size=(tw, T * 0.55, td))
    elif shape == "pear":
        rb, rt = tw, tw * 0.6
        add("cone", "torso", body_col, tex["torso"], a=root + [0, rb * 0.7, 0], b=neck - [0, rt * 0.7, 0], r1=rb, r2=rt)
    elif shape == "box":
        add("box", "torso", body_col, tex["torso"], c=mid, size=(tw, T * 0.5, td), rnd=0.4 * min(tw, td))
    elif shape == "bean":
        r = min(tw, T * 0.45)
        add("cone", "torso", body_col, tex["torso"], a=root + [0, r, 0], b=neck - [0, r * 0.8, 0], r1=r, r2=r * 0.95)
    else:
        r = max(s["arm_r"] * 1.2, 0.012)
        add("cone", "torso", body_col, tex["torso"], a=root, b=neck, r1=r, r2=r)
    # Head: on a neck, or sitting on the torso top (big-headed kid drawings rarely have necks).
    ax = np.array(s["head_aspect"]) * hr
    nl = 0.25 * hr if s["neck"] else -0.15 * hr
    hc = neck + [0, ax[1] + nl, 0]
    add("ellipsoid", "head", cols["skin"], tex["head"], blend=k * 0.5, c=hc, size=ax)
    if s["neck"]:
        add("cone", "neck", cols["skin"], blend=k, a=neck - [0, 0.05 * T, 0], b=hc, r1=max(s["arm_r"], 0.2 * hr),
            r2=max(s["arm_r"], 0.2 * hr))
    for side in ("right", "left"):
        sh, el, ha = J[f"{side}_shoulder"], J[f"{side}_elbow"], J[f"{side}_hand"]
        ar = s["arm_r"]
        acol = cols[s["arm_colour"]]
        add("cone", f"{side}_arm", acol, tex["arm"], blend=k, a=sh, b=el, r1=ar * 1.08, r2=ar)
        add("cone", f"{side}_arm", acol, tex["arm"], blend=k, a=el, b=ha, r1=ar, r2=ar * 0.9)
        hand_r = max(ar * 1.7, 0.022)
        d = (ha - el) / (np.linalg.norm(ha - el) + 1e-9)
        if s["hands"] == "ball":
            add("ellipsoid", f"{side}_hand", cols["skin"], blend=k * 0.5, c=ha + d * hand_r * 0.6, size=(hand_r,) * 3)
        elif s["hands"] == "mitten":
            add("cone", f"{side}_hand", cols["skin"], blend=k * 0.5, a=ha, b=ha + d * hand_r * 1.6, r1=hand_r * 0.9,
                r2=hand_r * 1.2)
        hp, kn, ft = J[f"{side}_hip"], J[f"{side}_knee"], J[f"{side}_foot"]
        lr = s["leg_r"]
        lcol = cols[s["leg_colour"]]
        add("cone", f"{side}_leg", lcol, tex["leg"], blend=k, a=hp, b=kn, r1=lr * 1.1, r2=lr)
        add("cone", f"{side}_leg", lcol, tex["leg"], blend=k, a=kn, b=ft, r1=lr, r2=lr * 0.95)
        fr = max(lr * 1.5, 0.025)
        if s["feet"] == "shoe":
            add("ellipsoid", f"{side}_foot", cols["shoes"], c=ft + [0, -0.2 * fr, 0.6 * fr],
                size=(fr, fr * 0.65, fr * 1.7))
        elif s["feet"] == "ball":
            add("ellipsoid", f"{side}_foot", cols["shoes"], blend=k * 0.5, c=ft, size=(fr,) * 3)
    if s["skirt"] != "none":
        top = neck - [0, 0.2 * T, 0] if s["skirt"] == "dress" else root + [0, 0.35 * T, 0]
        r1 = max(tw * 0.85, 0.04)
        hem = root - [0, s["skirt_len"] * s["leg_len"], 0]
        add("capcone", "skirt", cols["dress"], tex["skirt"], a=top, b=hem, r1=r1, r2=r1 * s["skirt_flare"],
            rnd=0.01)
    _head_extras(s, add, hc, ax, cols, tex)
    if s["tail"]:
        sx, tr = s["tail_side"], max(s["leg_r"] * 0.8, 0.015)
        p0 = root + [0, 0.15 * T, -td * 0.7]
        p1 = p0 + [sx * 0.12, 0.04, -0.1]
        p2 = p1 + [sx * 0.08, 0.14, -0.02]
        add("cone", "tail", cols["hair"], a=p0, b=p1, r1=tr, r2=tr * 0.9)
        add("cone", "tail", cols["hair"], blend=tr, a=p1, b=p2, r1=tr * 0.9, r2=tr * 0.7)
    return [_yaw(np, p, azimuth, root) for p in out] if azimuth else out


def _head_extras(s, add, hc, ax, cols, tex) -> None:
    """Add hair, ears, hat and nose around the head centred at hc with radii ax."""
    import numpy as np

    rng = np.random.default_rng(s["hair_seed"])
    hr = s["head_r"]
    hair, n = s["hair"], s["hair_n"]
    hcol = cols["hair"]
    if hair == "cap":
        add("ellipsoid", "hair", hcol, c=hc + [0, 0.12 * ax[1], -0.14 * ax[2]], size=ax * [1.07, 1.0, 1.04])
    elif hair in ("tufts", "spikes"):
        for i in range(n):
            t = math.radians(-60 + 120 * (i + 0.5) / n + rng.uniform(-8, 8))
            d = np.array([math.sin(t), math.cos(t), rng.uniform(-0.2, 0.2)])
            if hair == "tufts":
                r = hr * rng.uniform(0.18, 0.32)
                add("ellipsoid", "hair", hcol, c=hc + d * ax * 0.95, size=(r, r * 0.8, r))
            else:
                add("cone", "hair", hcol, a=hc + d * ax * 0.75, b=hc + d * ax * rng.uniform(1.35, 1.7),
                    r1=hr * 0.22, r2=hr * 0.03)
    elif hair == "buns":
        for sx in (-1, 1) if n % 2 else (0,):
            d = np.array([0.8 * sx, 0.75 if sx else 1.0, -0.1])
            d /= np.linalg.norm(d)
            add("ellipsoid", "hair", hcol, c=hc + d * ax * 1.05, size=(hr * 0.38,) * 3)
    ears = s["ears"]
    for sx in (-1.0, 1.0):
        if ears == "human":
            add("ellipsoid", "ears", cols["skin"], c=hc + [sx * ax[0] * 0.97, 0, 0],
                size=(hr * 0.14, hr * 0.24, hr * 0.16))
        elif ears == "cat":
            base = hc + np.array([sx * 0.55, 0.72, 0]) * ax
            add("cone", "ears", hcol, a=base, b=base + np.array([sx * 0.35, 0.6, 0]) * hr, r1=hr * 0.28, r2=hr * 0.04)
        elif ears == "bear":
            add("ellipsoid", "ears", hcol, c=hc + np.array([sx * 0.7, 0.75, 0]) * ax,
                size=(hr * 0.3, hr * 0.3, hr * 0.18))
        elif ears == "bunny":
            add("ellipsoid", "ears", hcol, c=hc + np.array([sx * 0.35, 1.45, 0]) * ax,
                size=(hr * 0.17, hr * 0.6, hr * 0.12))
    hat = s["hat"]
    tilt = math.radians(s["hat_tilt"])
    up = np.array([math.sin(tilt), math.cos(tilt), 0.0])
    top = hc + up * ax[1] * 0.75
    if hat == "party":
        add("capcone", "hat", cols["hat"], tex["hat"], a=top, b=top + up * hr * 1.3, r1=hr * 0.6, r2=hr * 0.06,
            rnd=0.004)
    elif hat == "top":
        add("capcone", "hat_brim", cols["hat"], a=top, b=top + up * hr * 0.08, r1=hr * 1.15, r2=hr * 1.15, rnd=0.004)
        add("capcone", "hat", cols["hat"], tex["hat"], a=top, b=top + up * hr, r1=hr * 0.68, r2=hr * 0.7, rnd=0.004)
    elif hat == "beanie":
        add("ellipsoid", "hat", cols["hat"], tex["hat"], c=hc + up * ax[1] * 0.3, size=ax * [1.06, 0.78, 1.06])
    elif hat == "cap":
        add("ellipsoid", "hat", cols["hat"], tex["hat"], c=hc + up * ax[1] * 0.35, size=ax * [1.04, 0.7, 1.04])
        add("ellipsoid", "hat_brim", cols["hat"], c=hc + np.array([0, 0.42 * ax[1], 0.9 * ax[2]]),
            size=(ax[0] * 0.8, hr * 0.06, ax[2] * 0.6))
    nose_c = [int(c * 0.85) for c in cols["skin"]]
    if s["nose"] == "ball":
        add("ellipsoid", "nose", nose_c, c=hc + np.array([0, -0.12, 0.97]) * ax, size=(hr * 0.13,) * 3)
    elif s["nose"] == "long":
        base = hc + np.array([0, -0.1, 0.85]) * ax
        add("cone", "nose", nose_c, a=base, b=base + [0, -0.05 * hr, 0.55 * hr], r1=hr * 0.13, r2=hr * 0.08)


def _yaw(np, p: Prim, deg: float, centre) -> Prim:
    """Return prim `p` turned by -`deg` about the vertical axis through `centre` (the camera orbits by deg)."""
    t = math.radians(-deg)
    R = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
    c0 = np.array([centre[0], 0.0, 0.0])

    def mv(x):
        return (np.asarray(x, float) - c0) @ R.T + c0

    o, fr, sc = p.frame
    kw = {f: getattr(p, f) for f in ("kind", "part", "name", "blend", "color", "texture", "size", "r1", "r2", "rnd")}
    q = Prim(**kw, c=mv(p.c), rot=R @ np.asarray(p.rot, float), a=mv(p.a), b=mv(p.b), frame=(mv(o), R @ fr, sc))
    return q
