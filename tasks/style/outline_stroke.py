"""outline_stroke: measure the drawing's outline stroke, and draw it along G_edge on a stylised frame.

U_outline re-draws outlines only as far as one keyframe taught it, and on views it never saw it
paints them too faint (recall ~0.6 against the plain dark edges' ~0.8) and leaves dark blotches on
backs. So stylize gates its output by the render's own edges:

- **on the edge**: a band `width` wide, centred on G_edge, is drawn in the drawing's own stroke
  colour wherever the net painted it lighter (the net's own darker strokes stay); half the band lies
  outside the silhouette, so the frame's alpha grows with it, anti-aliased by the band's coverage;
- **away from it**: farther than `width` from any G_edge, paint the net made darker than U_texture's
  O' by more than FALSE_INK_DROP levels is taken back to O' ("false ink": outline colour where
  no outline can be).

The stroke is measured once per character (task `outline_stroke`) on the training pair: the drawing's
dark pixels within a few stroke widths of the rest keyframe's silhouette edge; its colour is their
median, its width twice the median distance from their skeleton to the paper.

Arrays: (R, R, 3) uint8 colour images, (R, R) bool masks and edges.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np

FALSE_INK_DROP = 24.0   # luminance O may fall below O' away from every edge before it is false ink, 8-bit levels
SEARCH = 3.0            # the drawing's strokes are sought within this many default widths of the edge, ratio
LUMA = (0.299, 0.587, 0.114)
KEEP = 0.2              # the net's own stroke is kept where it is at least this close to the stroke's colour, ratio
BACK_RAMP = 0.01        # rest-depth ramp about the middle plane between front (interior strokes kept) and back
CORE = 5.0              # the stroke's colour is that of its darkest pixels, below this luminance percentile


def luminance(rgb: np.ndarray) -> np.ndarray:
    """BT.601 luminance of (..., 3) uint8 or float colours; (...) float32 levels."""
    import numpy as np

    return np.asarray(rgb, np.float32) @ np.asarray(LUMA, np.float32)


def dark_pixels(rgb: np.ndarray, region: np.ndarray, window: int, drop: float = 40.0, ratio: float = 0.8) -> np.ndarray:
    """Stroke pixels of (H, W, 3) uint8 `rgb` inside (H, W) bool `region`: luminance at least `drop` levels
    and at most `ratio` times below the median of a `window`-pixel neighbourhood; (H, W) bool."""
    import cv2
    import numpy as np

    y = luminance(rgb)
    base = cv2.medianBlur(np.clip(y, 0, 255).astype(np.uint8), window | 1).astype(np.float32)
    return region & (y <= base - drop) & (y <= ratio * base)


def edge_distance(edge: np.ndarray) -> np.ndarray:
    """(R, R) float32 Euclidean distance of each pixel to the nearest true pixel of (R, R) bool `edge`."""
    import cv2
    import numpy as np

    if not edge.any():
        return np.full(edge.shape, np.inf, np.float32)
    return cv2.distanceTransform((~edge).astype(np.uint8), cv2.DIST_L2, 5)


def signed_edge_distance(edge: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(R, R) float32 distance to (R, R) bool `edge`, positive inside `mask` and negative outside, pixels."""
    import numpy as np

    d = edge_distance(edge)
    return np.where(mask, d, -d).astype(np.float32)


def measure_stroke(drawing: np.ndarray, edge: np.ndarray, mask: np.ndarray, default_width: float,
                   core: float = CORE) -> dict:
    """The drawing's outline near the keyframe's (R, R) `edge` of its (R, R) `mask`: {"found", "colour" [r, g, b],
    "width" px, "offset" (of the stroke's spine inside the edge, px), "darkness" (paper minus stroke luminance,
    levels)}; `found` false (and the defaults) when no stroke lies there."""
    import numpy as np
    from scipy import ndimage as ndi
    from skimage.morphology import skeletonize

    sd = signed_edge_distance(edge, mask)
    near = np.abs(sd) <= SEARCH * default_width
    window = max(15, int(round(7 * default_width))) | 1  # wider than the stroke, or its core is no ink
    ink = dark_pixels(drawing, near, window)
    out = {"found": False, "colour": [32, 32, 32], "width": float(default_width), "offset": 0.0, "darkness": 0.0}
    if ink.sum() < 4 * default_width or not edge.any():
        return out
    depth = ndi.distance_transform_edt(ink)
    spine = skeletonize(ink)
    if not spine.any():
        spine = ink
    width = float(np.clip(2.0 * np.median(depth[spine]) - 1.0, 1.0, 4.0 * default_width))
    y = luminance(drawing)
    dark = ink & (y <= np.percentile(y[ink], core))  # the pen's own colour, not the anti-aliased rim
    paper = np.median(y[near & ~ndi.binary_dilation(ink, iterations=2)]) if (near & ~ink).any() else 255.0
    colour = np.median(drawing[dark], axis=0)
    return {"found": True, "colour": [int(round(c)) for c in colour], "width": round(width, 2),
            "offset": round(float(max(0.0, np.median(sd[spine]))), 2),
            "darkness": round(float(paper - luminance(colour)), 1)}


def box(mask: np.ndarray, edge: np.ndarray, stroke: dict) -> tuple[slice, slice]:
    """Rows and columns of the (R, R) `mask` and `edge` pixels grown by the stroke's reach: outside it the
    gate changes nothing, and inside it every distance to G_edge is the whole frame's (all edges lie inside)."""
    import numpy as np

    any_ = mask | edge
    rows, cols = np.flatnonzero(any_.any(1)), np.flatnonzero(any_.any(0))
    if not len(rows):
        return slice(0, 0), slice(0, 0)
    pad = int(np.ceil(float(stroke["width"]) / 2 + float(stroke.get("offset", 0.0)) + 2))
    h, w = mask.shape
    return (slice(max(0, rows[0] - pad), min(h, rows[-1] + 1 + pad)),
            slice(max(0, cols[0] - pad), min(w, cols[-1] + 1 + pad)))


def remove_false_ink(o: np.ndarray, o1: np.ndarray, edge: np.ndarray, mask: np.ndarray, rest_z: np.ndarray,
                     stroke: dict) -> np.ndarray:
    """Take (R, R, 3) uint8 `o` back to U_texture's `o1` where it is darker by more than FALSE_INK_DROP levels,
    farther than a stroke from every G_edge pixel, on the body's back half; returns (R, R, 3) uint8."""
    import numpy as np

    width, offset = float(stroke["width"]), float(stroke.get("offset", 0.0))
    back = np.clip((0.5 + BACK_RAMP - rest_z) / (2 * BACK_RAMP), 0.0, 1.0)  # 1 on the body's back half
    far = mask & (edge_distance(edge) > width + offset + 1.0)
    added = luminance(o1) - luminance(o)
    fade = (np.clip((added - FALSE_INK_DROP) / FALSE_INK_DROP, 0.0, 1.0) * far * back)[..., None]
    return np.clip(np.rint(o * (1 - fade) + o1.astype(np.float32) * fade), 0, 255).astype(np.uint8)


def lay_stroke(o: np.ndarray, edge: np.ndarray, mask: np.ndarray, stroke: dict,
               strength: float) -> tuple[np.ndarray, np.ndarray]:
    """Lay `stroke` (a measure_stroke result) along G_edge where (R, R, 3) uint8 `o` left it out, `strength`
    its share (0..1); returns (R, R, 3) uint8 colour and (R, R) uint8 alpha (the mask, grown by the stroke)."""
    import numpy as np

    alpha = mask.astype(np.float32)
    out = o.astype(np.float32)
    if stroke.get("found"):
        width, offset = float(stroke["width"]), float(stroke.get("offset", 0.0))
        colour = np.asarray(stroke["colour"], np.float32)
        # the band where the drawing's outline lies: `width` wide, `offset` inside the silhouette's edge
        cover = np.clip(width / 2 + 0.5 - np.abs(signed_edge_distance(edge, mask) - offset), 0.0, 1.0)
        # where the net drew the stroke (about as dark as the drawing's), it stays as the net shaped it; on
        # the body `strength` of the stroke is laid (a surface point's colour then changes as the view turns);
        # beyond the silhouette there is no surface and the net saw no body there, so the stroke goes in whole
        missing = np.clip((luminance(out) - luminance(colour)) / max(float(stroke["darkness"]), 1.0), 0.0, 1.0)
        a = cover * np.where(mask, strength * np.clip((missing - KEEP) / (1.0 - KEEP), 0.0, 1.0), 1.0)
        out = out * (1 - a[..., None]) + colour * a[..., None]
        alpha = np.maximum(alpha, a)
    return (np.clip(np.rint(out), 0, 255).astype(np.uint8),
            np.clip(np.rint(alpha * 255), 0, 255).astype(np.uint8))


class OutlineStrokeParams(Params):
    """How the drawing's outline stroke is found."""

    width: float = Field(2.0, gt=0, le=32, description="stroke width assumed per 256 pixels of the keyframe, "
                         "and the search scale, pixels")


@task(params=OutlineStrokeParams, inputs=("keyframe", "prepared"), outputs=("stroke.json",),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless"))
def outline_stroke(ctx: TaskContext, params: OutlineStrokeParams, keyframe: Path, prepared: Path) -> None:
    """Measure the drawing's outline stroke along the rest keyframe's edges; write stroke.json."""
    from tasks.common.frames import read_frame
    from tasks.common.raster import read_prepared

    frame = read_frame(Path(keyframe), 0)
    drawing, _ = read_prepared(prepared)
    if drawing.shape[:2] != frame.mask.shape:
        raise InputError(f"prepared/drawing.png: {drawing.shape[1]}x{drawing.shape[0]}; expected the keyframe's "
                         f"{frame.mask.shape[1]}x{frame.mask.shape[0]}")
    default = params.width * frame.mask.shape[0] / 256
    doc = measure_stroke(drawing, frame.edge, frame.mask, default)
    if not doc["found"]:
        ctx.warn("outline_stroke: no dark stroke along the keyframe's outline; stylize draws none")
    (ctx.out / "stroke.json").write_text(json.dumps(doc, indent=2) + "\n")


def read_stroke(path: Path | None) -> dict | None:
    """The stroke.json of an outline_stroke output, or None without one."""
    if path is None:
        return None
    doc = Path(path) / "stroke.json"
    if not doc.is_file():
        raise InputError(f"strokes: {path} has no stroke.json; expected an outline_stroke output")
    return json.loads(doc.read_text())
