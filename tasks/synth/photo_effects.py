"""Photograph a sheet of paper: paper kinds and rulings, the camera's homography, light, shadows, blur, noise, JPEG.

Sheet coordinates are those of the flat paper (pixels at about the photo's scale); `camera` samples
the sheet -> photo homography (rotation and corner jitter, i.e. slight perspective). Everything
drawn on the sheet is warped with that same matrix, so the masks and joints of a drawing follow it
exactly. `paper` draws the sheet itself (in sheet coordinates, so rulings follow the perspective);
`photograph` applies the photo-space effects to the warped image. Each returns its parameters for
meta.json; sizes are scaled with the photo's long side (`k` = long side / 640).
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

# Paper RGB 0-255 by kind.
PAPERS = {"white": [(252, 252, 250), (246, 247, 245)], "cream": [(250, 243, 226), (246, 238, 218)],
          "grey": [(228, 226, 220), (218, 216, 210)], "blue": [(236, 241, 250), (232, 238, 246)]}
RULE_BLUE, RULE_GREY, MARGIN_RED = (150, 180, 225), (165, 165, 165), (225, 95, 105)


def _round(x: Any) -> Any:
    import numpy as np

    if isinstance(x, (float, np.floating)):
        return round(float(x), 4)
    if isinstance(x, dict):
        return {k: _round(v) for k, v in x.items()}
    if isinstance(x, (list, tuple, np.ndarray)):
        return [_round(v) for v in x]
    if isinstance(x, np.integer):
        return int(x)
    return x


def camera(rng, size: tuple[int, int], effects: bool) -> tuple[np.ndarray, tuple[int, int], dict]:
    """Sample the sheet -> photo homography for a (W, H) photo: rotation up to ±8°, each corner moved by up
    to 6 % of its side. Returns the (3, 3) matrix, the (W, H) sheet size that covers the view, and meta."""
    import cv2
    import numpy as np

    W, H = size
    P = np.array([[0, 0], [W, 0], [W, H], [0, H]], np.float64) - 0.5
    rot = float(rng.uniform(-8, 8)) if effects and rng.random() < 0.8 else 0.0
    amount = float(rng.uniform(0.0, 0.06)) if effects and rng.random() < 0.8 else 0.0
    t = np.radians(rot)
    R = np.array([[np.cos(t), -np.sin(t)], [np.sin(t), np.cos(t)]])
    jit = rng.uniform(-1, 1, (4, 2)) * amount * np.array([W, H])
    Q = (P - P.mean(0)) @ R.T + jit
    pad = 8.0
    Q = Q - Q.min(0) + pad
    sheet = tuple(int(np.ceil(v + pad)) for v in Q.max(0))
    M = cv2.getPerspectiveTransform(Q.astype(np.float32), P.astype(np.float32)).astype(np.float64)
    return M, sheet, _round({"rotation_deg": rot, "perspective": amount})


def paper(rng, shape: tuple[int, int], k: float, effects: bool) -> tuple[np.ndarray, dict]:
    """Draw an (H, W, 3) float32 sheet of paper 0-255 in sheet coordinates: kind, grain, ruling, margin, specks."""
    import numpy as np

    from tasks.synth.contour_strokes import paper_sheet, sample_style

    h, w = shape
    if not effects:
        return np.full((h, w, 3), 250.0, np.float32), {"paper": "white", "ruling": "plain"}
    kind = ["white", "white", "white", "cream", "grey", "blue"][rng.integers(6)]
    base = PAPERS[kind][rng.integers(2)]
    ruling = ["plain"] * 5 + ["lined"] * 3 + ["squared"] * 2
    ruling = ruling[rng.integers(len(ruling))]
    style = dataclasses.replace(sample_style(np.random.default_rng(0), 512), paper=base, ruling="plain")
    # paper_sheet scales its light and grain with its height; give it the photo's scale.
    sheet = paper_sheet(rng, style, (h, w))
    meta: dict[str, Any] = {"paper": kind, "rgb": list(base), "ruling": ruling}
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
    if ruling != "plain":
        step = float(rng.uniform(14, 30) * k) if ruling == "squared" else float(rng.uniform(20, 36) * k)
        col = np.array(RULE_BLUE if rng.random() < 0.7 else RULE_GREY, np.float32)
        a = float(rng.uniform(0.3, 0.7))
        lw = float(rng.uniform(0.8, 1.6) * max(k, 0.5))
        off = rng.uniform(0, step, 2)

        def lines(c, o):
            d = np.abs(np.mod(c - o, step) - step / 2)
            return np.clip(d - (step / 2 - lw), 0.0, 1.0)  # soft 0..1 coverage, lw pixels wide

        m = lines(yy, off[0])
        if ruling == "squared":
            m = np.maximum(m, lines(xx, off[1]))
        sheet = sheet * (1 - a * m[:, :, None]) + (sheet * col / 255.0) * (a * m[:, :, None])
        meta.update(step_px=step, color=col.tolist(), opacity=a)
        if ruling == "lined" and rng.random() < 0.5:
            x0 = float(rng.uniform(0.08, 0.2) * w)
            mm = np.clip(lw + 0.3 - np.abs(xx - x0), 0.0, 1.0)[:, :, None] * float(rng.uniform(0.5, 0.8))
            sheet = sheet * (1 - mm) + (sheet * np.array(MARGIN_RED, np.float32) / 255.0) * mm
            meta["margin_x"] = x0
    if kind == "grey" or rng.random() < 0.2:  # recycled fibres and specks
        n = int(rng.integers(40, 200) * (h * w) / 640 ** 2)
        ys, xs = rng.integers(0, h, n), rng.integers(0, w, n)
        dark = rng.uniform(0.75, 0.93, n).astype(np.float32)
        sheet[ys, xs] *= dark[:, None]
        meta["specks"] = n
    return sheet, _round(meta)


def _shadow(cv2, np, rng, W: int, H: int, k: float) -> tuple[np.ndarray, dict]:
    """A soft cast shadow of a hand (blob + arm from a border) or a phone (rectangle from a border)."""
    m = np.zeros((H, W), np.float32)
    side = int(rng.integers(4))
    what = "hand" if rng.random() < 0.6 else "phone"
    cx, cy = rng.uniform(0.15, 0.85) * W, rng.uniform(0.15, 0.85) * H
    edge = [(cx, -H * 0.3), (W * 1.3, cy), (cx, H * 1.3), (-W * 0.3, cy)][side]
    s = max(W, H)
    if what == "hand":
        r = rng.uniform(0.1, 0.2) * s
        cv2.ellipse(m, (int(cx), int(cy)), (int(r), int(r * rng.uniform(0.6, 1.0))), float(rng.uniform(0, 180)),
                    0, 360, 1.0, -1)
        cv2.line(m, (int(cx), int(cy)), (int(edge[0]), int(edge[1])), 1.0, int(r * rng.uniform(0.9, 1.3)))
    else:
        d = np.array(edge) - [cx, cy]
        d /= np.linalg.norm(d) + 1e-9
        n = np.array([-d[1], d[0]]) * rng.uniform(0.08, 0.14) * s
        far = np.array(edge) + d * s
        pts = np.array([[cx, cy] + n, [cx, cy] - n, far - n, far + n], np.int32)
        cv2.fillConvexPoly(m, pts, 1.0)
    sigma = float(rng.uniform(0.03, 0.08) * s)
    m = cv2.GaussianBlur(m, (0, 0), sigma)
    depth = float(rng.uniform(0.12, 0.35))
    return m * depth, {"shape": what, "depth": depth, "blur_px": sigma, "at": [float(cx), float(cy)]}


def photograph(rng, img: np.ndarray, k: float, effects: bool, harsh: bool = False) -> tuple[np.ndarray, dict]:
    """Light, shadow, blur, sensor noise and JPEG on an (H, W, 3) float32 0-255 photo; returns uint8 and meta.

    `harsh`: a phone photo under a lamp: a steeper light gradient and always a cast shadow."""
    import cv2
    import numpy as np

    if not effects:
        return np.clip(np.rint(img), 0, 255).astype(np.uint8), {}
    H, W = img.shape[:2]
    meta: dict[str, Any] = {}
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    u, v = (xx - W / 2) / max(W, H), (yy - H / 2) / max(W, H)
    ang = rng.uniform(0, 2 * np.pi)
    grad = float(rng.uniform(0.15, 0.35) if harsh else rng.uniform(0.0, 0.25))
    t = np.cos(ang) * u + np.sin(ang) * v
    t = (t - t.min()) / (t.max() - t.min() + 1e-9)
    vig = float(rng.uniform(0.0, 0.25))
    light = (1.0 - grad * t) * (1.0 - vig * (u * u + v * v) * 2.5)
    exposure = float(rng.uniform(0.82, 1.04))
    light = np.maximum(light / light.max(), 0.65) * exposure
    meta["lighting"] = {"gradient": grad, "angle_deg": float(np.degrees(ang)), "vignette": vig, "exposure": exposure}
    if harsh or rng.random() < 0.3:
        sh, meta["shadow"] = _shadow(cv2, np, rng, W, H, k)
        light = light * (1.0 - sh)
    tint = np.array([1.0, 1.0, 1.0]) + rng.uniform(-0.04, 0.04) * np.array([1.0, 0.1, -1.0])  # warm .. cool
    meta["tint"] = tint.tolist()
    img = img * light[:, :, None] * tint.astype(np.float32)
    r = rng.random()
    if r < 0.55:
        sigma = float((0.3 + 1.2 * rng.random() ** 2) * k)  # strong defocus is rarer
        img = cv2.GaussianBlur(img, (0, 0), sigma)
        meta["blur"] = {"kind": "defocus", "sigma_px": sigma}
    elif r < 0.75:
        n = max(int(round(rng.uniform(2.0, 5.0) * k)), 2)
        th = rng.uniform(0, np.pi)
        ker = np.zeros((2 * n + 1, 2 * n + 1), np.float32)
        for i in range(-n * 4, n * 4 + 1):
            ker[int(round(n + i / 4 * np.sin(th))), int(round(n + i / 4 * np.cos(th)))] = 1.0
        img = cv2.filter2D(img, -1, ker / ker.sum(), borderType=cv2.BORDER_REFLECT)
        meta["blur"] = {"kind": "motion", "length_px": 2 * n + 1, "angle_deg": float(np.degrees(th))}
    sig = float(rng.uniform(1.0, 5.0))
    noise = rng.normal(0, 1, (H, W, 1)).astype(np.float32) * sig + rng.normal(0, sig * 0.35, (H, W, 3)).astype(
        np.float32)
    img = img + noise * np.sqrt(np.clip(img, 1, 255) / 200.0)
    meta["noise_sigma"] = sig
    out = np.clip(np.rint(img), 0, 255).astype(np.uint8)
    q = int(rng.integers(60, 96))
    ok, buf = cv2.imencode(".jpg", cv2.cvtColor(out, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, q])
    out = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
    meta["jpeg_quality"] = q
    return out, _round(meta)


def warp(img: np.ndarray, M: np.ndarray, size: tuple[int, int], border: float) -> np.ndarray:
    """Warp an (h, w[, c]) float32 image with the (3, 3) matrix M (source -> photo) onto a (W, H) photo."""
    import cv2

    return cv2.warpPerspective(img, M, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT,
                               borderValue=(border,) * 4)


# Tables a sheet lies on: RGB ranges, low .. high (wood, a dark desk, a light desk nearly as bright as paper).
TABLES = {"wood": ((105, 65, 35), (185, 135, 95)), "dark": ((40, 40, 45), (105, 100, 100)),
          "light": ((170, 170, 165), (215, 212, 205))}


def table_edge(rng, size: tuple[int, int], k: float) -> tuple[np.ndarray, np.ndarray, dict]:
    """Show the table beyond the sheet's edge on one side or two adjacent sides of a (W, H) photo.

    Returns the (H, W) float32 table coverage 0..1 (anti-aliased, the sheet's edge a tilted line
    4-14 % in from the border), the (H, W, 3) float32 0-255 table (wood grain or a plain desk, a
    pen lying on it in 60 %, the sheet's own thin shadow along its edge) and meta."""
    import cv2
    import numpy as np

    W, H = size
    first = int(rng.integers(4))
    sides = [first] if rng.random() < 0.6 else [first, (first + 1) % 4]
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    inside = np.full((H, W), np.inf, np.float32)  # distance into the sheet, pixels
    edges = []
    for side in sides:
        span = H if side in (0, 2) else W
        depth = float(rng.uniform(0.04, 0.14) * span)
        tilt = float(np.radians(rng.uniform(-5, 5)))
        nx, ny = [(-np.sin(tilt), np.cos(tilt)), (-np.cos(tilt), -np.sin(tilt)),
                  (np.sin(tilt), -np.cos(tilt)), (np.cos(tilt), np.sin(tilt))][side]  # normal into the sheet
        ox, oy = [(W / 2, depth), (W - depth, H / 2), (W / 2, H - depth), (depth, H / 2)][side]
        inside = np.minimum(inside, (xx - ox) * nx + (yy - oy) * ny)
        edges.append({"side": ["top", "right", "bottom", "left"][side], "depth_px": depth,
                      "tilt_deg": float(np.degrees(tilt))})
    cover = np.clip(0.5 - inside, 0.0, 1.0)
    kind = list(TABLES)[int(rng.integers(len(TABLES)))]
    lo, hi = (np.array(v, np.float32) for v in TABLES[kind])
    base = lo + rng.random() * (hi - lo)
    grain = cv2.GaussianBlur(rng.normal(0, 1, (H, W)).astype(np.float32), (0, 0), 2.0 * k)
    if kind == "wood":
        ang = rng.uniform(0, np.pi)
        grain = grain * 0.5 + np.sin((np.cos(ang) * xx + np.sin(ang) * yy) / (6.0 * k)
                                     + 3.0 * cv2.GaussianBlur(grain, (0, 0), 8.0 * k))
    table = base * (1.0 + 0.06 * grain[:, :, None])
    if rng.random() < 0.6:  # a pen on the table
        pen = np.zeros((H, W), np.float32)
        ang, length = rng.uniform(0, np.pi), rng.uniform(0.2, 0.4) * max(W, H)
        cx, cy = xx[cover > 0.5], yy[cover > 0.5]
        i = int(rng.integers(len(cx)))
        d = np.array([np.cos(ang), np.sin(ang)]) * length / 2
        p0, p1 = np.array([cx[i], cy[i]]) - d, np.array([cx[i], cy[i]]) + d
        cv2.line(pen, tuple(int(v) for v in p0), tuple(int(v) for v in p1), 1.0, max(int(rng.uniform(5, 9) * k), 2))
        colour = np.array([(30, 30, 35), (25, 40, 120), (150, 25, 30)][int(rng.integers(3))], np.float32)
        table = table * (1 - pen[:, :, None]) + colour * pen[:, :, None]
    # The sheet's thickness casts a thin dark line on the table along its edge.
    rim = np.clip(1.0 + inside / float(rng.uniform(2.0, 6.0) * k), 0.0, 1.0) * (inside < 0)
    table = table * (1.0 - float(rng.uniform(0.2, 0.5)) * rim[:, :, None])
    return cover, table.astype(np.float32), _round({"table": kind, "edges": edges})
