"""Prepare a drawing: foreground mask, square crop at a fixed resolution, 16 joints (paper §3).

Follows Smith et al.'s preprocessing (AnimatedDrawings), which DrawingSpinUp reuses: the mask comes
from the drawing's alpha, a given mask file, or classical segmentation of a photo of the paper;
the joints from a char_cfg.yaml, or are estimated from the mask's skeleton.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task
from tasks.common.joint_tree import draw_tree, joint_names, read_tree, tree_array
from tasks.common.joints import JOINT_NAMES, PARENTS, draw_skeleton, joints_array, joints_dict, read_joints
from tasks.common.raster import (
    SquareCrop,
    composite_over_white,
    cut_square,
    draw_outline,
    mask_box,
    read_mask,
    read_rgba,
    resize_color,
    resize_mask,
    square_crop,
    write_png,
)

if TYPE_CHECKING:
    import numpy as np


# An automatic mask smaller than this share of the photo is specks; larger than the other, not a drawing.
MIN_CHARACTER_SHARE = 0.0005
MAX_CHARACTER_SHARE = 0.9
# A photo segmentation reads must be this wide on its short side and no longer than this many times
# that on its long side (a 40000 x 1 strip scales to zero rows at the working size: an OpenCV assertion).
MIN_SEGMENT_SIDE = 32
MAX_SEGMENT_ASPECT = 16


class PrepareParams(Params):
    """Crop and segmentation settings; the seg_* defaults give IoU >= 0.994 on examples/characters."""

    resolution: int = Field(512, ge=64, le=4096, description="side of the square output image, pixels")
    margin: float = Field(
        0.05, ge=0.0, le=1.0, description="padding around the character's bounding box, fraction of its longer side"
    )
    seg_work_size: int = Field(
        1000, ge=128, le=8192, description="long side a photo is shrunk to before automatic segmentation, pixels"
    )
    seg_block: int = Field(
        51, ge=3, le=1001, description="adaptive-threshold window of segmentation, pixels at the working size"
    )
    seg_offset: float = Field(
        8.0, ge=0.0, le=128.0, description="how much darker than its surroundings ink is, 8-bit levels (darkest channel)"
    )
    seg_method: Literal["auto", "ink", "faint", "net", "flood"] = Field(
        "auto", description="automatic segmentation: 'auto' (every method below but flood, the sheet and frames "
        "rejected, the candidates that agree kept: tasks.image.segment_auto), 'ink' (classical; edge at the "
        "outline's outer edge, pen-lift gaps closed), 'faint' (as ink, the light flattened and faint strokes "
        "thresholded against the paper's noise), 'net' (the learned net of tasks.image.segment_net, edge snapped "
        "the same way) or 'flood' (AnimatedDrawings' recipe: closed and dilated ink, about 2 px wide); choice, "
        "docs/prepare.md")
    seg_gap: float = Field(
        0.03, ge=0.0, le=0.2, description="widest pen-lift gap drawn shut ('ink'), fraction of the character's size")
    seg_holes: bool = Field(False, description="keep paper-coloured holes of a coloured drawing (between an arm "
                            "and the body) out of the mask ('ink'), flag")
    joints_model: Literal["auto", "net", "skeleton"] = Field(
        "auto", description="how joints are estimated without a char_cfg: the keypoint network (net), the mask's "
        "skeleton (skeleton), or the network with the skeleton as fallback (auto); choice, docs/prepare.md")


@dataclass(frozen=True)
class Prepared:
    """The prepared drawing: (R, R, 3) uint8 RGB, (R, R) bool mask, (16, 2) joints and the crop."""

    drawing: np.ndarray
    mask: np.ndarray
    joints: np.ndarray
    estimated: bool
    crop: SquareCrop
    confidence: np.ndarray | None = None  # (16,) 0..1 per joint; None for given joints (confidence 1)
    joints_method: str = "given"  # given | net | skeleton


@dataclass(frozen=True)
class MaskChoice:
    """The (H, W) bool foreground, its source, how many characters segmentation saw (1 otherwise), the
    segmentation method that made it ("" when given) and one line per candidate method tried."""

    mask: np.ndarray
    source: str
    seen: int = 1
    method: str = ""
    candidates: tuple[str, ...] = ()


def choose_mask(rgb: np.ndarray, alpha: np.ndarray | None, given: np.ndarray | None, params: PrepareParams
                ) -> MaskChoice:
    """Pick the foreground: a given mask, else translucent alpha, else segmentation of the (H, W, 3) photo."""
    from tasks.image.segment import segment, segment_flood

    if given is not None:
        return MaskChoice(given, "mask")
    if alpha is not None and alpha.min() < 255:
        return MaskChoice(alpha > 127, "alpha")
    p = params
    if p.seg_method == "auto":
        from tasks.image.segment_auto import segment_auto

        got = segment_auto(rgb, p.seg_work_size, p.seg_block, p.seg_offset, gap=p.seg_gap, holes=p.seg_holes)
        return MaskChoice(got.seg.mask, "segmentation", got.seg.characters, got.method, got.report)
    if p.seg_method == "flood":
        seg = segment_flood(rgb, p.seg_work_size, p.seg_block, p.seg_offset)
    elif p.seg_method == "net":
        from tasks.image.segment_net import segment_net

        seg = segment_net(rgb)
    else:
        seg = segment(rgb, p.seg_work_size, p.seg_block, p.seg_offset, gap=p.seg_gap, holes=p.seg_holes,
                      faint=p.seg_method == "faint")
    return MaskChoice(seg.mask, "segmentation", seg.characters, p.seg_method)


def check_segmentable(w: int, h: int) -> None:
    """Refuse a w x h photo too thin or too elongated for automatic segmentation, before it runs."""
    if min(w, h) < MIN_SEGMENT_SIDE or max(w, h) > MAX_SEGMENT_ASPECT * min(w, h):
        raise InputError(f"drawing: the image is {w}x{h} pixels; automatic segmentation needs at least "
                         f"{MIN_SEGMENT_SIDE} pixels on each side and sides within {MAX_SEGMENT_ASPECT}:1; "
                         "crop the photo, or pass a mask")


def check_segmentation(fg: np.ndarray) -> None:
    """Refuse an automatic (H, W) bool mask that shows no character: specks only, most of the photo,
    or a region touching all four borders (the drawing is not on paper, or the paper is cut off)."""
    h, w = fg.shape
    share = float(fg.mean())
    if fg.any() and (share < MIN_CHARACTER_SHARE):
        raise InputError(f"drawing: automatic segmentation found only specks ({100 * share:.3f} % of the "
                         f"{w}x{h} photo); expected a drawing on the paper, or pass a mask")
    if share > MAX_CHARACTER_SHARE or (fg[0].any() and fg[-1].any() and fg[:, 0].any() and fg[:, -1].any()):
        raise InputError(f"drawing: automatic segmentation found a region covering {100 * share:.0f} % of the "
                         f"{w}x{h} photo and touching its borders; expected a drawing with paper around it "
                         "(photograph the whole sheet), or pass a mask")


def crop_box(mask: np.ndarray, joints: np.ndarray | None) -> tuple[int, int, int, int]:
    """Box (x0, y0, x1, y1 exclusive) around the mask and any given (16, 2) joints."""
    import numpy as np

    x0, y0, x1, y1 = mask_box(mask)
    if joints is not None:
        lo, hi = np.floor(joints.min(0)).astype(int), np.ceil(joints.max(0)).astype(int) + 1
        x0, y0, x1, y1 = min(x0, lo[0]), min(y0, lo[1]), max(x1, hi[0]), max(y1, hi[1])
    return x0, y0, x1, y1


def prepare_arrays(
    rgb: np.ndarray, mask: np.ndarray, joints: np.ndarray | None, resolution: int, margin: float,
    joints_model: str = "auto",
) -> Prepared:
    """Crop (H, W, 3) `rgb` and (H, W) bool `mask` to a padded square; map or estimate (16, 2) joints
    (estimation by `joints_model`, as PrepareParams.joints_model)."""
    from tasks.common.shipped import shipped
    from tasks.image.keypoint_net import estimate

    crop = square_crop(crop_box(mask, joints), margin, resolution)
    drawing = resize_color(cut_square(rgb, crop, 255), resolution)
    small = resize_mask(cut_square(mask, crop, False), (resolution, resolution))
    if not small.any():
        raise InputError(
            f"mask: the foreground vanishes at {resolution}x{resolution}; expected a character wider than one pixel"
        )
    if joints is not None:
        return Prepared(drawing, small, crop.apply(joints), False, crop)
    xy, conf, used = estimate(drawing, small, joints_model, None if joints_model == "skeleton" else shipped("keypoints.pt"))
    return Prepared(drawing, small, xy, True, crop, conf, used)


def overlay(drawing: np.ndarray, mask: np.ndarray, joints: np.ndarray, confidence: np.ndarray | None = None
            ) -> np.ndarray:
    """Draw the mask outline and the skeleton on a copy of the (R, R, 3) prepared drawing; joints whose
    `confidence` is below keypoint_net.LOW_CONFIDENCE get a hollow red ring."""
    from tasks.image.keypoint_net import mark_low_confidence

    radius = max(2, drawing.shape[0] // 128)
    out = draw_skeleton(draw_outline(drawing, mask, (255, 170, 0), 2), joints, radius)
    return out if confidence is None else mark_low_confidence(out, joints, confidence, radius)


def confidence_dict(confidence: np.ndarray | None) -> dict[str, float]:
    """Name the (16,) per-joint confidences (1.0 each for given joints), rounded for stable JSON bytes."""
    if confidence is None:
        return {n: 1.0 for n in JOINT_NAMES}
    return {n: round(float(c), 4) for n, c in zip(JOINT_NAMES, confidence)}


def joints_document(prep: Prepared, source_size: tuple[int, int], mask_source: str) -> dict:
    """Build the joints.json document of a prepared drawing."""
    ox, oy = prep.crop.offset
    return {
        "joints": joints_dict(prep.joints),
        "parents": dict(PARENTS),
        "estimated": prep.estimated,
        "joints_method": prep.joints_method,
        "confidence": confidence_dict(prep.confidence),
        "transform": {"scale": round(prep.crop.scale, 12), "offset": [round(ox, 9), round(oy, 9)]},
        "size": [prep.drawing.shape[1], prep.drawing.shape[0]],
        "source_size": list(source_size),
        "mask_source": mask_source,
    }


@task(
    params=PrepareParams,
    inputs=("drawing",),
    optional=("mask", "joints"),
    outputs=("drawing.png", "mask.png", "joints.json", "overlay.png"),
    libraries=("numpy", "opencv-contrib-python-headless", "scikit-image", "pillow"),
)
def prepare(
    ctx: TaskContext, params: PrepareParams, drawing: Path, mask: Path | None = None, joints: Path | None = None
) -> None:
    """Write the square drawing, its 0/255 mask, its joints and an overlay into ctx.out."""
    rgb, alpha = read_rgba(drawing, "drawing")
    h, w = rgb.shape[:2]
    given = read_mask(mask, "mask", (w, h)) if mask is not None else None
    if given is None and (alpha is None or alpha.min() == 255):  # choose_mask will segment the photo
        check_segmentable(w, h)
    tree, xy = None, None
    if joints is not None and set(joint_names(joints, "joints")) <= set(JOINT_NAMES):  # the biped, as before
        xy = joints_array(read_joints(joints, (w, h), "joints"))
    elif joints is not None:  # any other joint tree (tasks.common.joint_tree): a quadruped, a six-armed bug, ...
        tree = read_tree(joints, (w, h), "joints")
        xy = tree_array(tree)
    got = choose_mask(rgb, alpha, given, params)
    fg, source, seen = got.mask, got.source, got.seen
    if source == "segmentation":
        check_segmentation(fg)
    if seen > 1:
        ctx.warn(f"drawing: segmentation saw {seen} characters on the sheet; kept the largest "
                 "(crop the photo or pass a mask to choose another)")
    if not fg.any():
        raise InputError(
            f"drawing: automatic segmentation found no character in the {w}x{h} image; "
            "expected dark strokes on lighter paper, or pass a mask"
        )
    if alpha is not None and alpha.min() < 255:
        rgb = composite_over_white(rgb, alpha)
    prep = prepare_arrays(rgb, fg, xy, params.resolution, params.margin, params.joints_model)
    if prep.estimated:
        warn_body_plan(ctx, prep)
    write_png(ctx.out / "drawing.png", prep.drawing)
    write_png(ctx.out / "mask.png", prep.mask)
    if tree is None:
        doc = joints_document(prep, (w, h), source)
        drawn = overlay(prep.drawing, prep.mask, prep.joints, prep.confidence)
    else:
        doc = tree_document(prep, tree, (w, h), source)
        drawn = draw_tree(draw_outline(prep.drawing, prep.mask, (255, 170, 0), 2), tree.names, tree.parents,
                          prep.joints, max(2, prep.drawing.shape[0] // 128))
    doc["characters_seen"] = seen
    if got.method:
        # Only the choice goes into the artifact: the candidates' own figures move with every retrained
        # network and would re-key everything downstream of an unchanged mask. They go to the task log.
        doc["segmentation"] = {"method": got.method}
        for line in got.candidates:
            print(f"segmentation: {line}", flush=True)
    (ctx.out / "joints.json").write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    write_png(ctx.out / "overlay.png", drawn)


def warn_body_plan(ctx: TaskContext, prep: Prepared) -> None:
    """Warn when estimated joints were fitted to a drawing that does not look like a biped."""
    import numpy as np

    from tasks.image.body_plan import not_a_biped

    seen = not_a_biped(prep.mask, prep.confidence)
    if seen:
        conf = 1.0 if prep.confidence is None else float(np.mean(prep.confidence))
        ctx.warn(f"drawing: this does not look like a biped ({'; '.join(seen)}); a biped skeleton was fitted "
                 f"anyway (mean confidence {conf:.2f}, see overlay.png): give its joints as a char_cfg.yaml "
                 "(`joints = \"...\"`), or a joint tree with a retarget config for other bodies (docs/non-bipeds.md)")


def tree_document(prep: Prepared, tree, source_size: tuple[int, int], mask_source: str) -> dict:
    """joints.json of a non-biped joint tree: every joint by name, its parents, "tree": true."""
    ox, oy = prep.crop.offset
    return {
        "joints": {n: [round(float(x), 3), round(float(y), 3)] for n, (x, y) in zip(tree.names, prep.joints)},
        "parents": dict(tree.parents),
        "tree": True,
        "estimated": False,
        "transform": {"scale": round(prep.crop.scale, 12), "offset": [round(ox, 9), round(oy, 9)]},
        "size": [prep.drawing.shape[1], prep.drawing.shape[0]],
        "source_size": list(source_size),
        "mask_source": mask_source,
    }

