"""Evaluate segmentation (issue 11): the learned U-Net (tasks.image.segment_net) beside the classical
tasks.image.segment.segment, on held-out synthetic photos (per kind) and on real drawings.

`segment_case` turns a real drawing and its given mask into a case directory; `eval_segment` runs
both methods on every held-out synth_photos seed and every case, and scores "auto"
(tasks.image.segment_net.choose: the network's mask only where the two disagree and the classical
one's area shows it flooded or lost the character, else the classical one). Scores are computed with the
photo shrunk to the classical working size (long side <= 1000, as tasks.evaluation.eval_prepare):
IoU with the true mask, and the paper share of the mask's outer 2-px ring (tasks.evaluation.
prepare_scores; on synthetic photos the paper is everything outside the true mask, on real ones
the pixels barely darker than the paper around the given mask). A real drawing's given mask runs
about 2 px onto the paper, so its IoU is also reported against the given mask snapped to the
ink's edge (tasks.image.ink.snap_edge, reach 3).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np

METHODS = ("net", "classical", "auto")


class SegmentCaseParams(Params):
    """Names a real drawing."""

    name: str = Field("case", min_length=1, description="label of the drawing in the evaluation, name")


@task(params=SegmentCaseParams, inputs=("photo", "mask"), outputs=("photo.png", "mask.png", "case.json"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def segment_case(ctx: TaskContext, params: SegmentCaseParams, photo: Path, mask: Path) -> None:
    """Write a real drawing (composited over white if translucent) and its given mask as a case directory."""
    from spinup.errors import InputError
    from tasks.common.raster import composite_over_white, read_gray, read_rgba, write_png

    rgb, alpha = read_rgba(photo, "photo")
    if alpha is not None and alpha.min() < 255:
        rgb = composite_over_white(rgb, alpha)
    m = read_gray(mask, "mask") > 127
    if m.shape != rgb.shape[:2]:
        raise InputError(f"mask: {mask} is {m.shape[1]}x{m.shape[0]}, the photo {rgb.shape[1]}x{rgb.shape[0]}; "
                         "expected the same size")
    write_png(ctx.out / "photo.png", rgb)
    write_png(ctx.out / "mask.png", m)
    (ctx.out / "case.json").write_text(json.dumps({"name": params.name, "kind": "real"}) + "\n")


class EvalSegmentParams(Params):
    """Settings of the evaluation."""

    flip: bool = Field(True, description="average the network's probability with the mirrored photo's, flag")
    agree: float = Field(0.6, ge=0, le=1, description="auto keeps the classical mask when it overlaps the "
                         "network's at least this much (or its area is close), IoU")
    thumb: int = Field(220, ge=64, le=512, description="side of one contact-sheet picture, pixels")
    sheet_per_kind: int = Field(2, ge=0, le=20, description="held-out photos per kind on the contact sheet, count")


def score_photo(rgb: np.ndarray, truth: np.ndarray, paper: np.ndarray | None, weights: Path, flip: bool,
                agree: float) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Score the methods (net, classical, and auto: tasks.image.segment_net.choose with `agree`) on one
    (H, W, 3) photo with its (H, W) bool true mask; `paper`: (H, W) bool known paper (None: measured from
    the photo around `truth`). Returns the row and the working-size masks."""
    from tasks.common.raster import resize_mask
    from tasks.common.scores import iou
    from tasks.evaluation.prepare_scores import paper_pixels, paper_ring_share
    from tasks.image.ink import snap_edge
    from tasks.image.segment import segment, shrink
    from tasks.image.segment_net import WORK_SIZE, choose, segment_net

    small = shrink(rgb, WORK_SIZE)
    ts = resize_mask(truth, small.shape[:2])
    paper_s = paper_pixels(small, ts) if paper is None else resize_mask(paper, small.shape[:2])
    row: dict[str, Any] = {}
    masks = {"truth": ts}
    segs = {}
    for m in METHODS:
        t0 = time.perf_counter()
        if m == "auto":
            seg, row["auto_choice"] = choose(segs["classical"], segs["net"], agree)
        else:
            seg = segment_net(rgb, weights, flip) if m == "net" else segment(rgb)
        segs[m] = seg
        row[f"{m}_seconds"] = round(time.perf_counter() - t0 + (row["net_seconds"] + row["classical_seconds"]
                                                                 if m == "auto" else 0.0), 4)
        row[f"{m}_characters"] = seg.characters
        ms = resize_mask(seg.mask, small.shape[:2])
        masks[m] = ms
        row[f"{m}_iou"] = round(iou(ms, ts), 5)
        row[f"{m}_ring"] = round(paper_ring_share(ms, paper_s), 5)
    row["truth_ring"] = round(paper_ring_share(ts, paper_s), 5)
    if paper is None:  # a given mask runs onto the paper: also score against it snapped to the ink's edge
        tight = snap_edge(small.min(axis=2), ts, reach=3)
        row["tight_ring"] = round(paper_ring_share(tight, paper_s), 5)
        for m in METHODS:
            row[f"{m}_iou_tight"] = round(iou(masks[m], tight), 5)
    return row, {**masks, "photo": small}


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Median and worst IoU, median and worst ring paper share, mean seconds, per method; how often auto
    picked the network."""
    import numpy as np

    out: dict[str, Any] = {"n": len(rows)}
    for m in METHODS:
        ious = np.array([r[f"{m}_iou"] for r in rows])
        rings = np.array([r[f"{m}_ring"] for r in rows])
        out[m] = {"iou_median": round(float(np.median(ious)), 4), "iou_worst": round(float(ious.min()), 4),
                  "iou_mean": round(float(ious.mean()), 4), "ring_median": round(float(np.median(rings)), 4),
                  "ring_worst": round(float(rings.max()), 4),
                  "seconds_mean": round(float(np.mean([r[f"{m}_seconds"] for r in rows])), 4),
                  "characters_wrong": int(sum(r[f"{m}_characters"] != r.get("characters", 1) for r in rows))}
    out["auto_net_share"] = round(float(np.mean([r["auto_choice"] == "net" for r in rows])), 4)
    return out


def thumbnail(masks: dict[str, np.ndarray], label: str, side: int) -> np.ndarray:
    """Two (side + 14, side, 3) tiles side by side, net | classical: the working-size photo with the true
    mask's outline (green) and the method's (orange: net, blue: classical); (side + 14, 2 * side, 3) uint8."""
    import cv2
    import numpy as np

    tiles = []
    for m, col in (("net", (255, 120, 0)), ("classical", (0, 90, 255))):
        im = masks["photo"].copy()
        for mm, c in ((masks["truth"], (0, 200, 0)), (masks[m], col)):
            cs, _ = cv2.findContours(mm.astype(np.uint8), cv2.RETR_LIST, cv2.CHAIN_APPROX_NONE)
            cv2.drawContours(im, cs, -1, c, max(1, im.shape[0] // 300))
        s = side / max(im.shape[:2])
        im = cv2.resize(im, (max(1, int(im.shape[1] * s)), max(1, int(im.shape[0] * s))), interpolation=cv2.INTER_AREA)
        tile = np.full((side + 14, side, 3), 40, np.uint8)
        tile[14:14 + im.shape[0], :im.shape[1]] = im
        cv2.putText(tile, f"{label} {m}", (2, 11), cv2.FONT_HERSHEY_SIMPLEX, 0.35, (255, 255, 255), 1)
        tiles.append(tile)
    return np.concatenate(tiles, 1)


@task(params=EvalSegmentParams, inputs=("data", "weights"), optional=("real",),
      outputs=("metrics.json", "cases.json", "sheet.png"),
      libraries=("torch", "numpy", "scipy", "scikit-image", "opencv-contrib-python-headless"))
def eval_segment(ctx: TaskContext, params: EvalSegmentParams, data: Path, weights: Path,
                 real: Path | None = None) -> None:
    """Score the network and the classical segmentation on held-out synth_photos (`data`) and real cases."""
    import numpy as np

    from tasks.common.raster import read_gray, read_rgba, write_png
    from tasks.synth.samples import synth_samples

    seeds = synth_samples(data)
    rows, sheet = [], []
    shown: dict[str, int] = {}
    for d in ctx.progress(seeds, label="held-out"):
        rgb, _ = read_rgba(d / "photo.png", f"{d}/photo.png")
        truth = read_gray(d / "mask.png", f"{d}/mask.png") > 127
        meta = json.loads((d / "meta.json").read_text()) if (d / "meta.json").is_file() else {}
        kind = json.loads((d / "joints.json").read_text()).get("kind", "photo")
        row, masks = score_photo(rgb, truth, ~truth, Path(weights), params.flip, params.agree)
        rows.append({"seed": d.name, "kind": kind, "characters": int(meta.get("characters", 1)), **row})
        if shown.get(kind, 0) < params.sheet_per_kind:
            shown[kind] = shown.get(kind, 0) + 1
            sheet.append(thumbnail(masks, f"{d.name} {kind}", params.thumb))
    kinds = sorted({r["kind"] for r in rows})
    per_kind = {k: summarise([r for r in rows if r["kind"] == k]) for k in kinds}
    real_rows = []
    if real is not None:
        cases = sorted((p for p in Path(real).iterdir() if (p / "case.json").is_file()), key=lambda p: int(p.name))
        for c in cases:
            name = json.loads((c / "case.json").read_text())["name"]
            rgb, _ = read_rgba(c / "photo.png", f"{c}/photo.png")
            given = read_gray(c / "mask.png", f"{c}/mask.png") > 127
            row, masks = score_photo(rgb, given, None, Path(weights), params.flip, params.agree)
            real_rows.append({"name": name, "size": [rgb.shape[1], rgb.shape[0]], **row})
            sheet.append(thumbnail(masks, name, params.thumb))
    doc = {"heldout": {"n": len(rows), "kinds": per_kind, "all": summarise(rows) if rows else None},
           "real": real_rows,
           "worst_kind_median_iou": {m: min(per_kind[k][m]["iou_median"] for k in kinds) for m in METHODS}
           if kinds else None}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=2) + "\n")
    (ctx.out / "cases.json").write_text(json.dumps({"heldout": rows, "real": real_rows}, indent=1) + "\n")
    if sheet:
        cols = 3
        while len(sheet) % cols:
            sheet.append(np.full_like(sheet[0], 40))
        write_png(ctx.out / "sheet.png", np.concatenate([np.concatenate(sheet[i:i + cols], 1)
                                                         for i in range(0, len(sheet), cols)], 0))
    else:
        write_png(ctx.out / "sheet.png", np.full((8, 8, 3), 40, np.uint8))
