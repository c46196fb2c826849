"""Find a render's contour centre lines and draw them as a child's strokes on a sheet of paper.

What to pass: `draw_contour_strokes(albedo, silhouette, edges, rng)` takes the character's albedo
(albedo.png: part colours and interior texture, white off the character), its silhouette
(silhouette.png) and the contour centre lines E (edges.png). It colours the albedo onto a fresh
random paper itself (crayon or marker fill), draws the strokes over it, then scans/photographs the
sheet. clean.png is that same sheet without the strokes. Stroke footprint = the label M_c; the
mask M = silhouette ∪ footprint. Interior texture lines in the albedo are never labelled, nor is
the optional `pen` linework (tasks.synth.pen_lines: faces, seams, belts...), which is stroked with
the contour's own pen in the same pass; a footprint pixel is contour when its nearest centre line
(after the wobble) is a contour line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

INKS = [(20, 20, 20), (35, 35, 40), (70, 70, 75), (95, 60, 35), (30, 35, 90), (25, 60, 30), (70, 25, 90)]
COLOURED = [(200, 30, 30), (30, 80, 200), (30, 140, 50), (230, 120, 20), (150, 40, 170), (220, 60, 140)]
PAPERS = [(250, 250, 248), (244, 242, 236), (252, 246, 228), (232, 232, 230), (246, 240, 224), (238, 240, 244)]


def contour_lines(depth: np.ndarray, normal: np.ndarray, part: np.ndarray, silhouette: np.ndarray,
                  depth_jump: float = 2.5, crease_deg: float = 35.0) -> np.ndarray:
    """Contour centre lines E (H, W) bool of a render: the silhouette's inner boundary plus part
    boundaries that are occlusions (depth jump > `depth_jump` px) or creases (normals across the
    boundary differ by > `crease_deg`). `depth` is in image sides, +inf off the character."""
    import numpy as np

    R = depth.shape[0]
    sil = silhouette
    pad = np.pad(sil, 1)
    inner = sil & ~(pad[:-2, 1:-1] & pad[2:, 1:-1] & pad[1:-1, :-2] & pad[1:-1, 2:])
    E = inner.copy()
    d = np.where(sil, depth, 1e6) * R
    cos_t = np.cos(np.radians(crease_deg))
    for axis in (0, 1):
        # Pairs (a, b) of neighbours along `axis`; normals compared one pixel further out on each side
        # so that a small smooth blend between parts still reads as a crease.
        sl = [slice(None)] * 2

        def take(lo, hi, sl=sl, axis=axis):
            s = list(sl)
            s[axis] = slice(lo, R + hi if hi <= 0 else hi)
            return tuple(s)

        a, b = take(1, -2), take(2, -1)
        a2, b2 = take(0, -3), take(3, 0)
        pa, pb = part[a], part[b]
        both = sil[a] & sil[b] & (pa != pb)
        jump = np.abs(d[a] - d[b]) > depth_jump
        na, nb = normal[a2], normal[b2]
        crease = (na * nb).sum(-1) < cos_t
        edge = both & (jump | crease)
        # Mark the nearer pixel of each pair: the occluder's side carries the line.
        front_a = d[a] <= d[b]
        Ea, Eb = E[a], E[b]
        Ea |= edge & front_a
        Eb |= edge & ~front_a
        E[a], E[b] = Ea, Eb
    return E


@dataclass(frozen=True)
class Style:
    """One character's drawing style (sizes in pixels at the render's resolution)."""

    width: float  # mean stroke width, pixels
    pressure: float  # relative width variation along a stroke, fraction
    pressure_cell: float  # length over which pressure changes, pixels
    wobble: float  # amplitude of the hand's low-frequency line displacement, pixels
    wobble_cell: float  # wavelength scale of the wobble, pixels
    color: tuple[int, int, int]  # stroke RGB
    own_color: bool  # strokes take a darker shade of the part they outline
    opacity: float  # mean stroke opacity, fraction
    medium: str  # "marker", "pencil" or "crayon"
    gaps: float  # fraction of the line left out where the pen lifted, fraction
    paper: tuple[int, int, int]  # paper RGB
    ruling: str  # "plain", "lined" or "squared"
    fill: str  # "flat" or "crayon" colouring of the parts
    underfill: float  # mean width of the uncoloured band inside the outline, pixels
    noise: float  # scan noise sigma, 8-bit levels
    blur: float  # scan blur sigma, pixels
    jpeg: int  # JPEG quality, 0 = none
    passes: int = 1  # times the outline is traced (2-3: a sketchy, re-traced outline), count
    sketch: float = 0.0  # how far a re-tracing strays from the first line, pixels
    sketch_pen: bool = False  # the interior pen lines are re-traced too, flag
    spill: float = 0.0  # how far the colouring runs out past the outline, at most, pixels

    def meta(self) -> dict[str, Any]:
        """Return the style as a JSON-ready dict (floats rounded for stable text); a single-pass,
        unspilt style leaves those fields out, so its meta reads as before they existed."""
        skip = (() if self.passes > 1 else ("passes", "sketch", "sketch_pen")) + (() if self.spill else ("spill",))
        return {k: (round(v, 6) if isinstance(v, float) else list(v) if isinstance(v, tuple) else v)
                for k, v in self.__dict__.items() if k not in skip}


def sample_style(rng: np.random.Generator, resolution: int, sketchy: float = 0.0, spill: float = 0.0) -> Style:
    """Sample a drawing style: stroke width about 1-12 px at 512 px (scaled with `resolution`);
    with chance `sketchy` the outline is traced 2-3 times, with chance `spill` the colouring runs
    out past it (no extra draws when both are 0)."""
    import dataclasses

    k = resolution / 512
    style = _sample_single(rng, k)
    if sketchy > 0 and rng.random() < sketchy:
        # Re-traced lines are thin (a sketchy child's pencil, garlic's double outline) and stray by
        # about 1-2.5 line widths, at most 7 px, so the passes sometimes merge and sometimes run apart.
        width = float(max(style.width * rng.uniform(0.35, 0.8), 0.8 * k))
        style = dataclasses.replace(style, width=width, passes=int(rng.integers(2, 4)),
                                    sketch=float(min(rng.uniform(1.0, 2.5) * max(width, 1.5 * k), 7.0 * k)),
                                    sketch_pen=bool(rng.random() < 0.5))
    if spill > 0 and rng.random() < spill:
        # Crayon scribbled over the line (char3's orange past its pencil outline): the outline then
        # lies inside the mask, not on its edge. No uncoloured band inside the line then.
        style = dataclasses.replace(style, spill=float(rng.uniform(2.0, 10.0) * k), underfill=0.0)
    return style


def _sample_single(rng: np.random.Generator, k: float) -> Style:
    """Sample a single-pass style at scale `k` (resolution / 512)."""
    import numpy as np

    r = rng.random()
    color = INKS[rng.integers(len(INKS))] if r < 0.75 else COLOURED[rng.integers(len(COLOURED))]
    medium = ["marker", "pencil", "crayon"][rng.integers(3)]
    width = float(max(np.exp(rng.uniform(np.log(1.0), np.log(12.0))) * k, 0.8))
    return Style(
        width=width,
        pressure=float(rng.uniform(0.05, 0.45)), pressure_cell=float(rng.uniform(20, 90) * k),
        wobble=float(rng.uniform(0.3, 3.5) * k), wobble_cell=float(rng.uniform(25, 110) * k),
        color=tuple(int(c) for c in color), own_color=bool(rng.random() < 0.12),
        opacity=float(rng.uniform(0.6, 1.0) if medium == "pencil" else rng.uniform(0.85, 1.0)), medium=medium,
        gaps=float(rng.uniform(0.0, 0.08) if rng.random() < 0.3 else 0.0),
        paper=tuple(int(c) for c in PAPERS[rng.integers(len(PAPERS))]),
        ruling=["plain", "plain", "plain", "lined", "squared"][rng.integers(5)],
        fill="crayon" if rng.random() < 0.5 else "flat",
        underfill=float(rng.uniform(0.5, 1.5) * width if rng.random() < 0.4 else 0.0),
        noise=float(rng.uniform(0.5, 5.0)),
        blur=float(rng.uniform(0.0, 0.9) * max(k, 0.5)), jpeg=int(rng.integers(55, 96)) if rng.random() < 0.4 else 0,
    )


def value_noise(cv2, np, rng, shape: tuple[int, int], cell: float) -> np.ndarray:
    """Smooth (H, W) float32 noise, unit variance, features about `cell` pixels across."""
    h, w = shape
    gh, gw = max(int(h / max(cell, 1.0)) + 2, 2), max(int(w / max(cell, 1.0)) + 2, 2)
    g = rng.standard_normal((gh, gw)).astype(np.float32)
    f = cv2.resize(g, (w, h), interpolation=cv2.INTER_CUBIC)
    return f / (f.std() + 1e-6)


def paper_sheet(rng, style: Style, shape: tuple[int, int]) -> np.ndarray:
    """Make (H, W, 3) float32 paper, 0-255: tint, uneven light, faint grain, optional ruling."""
    import cv2
    import numpy as np

    h, w = shape
    k = h / 512
    base = np.array(style.paper, np.float32) + rng.uniform(-4, 4, 3).astype(np.float32)
    yy, xx = np.mgrid[0:h, 0:w].astype(np.float32) / max(h, w)
    ang = rng.uniform(0, 2 * np.pi)
    light = 1.0 - rng.uniform(0, 0.12) * ((np.cos(ang) * xx + np.sin(ang) * yy) + 0.5)
    light -= rng.uniform(0, 0.1) * ((xx - 0.5) ** 2 + (yy - 0.5) ** 2) * 2
    light += 0.007 * value_noise(cv2, np, rng, shape, 90 * k)
    grain = rng.normal(0, rng.uniform(0.5, 2.5), shape).astype(np.float32)
    sheet = base[None, None] * light[:, :, None] + grain[:, :, None]
    if style.ruling != "plain":
        step = rng.uniform(18, 34) * k
        col = np.array([150, 180, 225] if rng.random() < 0.7 else [170, 170, 170], np.float32)
        a = rng.uniform(0.25, 0.6)
        off = rng.uniform(0, step)
        lines = (np.abs(np.mod(yy * max(h, w) - off, step) - step / 2) > step / 2 - 0.6 * max(k, 0.6))
        if style.ruling == "squared":
            lines |= np.abs(np.mod(xx * max(h, w) - off, step) - step / 2) > step / 2 - 0.6 * max(k, 0.6)
        m = lines.astype(np.float32)[:, :, None] * a
        sheet = sheet * (1 - m) + sheet * (col / 255.0) * m
    return sheet


def _fill(cv2, np, rng, style: Style, albedo: np.ndarray, silhouette: np.ndarray, sheet: np.ndarray) -> np.ndarray:
    """Colour the albedo onto the sheet like crayon (grainy, hatched) or marker (flat); float32.

    Children often stop colouring short of the outline, so a random band inside the silhouette edge
    (up to about the stroke width) may stay paper-coloured.
    """
    a = albedo.astype(np.float32) / 255.0
    h, w = albedo.shape[:2]
    if style.fill == "crayon":
        g = rng.standard_normal((h, w)).astype(np.float32)
        n = max(int(9 * h / 512) | 1, 3)
        ker = np.zeros((n, n), np.float32)
        t = rng.uniform(0, np.pi)
        for i in range(n):  # a short line kernel: grain streaks along the hatching direction
            c = (n - 1) / 2
            ker[int(round(c + (i - c) * np.sin(t))), int(round(c + (i - c) * np.cos(t)))] = 1.0
        g = cv2.filter2D(g, -1, ker / ker.sum())
        cov = np.clip(rng.uniform(0.7, 0.9) + 0.35 * g / (g.std() + 1e-6), 0.25, 1.0)
    else:
        cov = np.clip(rng.uniform(0.9, 1.0) + 0.03 * value_noise(cv2, np, rng, (h, w), 40 * h / 512), 0, 1)
    if style.underfill > 0:
        inside = cv2.distanceTransform(silhouette.astype(np.uint8), cv2.DIST_L2, 3)
        gap = style.underfill * np.maximum(1.0 + value_noise(cv2, np, rng, (h, w), 40 * h / 512), 0.0)
        cov = cov * np.clip(inside - gap, 0.0, 1.0)
    return sheet * (1.0 - cov[:, :, None] * (1.0 - a))


def _scan(cv2, np, rng, style: Style, imgs: list[np.ndarray]) -> list[np.ndarray]:
    """Apply one scan/photo to float sheets: tint, blur, noise (shared), JPEG; returns uint8 images."""
    h, w = imgs[0].shape[:2]
    tint = rng.uniform(0.96, 1.02, 3).astype(np.float32)
    noise = rng.normal(0, style.noise, (h, w, 1)).astype(np.float32) + rng.normal(0, style.noise * 0.3, (h, w, 3))
    out = []
    for im in imgs:
        im = im * tint
        if style.blur > 0.05:
            im = cv2.GaussianBlur(im, (0, 0), style.blur)
        im = np.clip(np.rint(im + noise), 0, 255).astype(np.uint8)
        if style.jpeg:
            ok, buf = cv2.imencode(".jpg", cv2.cvtColor(im, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, style.jpeg])
            im = cv2.cvtColor(cv2.imdecode(buf, cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
        out.append(im)
    return out


def _spill(cv2, np, rng, style: Style, albedo: np.ndarray, silhouette: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Let the colouring run out past the silhouette by up to style.spill px, in patches: return
    the albedo extended outwards with each part's colour and the (H, W) bool spilt band."""
    h, w = silhouette.shape
    out, lab = cv2.distanceTransformWithLabels((~silhouette).astype(np.uint8), cv2.DIST_L2, 5,
                                               labelType=cv2.DIST_LABEL_PIXEL)
    reach = style.spill * np.clip(0.5 + 0.8 * value_noise(cv2, np, rng, (h, w), rng.uniform(30, 90) * h / 512), 0.0, 1.0)
    band = ~silhouette & (out <= reach)
    src = np.flatnonzero(silhouette)
    near = src[np.clip(lab.reshape(-1) - 1, 0, len(src) - 1)]
    ext = np.where(band[:, :, None], albedo.reshape(-1, 3)[near].reshape(h, w, 3), albedo)
    return ext, band


def _retrace(cv2, np, rng, style: Style, edges: np.ndarray, lines: np.ndarray, gx, gy,
             shape_a: np.ndarray, field: tuple | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Trace `lines` style.passes - 1 more times, each straying up to style.sketch px from the first
    line and covering part of it; return the combined coverage (H, W) float and the (H, W) bool
    pixels a re-traced contour line covers (they are contour even off the first pass's footprint).
    `field`: the (distance, label) transform of `lines` when the caller already has it."""
    h, w = edges.shape
    k = h / 512
    dist, lab = field or cv2.distanceTransformWithLabels((~lines).astype(np.uint8), cv2.DIST_L2, 5,
                                                         labelType=cv2.DIST_LABEL_PIXEL)
    src = np.flatnonzero(lines)
    is_edge = edges.reshape(-1)[src]
    retraced = np.zeros((h, w), bool)
    for _ in range(style.passes - 1):
        cell = rng.uniform(15, 60) * k  # a re-tracing drifts off and back within a few centimetres
        dx = style.wobble * value_noise(cv2, np, rng, (h, w), style.wobble_cell) + style.sketch * value_noise(cv2, np, rng, (h, w), cell)
        dy = style.wobble * value_noise(cv2, np, rng, (h, w), style.wobble_cell) + style.sketch * value_noise(cv2, np, rng, (h, w), cell)
        mx, my = gx + dx, gy + dy
        dw = cv2.remap(dist, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        radius = 0.5 * style.width * (1.0 + style.pressure * value_noise(cv2, np, rng, (h, w), style.pressure_cell))
        lift = value_noise(cv2, np, rng, (h, w), 2 * style.pressure_cell)
        radius = np.where(lift > np.quantile(lift, rng.uniform(0.5, 0.95)), 0.0, np.maximum(radius, 0.4))
        sa = np.clip(radius - dw + 0.5, 0.0, 1.0)
        near = np.clip(cv2.remap(lab.astype(np.float32), mx, my, cv2.INTER_NEAREST).astype(np.int64) - 1, 0,
                       len(src) - 1)
        retraced |= (sa >= 0.5) & is_edge[near].reshape(h, w)
        shape_a = np.maximum(shape_a, sa)
    return shape_a, retraced


@dataclass
class Sheet:
    """A drawn sheet: (H, W, 3) uint8 drawing and clean (no strokes), (H, W) bool mask and contour."""

    drawing: np.ndarray
    clean: np.ndarray
    mask: np.ndarray
    contour: np.ndarray


def stroke_sheet(albedo: np.ndarray, silhouette: np.ndarray, edges: np.ndarray, rng: np.random.Generator,
                 style: Style | None = None, pen: np.ndarray | None = None, paper: np.ndarray | None = None,
                 scan: bool = True) -> Sheet:
    """Colour (H, W, 3) uint8 `albedo` onto paper and stroke the (H, W) bool centre lines `edges`, and
    the interior linework `pen` (not labelled) with the same pen. Without `pen` (or an empty one) the
    random draws, hence the sheet, are exactly those of the contour alone.

    `paper`: an (H, W, 3) float 0-255 sheet to draw on instead of a fresh random paper (then no paper
    is drawn from `rng`); `scan=False` skips the scan (tint, blur, noise, JPEG) and returns drawing and
    clean as float32 0-255. Colouring and strokes only multiply the paper, so drawing on a sheet of 255
    gives the drawing's transmission (tasks.synth.synth_photos). The defaults are the original sheet."""
    import cv2
    import numpy as np

    h, w = silhouette.shape
    style = style or sample_style(rng, h)
    sheet = paper_sheet(rng, style, (h, w)) if paper is None else np.asarray(paper, np.float32)
    spilt = np.zeros_like(silhouette)
    if style.spill > 0:
        albedo, spilt = _spill(cv2, np, rng, style, albedo, silhouette)
    clean = _fill(cv2, np, rng, style, albedo, silhouette | spilt, sheet)
    if not edges.any():
        d_img, c_img = _scan(cv2, np, rng, style, [clean, clean]) if scan else (clean, clean)
        return Sheet(d_img, c_img, silhouette | spilt, np.zeros_like(silhouette))
    lines = edges if pen is None or not pen.any() else edges | pen
    dist, lab = cv2.distanceTransformWithLabels((~lines).astype(np.uint8), cv2.DIST_L2, 5,
                                                labelType=cv2.DIST_LABEL_PIXEL)
    # Wobble: sample the distance field at displaced positions, which moves the drawn line smoothly.
    gx, gy = np.meshgrid(np.arange(w, dtype=np.float32), np.arange(h, dtype=np.float32))
    dx = style.wobble * value_noise(cv2, np, rng, (h, w), style.wobble_cell)
    dy = style.wobble * value_noise(cv2, np, rng, (h, w), style.wobble_cell)
    mx, my = gx + dx, gy + dy
    dw = cv2.remap(dist, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    # Pressure: the radius varies smoothly in space, hence along each stroke.
    radius = 0.5 * style.width * (1.0 + style.pressure * value_noise(cv2, np, rng, (h, w), style.pressure_cell))
    radius = np.maximum(radius, 0.4)
    if style.gaps > 0:
        lift = value_noise(cv2, np, rng, (h, w), 3 * style.pressure_cell)
        radius = np.where(lift > np.quantile(lift, 1 - style.gaps), 0.0, radius)
    shape_a = np.clip(radius - dw + 0.5, 0.0, 1.0)
    foot = shape_a >= 0.5
    retraced = np.zeros((h, w), bool)
    if style.passes > 1:
        again = lines if style.sketch_pen else edges
        shape_a, retraced = _retrace(cv2, np, rng, style, edges, again, gx, gy, shape_a,
                                     (dist, lab) if again is lines else None)
        foot = shape_a >= 0.5
    op = np.clip(style.opacity * (1.0 + 0.08 * value_noise(cv2, np, rng, (h, w), 50 * h / 512)), 0.3, 1.0)
    if style.medium != "marker":
        grain = rng.random((h, w)).astype(np.float32)
        op = op * np.clip(1.0 - (0.55 if style.medium == "pencil" else 0.4) * grain ** 2, 0, 1)
    alpha = (shape_a * op)[:, :, None]
    col = np.broadcast_to(np.array(style.color, np.float32), (h, w, 3))
    src = np.flatnonzero(lines)  # label l of distanceTransformWithLabels = the l-th line pixel in raster order
    near = src[np.clip(cv2.remap(lab.astype(np.float32), mx, my, cv2.INTER_NEAREST).astype(np.int64) - 1, 0,
                       len(src) - 1)]
    if style.own_color:
        # A darker shade of the part each stroke outlines (the colour at its nearest centre-line pixel).
        part_col = albedo.reshape(-1, 3)[near].astype(np.float32)
        col = np.where(part_col.max(-1, keepdims=True) > 235, col, part_col * 0.45)
    drawn = clean * (1.0 - alpha * (1.0 - col / 255.0))
    d_img, c_img = _scan(cv2, np, rng, style, [drawn, clean]) if scan else (drawn, clean)
    contour = foot if lines is edges else foot & (edges.reshape(-1)[near].reshape(h, w) | retraced)
    return Sheet(d_img, c_img, silhouette | foot | spilt, contour)


def draw_contour_strokes(albedo: np.ndarray, silhouette: np.ndarray, edges: np.ndarray, rng: np.random.Generator,
                         pen: np.ndarray | None = None, sketchy: float = 0.0, spill: float = 0.0
                         ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Draw a fresh random style (re-traced outline with chance `sketchy`, colouring past it with
    chance `spill`): (H, W, 3) albedo on white
    + (H, W) silhouette + (H, W) centre lines E (+ optional (H, W) interior pen lines, unlabelled)
    -> (H, W, 3) uint8 drawing, (H, W) bool mask M, (H, W) bool contour label M_c."""
    s = stroke_sheet(albedo, silhouette, edges, rng, sample_style(rng, silhouette.shape[0], sketchy, spill),
                     pen=pen)
    return s.drawing, s.mask, s.contour
