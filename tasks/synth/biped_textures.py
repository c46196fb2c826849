"""Paint a biped part's flat colour and interior texture at 3D points, in the part's own coordinates.

Textures live in part coordinates q = frame.rot.T (p - origin) / scale (u right, v along the part,
w towards the front), so every view and pose of a character shows the same painted pattern.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

    from tasks.synth.biped_model import Prim


def shade(prims: list[Prim], pts: np.ndarray, near: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Colour (N, 3) world points, each on primitive near[i]; returns (N, 3) uint8 RGB and (N,) bool
    interior-line flags (dark hand-drawn texture lines such as mouths and doodles, never contours)."""
    import numpy as np

    rgb = np.zeros((len(pts), 3), np.float32)
    line = np.zeros(len(pts), bool)
    for j, p in enumerate(prims):
        idx = np.flatnonzero(near == j)
        if len(idx) == 0:
            continue
        o, rot, sc = p.frame
        q = ((pts[idx] - np.asarray(o, np.float32)) @ np.asarray(rot, np.float32)) / np.asarray(sc, np.float32)
        c, ln = paint(p.texture, q, np.array(p.color, np.float32))
        rgb[idx], line[idx] = c, ln
    return np.clip(np.rint(rgb), 0, 255).astype(np.uint8), line


def _seg_dist(np, uv: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from (N, 2) points to an (K, 2) polyline; returns (N,)."""
    a, b = poly[:-1], poly[1:]
    ab = b - a
    t = np.clip(((uv[:, None, :] - a) * ab).sum(2) / ((ab * ab).sum(1) + 1e-12), 0, 1)
    d = uv[:, None, :] - (a + t[:, :, None] * ab)
    return np.sqrt((d * d).sum(2)).min(1)


def paint(tex: dict[str, Any], q: np.ndarray, base: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Texture (N, 3) part coordinates: returns (N, 3) float RGB and (N,) bool interior-line flags."""
    import numpy as np

    n = len(q)
    col = np.repeat(base[None], n, 0)
    line = np.zeros(n, bool)
    kind = tex["kind"]
    u, v, w = q[:, 0], q[:, 1], q[:, 2]
    c2 = np.array(tex.get("color2", (0, 0, 0)), np.float32)
    if kind == "stripes":
        on = np.mod((v + tex["tilt"] * u) / tex["period"] + tex["phase"], 1.0) < tex["duty"]
        col[on] = c2
    elif kind == "dots":
        g = q / tex["period"] + np.array(tex["phase"], np.float32)
        on = np.sqrt(((g - np.round(g)) ** 2).sum(1)) < tex["radius"] / tex["period"]
        col[on] = c2
    elif kind == "buttons":
        ys = tex["top"] - 0.28 * np.arange(tex["n"])
        d = np.sqrt(u[:, None] ** 2 + (v[:, None] - ys[None]) ** 2).min(1)
        col[(d < tex["radius"]) & (w > 0.4)] = c2
    elif kind == "belt":
        band = np.abs(v - tex["y"]) < tex["width"]
        col[band] = c2
        if tex["buckle"]:
            bk = (np.abs(u) < tex["width"] * 1.1) & (np.abs(v - tex["y"]) < tex["width"] * 1.3) & (w > 0.5)
            col[bk] = (235, 200, 60)
    elif kind == "lines":
        front = w > 0.3
        uv = np.stack([u, v], 1)
        d = np.min([_seg_dist(np, uv, np.array(c, np.float32)) for c in tex["curves"]], 0)
        on = front & (d < tex["width"] / 2)
        col[on], line[on] = c2, True
    elif kind == "face":
        _face(np, tex, u, v, w, col, line)
    return col, line


def _face(np, tex: dict[str, Any], u, v, w, col, line) -> None:
    """Paint eyes, mouth and cheeks on the front of a head (u, v, w part coordinates), in place."""
    ink = np.array(tex["ink"], np.float32)
    front = w > 0.2
    ex, ey, er = tex["eye_x"], tex["eye_y"], tex["eye_r"]
    if tex["cheeks"]:
        cd = np.sqrt((np.abs(u) - ex - 0.08) ** 2 + (v - tex["mouth_y"] - 0.18) ** 2)
        ck = front & (cd < 0.11)
        col[ck] = 0.5 * col[ck] + 0.5 * np.array(tex["cheek"], np.float32)
    de = np.sqrt((np.abs(u) - ex) ** 2 + (v - ey) ** 2)
    if tex["sclera"]:
        col[front & (de < er * 1.7)] = (255, 255, 255)
        col[front & (de < er * 0.8)] = ink
    else:
        col[front & (de < er)] = ink
    mw = tex["mouth_w"]
    curve = tex["mouth_y"] + tex["smile"] * ((u / mw) ** 2 - 1.0) * 0.5
    mouth = front & (np.abs(u) < mw) & (np.abs(v - curve) < tex["line_w"] / 2)
    col[mouth], line[mouth] = ink, True
