"""Synthesise photos and scans of children's drawings on paper, with exact masks and AnimatedDrawings joints.

Each seed draws one character (tasks.synth.drawn_layers: filled, outline, partial, scribble, pencil;
tasks.synth.stick_figures: stick) as a layer that multiplies a sheet of paper, places it on the sheet
(30-80 % of the photo's height, random position, never touching the border), and photographs the
sheet (tasks.synth.photo_effects: paper kinds and rulings, rotation and perspective, light, shadows,
blur, noise, JPEG; `effects=False` gives flat clean scans). The mask and the joints go through
exactly the homography the drawing goes through. Per seed directory (<seed:06d>/):

  photo.png       RGB uint8 (H, W, 3): the photo (4:3, 3:4, 1:1 or 9:16; long side `resolution`)
  mask.png        0/255: the character's silhouette ∪ the footprint of all its ink (coverage >= 0.5);
                  paper holes between limbs and body are 0; a second character on the sheet is not in it
  joints.json     {"joints": {name: [x, y]}, "kind": kind, "size": [W, H]}: the 16 joints of
                  tasks.common.joints in photo pixels (pixel centres at integers), AnimatedDrawings'
                  conventions: neck at the head's centre, root = hip on the hip line, torso between
                  shoulders and hips, hands at the wrists, feet at the ankles, left = character's left
  char_cfg.yaml   the same joints as an AnimatedDrawings char_cfg (integer locs), for the prepare task
  meta.json       seed, kind, characters (1 or 2), paper_level (median paper brightness 0-255 in the
                  photo), effects with their parameters, the character's pose and stroke style, placement

index.json: seeds, kinds (per seed), resolution, version. Every file depends only on the seed and the params.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from spinup.task import Field, Params, TaskContext, task
from tasks.common.raster import write_png

if TYPE_CHECKING:
    import numpy as np

KINDS = ("filled", "outline", "partial", "stick", "scribble", "pencil")
# "faint" (light strokes on a sheet lying on a table, its edge in view, under a cast shadow) is asked for by
# name: it is not among the defaults, so the default seeds keep their kinds and their cached photos.
Kind = Literal["filled", "outline", "partial", "stick", "scribble", "pencil", "faint"]
ASPECTS = ((4, 3), (4, 3), (3, 4), (3, 4), (1, 1), (9, 16))  # (W, H) ratios; 9:16 = portrait phone photo
VERSION = 1


class SynthPhotosParams(Params):
    """Which seeds and kinds to photograph, and how big; defaults give 16 photos 640 px long, all kinds."""

    start: int = Field(0, ge=0, description="first seed, integer")
    count: int = Field(16, ge=1, le=10000, description="number of photos (seeds start..start+count-1), count")
    resolution: int = Field(640, ge=96, le=2048, description="long side of the photo, pixels")
    kinds: tuple[Kind, ...] = Field(KINDS, min_length=1, description="character kinds; seed s gets "
                                    "kinds[s % len(kinds)], names")
    effects: bool = Field(True, description="photo effects on; False = clean flat scans (debugging), flag")
    render_max: int = Field(384, ge=64, le=2048, description="largest side a character is rendered at before "
                            "it is warped into the photo, pixels")
    second: float = Field(0.1, ge=0.0, le=1.0, description="chance of a second, smaller character on the sheet "
                          "(with effects only), fraction")


def _rng(seed: int, *key: int) -> np.random.Generator:
    import numpy as np

    return np.random.default_rng([int(seed), *key])


def character_spec(seed: int, kind: str, rng, spec_seed: int | None = None) -> dict:
    """The biped spec of `spec_seed` (default `seed`): coloured for the coloured kinds, arms often held out."""
    from tasks.synth.biped_spec import sample_character

    spec = sample_character(seed if spec_seed is None else spec_seed)
    j = 0
    while kind in ("filled", "partial", "scribble") and spec["scheme"]["mode"] == "uncoloured" and j < 20:
        j += 1  # these kinds are coloured: borrow the colour scheme of another seed
        spec = dict(spec, scheme=sample_character(20_000_003 + 7919 * seed + j)["scheme"])
    if rng.random() < 0.35:  # arms held out sideways, as children often draw them
        a = float(rng.uniform(-25, 20))
        spec = dict(spec, arm_angle=[a, a + float(rng.uniform(-10, 10))], elbow=[float(rng.uniform(-10, 15))] * 2)
    return spec


def sized_character(seed: int, kind: str, key: int, frac: float, photo: tuple[int, int], render_max: int,
                    spec_seed: int | None = None):
    """Draw a character for a (W, H) `photo` at about the size it gets there: `frac` of the height, or 86 %
    of the width if that is smaller (shrinking it later would thin strokes below the mask's half coverage;
    a biped is rendered at most `render_max` px and enlarged). Outline strokes are >= 2 px in the photo
    at 640 (>= 1.6 px, 3 px for sticks, at any size). Draws with the generators of (seed, key)."""
    import numpy as np

    from tasks.synth.drawn_layers import draw_biped
    from tasks.synth.stick_figures import draw_stick

    W, H = photo
    box = (frac * H, 0.86 * W)
    floor = max(2.0 * max(W, H) / 640, 3.0 if kind == "stick" else 1.6)
    spec = character_spec(seed, kind, _rng(seed, key, 1), spec_seed)
    if kind != "stick":
        return draw_biped(seed, kind, _rng(seed, key), box, render_max, floor, spec)
    size = int(min(render_max * 0.88, box[0]))
    scale = box[0] / size  # expected layer -> photo scale
    for _ in range(2):  # a stick's width is known once drawn; drawing it is cheap
        layer = draw_stick(seed, _rng(seed, key), size, spec, floor / scale)
        x0, y0, x1, y1 = _box(np, layer.mask)
        s = min(box[0] / (y1 - y0 + 1), box[1] / (x1 - x0 + 1))
        if s >= 0.93:
            break
        size, scale = max(int(size * s), 16), 0.95
    return layer


def _box(np, m) -> tuple[int, int, int, int]:
    ys, xs = np.nonzero(m)
    return int(xs.min()), int(ys.min()), int(xs.max()), int(ys.max())


def _apply(np, M, pts) -> np.ndarray:
    p = np.c_[np.asarray(pts, np.float64).reshape(-1, 2), np.ones(len(pts))] @ M.T
    return p[:, :2] / p[:, 2:]


def place(np, rng, layer, M, size: tuple[int, int], frac: float, avoid=None, tries: int = 12):
    """Choose the layer -> photo matrix for a character `frac` of the photo's height at a random position
    whose warped box stays 3 % inside the photo (and, with `avoid`, off that (H, W) mask); None if it fails."""
    W, H = size
    x0, y0, x1, y1 = _box(np, layer.mask)
    wc, hc = x1 - x0 + 1, y1 - y0 + 1
    corners = [(x0 - 1, y0 - 1), (x1 + 1, y0 - 1), (x1 + 1, y1 + 1), (x0 - 1, y1 + 1)]
    s = min(frac * H / hc, 0.86 * W / wc)
    Minv = np.linalg.inv(M)
    mx, my = 0.03 * W, 0.03 * H
    for _ in range(tries):
        bw, bh = s * wc, s * hc
        c = [rng.uniform(mx + bw / 2, max(W - mx - bw / 2, mx + bw / 2 + 1)),
             rng.uniform(my + bh / 2, max(H - my - bh / 2, my + bh / 2 + 1))]
        q = _apply(np, Minv, [c])[0]
        # Local scale of the sheet -> photo map at q: keep the character's photo size at s.
        d = _apply(np, M, [q, q + [1, 0], q + [0, 1]])
        loc = math.sqrt(abs(np.linalg.det(np.stack([d[1] - d[0], d[2] - d[0]]))))
        k = s / loc
        A = np.array([[k, 0, q[0] - k * (x0 + x1) / 2], [0, k, q[1] - k * (y0 + y1) / 2], [0, 0, 1.0]])
        Mt = M @ A
        b = _apply(np, Mt, corners)
        if b.min() < 2 or (b[:, 0] > W - 3).any() or (b[:, 1] > H - 3).any():
            s *= 0.95
            continue
        if avoid is not None:
            m = warp_layer(np, layer, Mt, size)[1]
            if (m & avoid).any():
                continue
        return Mt
    return None


def warp_layer(np, layer, Mt, size: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """Warp a layer into the photo: (H, W, 3) transmission and (H, W) bool mask (coverage >= 0.5).

    A layer shrunk by more than 10 % is first area-averaged to the photo's scale, so thin ink neither
    aliases away in the photo nor in the mask; the geometry stays exactly `Mt`."""
    import cv2

    from tasks.synth.photo_effects import warp

    trans, mask = layer.trans, layer.mask.astype(np.float32)
    J = Mt[:2, :2] / Mt[2, 2]
    k = math.sqrt(abs(np.linalg.det(J)))
    if k < 0.9:
        h, w = mask.shape
        nw, nh = max(int(round(w * k)), 1), max(int(round(h * k)), 1)
        trans = cv2.resize(trans, (nw, nh), interpolation=cv2.INTER_AREA)
        mask = cv2.resize(mask, (nw, nh), interpolation=cv2.INTER_AREA)
        sx, sy = nw / w, nh / h
        back = np.array([[1 / sx, 0, 0.5 / sx - 0.5], [0, 1 / sy, 0.5 / sy - 0.5], [0, 0, 1.0]])
        Mt = Mt @ back
    return warp(trans, Mt, size, 1.0), warp(mask, Mt, size, 0.0) >= 0.5


def photo_one(out: Path, seed: int, p: SynthPhotosParams) -> None:
    """Write every file of photo `seed` into directory `out`."""
    import cv2
    import numpy as np
    import yaml

    from tasks.common.joints import JOINT_NAMES, PARENTS
    from tasks.synth.photo_effects import camera, paper, photograph, table_edge, warp

    out.mkdir(parents=True, exist_ok=True)
    kind = p.kinds[seed % len(p.kinds)]
    r0 = _rng(seed, 1)
    aw, ah = ASPECTS[r0.integers(len(ASPECTS))]
    L = p.resolution
    W, H = (L, int(round(L * ah / aw))) if aw >= ah else (int(round(L * aw / ah)), L)
    k = L / 640
    M, (sw, sh), cam = camera(_rng(seed, 2), (W, H), p.effects)
    sheet, pmeta = paper(_rng(seed, 3), (sh, sw), k, p.effects)
    frac = float(r0.uniform(0.32, 0.78))
    layer = sized_character(seed, kind, 4, frac, (W, H), p.render_max)
    table = table_edge(_rng(seed, 9), (W, H), k) if kind == "faint" and p.effects else None
    off = None if table is None else cv2.dilate((table[0] > 0).astype(np.uint8), np.ones((3, 3), np.uint8),
                                                 iterations=max(int(0.02 * max(W, H)), 2)) > 0
    Mt = place(np, _rng(seed, 5), layer, M, (W, H), frac, avoid=off, tries=40)
    for shrunk in (0.8, 0.6, 0.45, 0.3):  # it did not fit (beside a table's edge): smaller, until it does
        if Mt is not None:
            break
        Mt = place(np, _rng(seed, 5), layer, M, (W, H), frac * shrunk, avoid=off, tries=200)
    trans, mask = warp_layer(np, layer, Mt, (W, H))
    img = warp(sheet, M, (W, H), 250.0) * trans
    chars, second = 1, None
    r2 = _rng(seed, 6)
    if p.effects and r2.random() < p.second:
        kind2 = p.kinds[int(r2.integers(len(p.kinds)))]
        f2 = frac * float(r2.uniform(0.35, 0.6))
        lay2 = sized_character(seed, kind2, 7, f2, (W, H), p.render_max, spec_seed=10_000_019 + seed)
        avoid = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(int(6 * k), 2)) > 0
        avoid = avoid if off is None else avoid | off
        M2 = place(np, r2, lay2, M, (W, H), f2, avoid=avoid)
        if M2 is not None:
            t2, m2 = warp_layer(np, lay2, M2, (W, H))
            img = img * t2
            chars, second = 2, {"kind": kind2, "height_fraction": round(f2, 4), "pose": lay2.meta.get("pose")}
    if table is not None:
        img = img * (1.0 - table[0][:, :, None]) + table[1] * table[0][:, :, None]
    photo, emeta = photograph(_rng(seed, 8), img, k, p.effects, harsh=kind == "faint")
    if table is not None:
        emeta["table"] = table[2]
    xy = _apply(np, Mt, [layer.joints[n] for n in JOINT_NAMES])
    joints = {n: [round(float(x), 3), round(float(y), 3)] for n, (x, y) in zip(JOINT_NAMES, xy)}
    far = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=max(int(8 * k), 2)) == 0
    lum = photo.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    write_png(out / "photo.png", photo)
    write_png(out / "mask.png", mask)
    (out / "joints.json").write_text(json.dumps({"joints": joints, "kind": kind, "size": [W, H]}, indent=1)
                                     + "\n", encoding="utf-8")  # joints in JOINT_NAMES order
    skel = [{"loc": [int(min(max(round(x), 0), W - 1)), int(min(max(round(y), 0), H - 1))], "name": n,
             "parent": PARENTS[n]} for n, (x, y) in joints.items()]
    (out / "char_cfg.yaml").write_text(yaml.safe_dump({"height": H, "width": W, "skeleton": skel}, sort_keys=True),
                                       encoding="utf-8")
    x0, y0, x1, y1 = _box(np, mask)
    ch = layer.meta
    meta: dict[str, Any] = {
        "seed": int(seed), "kind": kind, "size": [W, H], "characters": chars,
        "paper_level": round(float(np.median(lum[far])), 2),
        "effects": {"enabled": p.effects, "camera": cam, "paper": pmeta, **emeta, "second_character": second},
        "character": {k_: v for k_, v in ch.items() if k_ != "style"},
        "style": {k_: v for k_, v in ch["style"].items() if k_ not in ("paper", "ruling", "noise", "blur", "jpeg")},
        "placement": {"height_fraction": round((y1 - y0 + 1) / H, 4), "box": [x0, y0, x1, y1],
                      "layer_to_photo": [[round(float(v), 8) for v in row] for row in Mt]},
    }
    (out / "meta.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n", encoding="utf-8")


def contact_sheet(dirs: list[Path], cell: int = 300, cols: int = 6) -> np.ndarray:
    """Tile photos with their mask outline (orange) and skeleton drawn over them; (H, W, 3) uint8 RGB."""
    import cv2
    import numpy as np

    from tasks.common.joints import JOINT_NAMES, draw_skeleton
    from tasks.common.raster import read_gray, read_rgba

    tiles = []
    for d in dirs:
        rgb, _ = read_rgba(d / "photo.png", "photo")
        m = read_gray(d / "mask.png", "mask") > 127
        doc = json.loads((d / "joints.json").read_text())
        im = rgb.copy()
        cs, _ = cv2.findContours(m.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
        cv2.drawContours(im, cs, -1, (255, 150, 0), 1)
        im = draw_skeleton(im, np.array([doc["joints"][n] for n in JOINT_NAMES]), max(2, rgb.shape[0] // 160))
        s = cell / max(im.shape[:2])
        im = cv2.resize(im, (int(im.shape[1] * s), int(im.shape[0] * s)), interpolation=cv2.INTER_AREA)
        tile = np.full((cell + 16, cell, 3), 40, np.uint8)
        tile[16:16 + im.shape[0], :im.shape[1]] = im
        cv2.putText(tile, f"{d.name} {doc['kind']}", (3, 12), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (255, 255, 255), 1)
        tiles.append(tile)
    while len(tiles) % cols:
        tiles.append(np.full_like(tiles[0], 40))
    return np.concatenate([np.concatenate(tiles[i:i + cols], 1) for i in range(0, len(tiles), cols)], 0)


@task(params=SynthPhotosParams, inputs=(), outputs=("index.json",),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless", "pyyaml"))
def synth_photos(ctx: TaskContext, params: SynthPhotosParams) -> None:
    """Write photos start..start+count-1 and index.json into ctx.out."""
    seeds = list(range(params.start, params.start + params.count))
    for seed in ctx.progress(seeds, label="photos"):
        photo_one(ctx.out / f"{seed:06d}", seed, params)
    doc = {"seeds": seeds, "kinds": [params.kinds[s % len(params.kinds)] for s in seeds],
           "resolution": params.resolution, "version": VERSION}
    (ctx.out / "index.json").write_text(json.dumps(doc, sort_keys=True) + "\n", encoding="utf-8")
