"""Evaluate preparing a photo (issue 11): segmentation old vs new, joints heuristic vs network.

`eval_prepare` scores held-out synthetic photos (tasks.synth.synth_photos: exact masks and joints)
per drawing kind; `score_prepare` scores one real drawing against its given mask and char_cfg
joints. Both run the pipeline's own functions: `choose_mask` with every seg_method ("flood",
AnimatedDrawings' recipe; "ink", "faint", "net"; and "auto", the default, which picks among them),
then the prepared crop of the "auto" mask, on which the skeleton heuristic and the keypoint network
estimate the 16 joints. Mask scores are computed with the
photo shrunk to the segmentation's working size; joint errors are pixels of the 512² crop.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np

SEG_METHODS = ("flood", "ink", "faint", "net", "auto")
JOINT_METHODS = ("skeleton", "net")


class EvalPrepareParams(Params):
    """How the prepared crop is made (as prepare's defaults) and how the contact sheet looks."""

    resolution: int = Field(512, ge=64, le=2048, description="side of the prepared crop joints are scored in, pixels")
    margin: float = Field(0.05, ge=0.0, le=1.0, description="crop padding, fraction of the character's longer side")
    sheet_per_kind: int = Field(3, ge=0, le=20, description="synthetic photos per kind on the contact sheet, count")
    thumb: int = Field(200, ge=64, le=512, description="side of one contact-sheet picture, pixels")


def score_case(rgb: np.ndarray, truth: np.ndarray, joints: np.ndarray, paper: np.ndarray | None,
               p: EvalPrepareParams) -> tuple[dict[str, Any], np.ndarray]:
    """Score one (H, W, 3) photo against its (H, W) bool true mask and (16, 2) joints; `paper`: (H, W)
    bool known paper (None: measured from the photo). Returns the scores and a (T, T, 3) picture."""
    import numpy as np

    from spinup.errors import InputError
    from tasks.common.raster import resize_mask
    from tasks.common.scores import iou
    from tasks.common.shipped import shipped
    from tasks.evaluation.joint_scores import mean_error, pck
    from tasks.evaluation.prepare_scores import paper_pixels, paper_ring_share
    from tasks.image.ink import snap_edge
    from tasks.image.keypoint_net import estimate
    from tasks.image.prepare import PrepareParams, choose_mask, prepare_arrays
    from tasks.image.segment import shrink

    work = PrepareParams().seg_work_size
    small = shrink(rgb, work)
    ts = resize_mask(truth, small.shape[:2])
    paper_s = paper_pixels(small, ts) if paper is None else resize_mask(paper, small.shape[:2])
    row: dict[str, Any] = {}
    masks = {}
    for m in SEG_METHODS:
        t0 = time.perf_counter()
        try:
            got = choose_mask(rgb, None, None, PrepareParams(seg_method=m))
            masks[m], row[f"{m}_characters"] = got.mask, got.seen
            if m == "auto":
                row["auto_choice"] = got.method
        except InputError as e:  # auto refused every candidate: scored as an empty mask
            masks[m], row[f"{m}_characters"], row[f"{m}_error"] = np.zeros(rgb.shape[:2], bool), 0, str(e)
        row[f"{m}_seconds"] = round(time.perf_counter() - t0, 4)
        ms = resize_mask(masks[m], small.shape[:2])
        row[f"{m}_iou"] = round(iou(ms, ts), 5)
        row[f"{m}_ring"] = round(paper_ring_share(ms, paper_s), 5)
    row["truth_ring"] = round(paper_ring_share(ts, paper_s), 5)
    if paper is None:  # a given mask may run on the paper: also score against it snapped to the ink's edge
        tight = snap_edge(small.min(axis=2), ts, reach=3)
        for m in SEG_METHODS:
            row[f"{m}_iou_tight"] = round(iou(resize_mask(masks[m], small.shape[:2]), tight), 5)
    try:
        prep = prepare_arrays(rgb, masks["auto"], None, p.resolution, p.margin, "skeleton")
    except InputError:
        for j in JOINT_METHODS:
            row[f"{j}_pck"], row[f"{j}_px"] = 0.0, float(p.resolution)
        return row, np.full((p.thumb, p.thumb, 3), 255, np.uint8)
    gt = prep.crop.apply(joints)
    rows = np.flatnonzero(truth.any(axis=1))
    height = float(rows[-1] - rows[0] + 1) * prep.crop.scale
    found = {"skeleton": prep.joints, "net": estimate(prep.drawing, prep.mask, "net", shipped("keypoints.pt"))[0]}
    for j in JOINT_METHODS:
        row[f"{j}_pck"] = round(pck(found[j], gt, height), 5)
        row[f"{j}_px"] = round(mean_error(found[j], gt), 3)
    return row, picture(prep, gt, found["net"], p.thumb)


def picture(prep, truth_joints: np.ndarray, joints: np.ndarray, side: int) -> np.ndarray:
    """Draw the prepared crop with its mask outline, the network's skeleton and the true joints (green)."""
    import cv2

    from tasks.common.joints import draw_skeleton
    from tasks.common.raster import draw_outline

    r = max(2, prep.drawing.shape[0] // 128)
    img = draw_skeleton(draw_outline(prep.drawing, prep.mask, (255, 150, 0), 2), joints, r)
    for x, y in truth_joints:
        cv2.drawMarker(img, (int(round(x)), int(round(y))), (0, 170, 0), cv2.MARKER_CROSS, 4 * r, 2)
    return cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)


def summarise(rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Pool per-photo scores: median and worst IoU, mean paper ring, mean PCK and error per method."""
    import numpy as np

    out: dict[str, Any] = {"count": len(rows)}
    for m in SEG_METHODS:
        v = np.array([r[f"{m}_iou"] for r in rows])
        out[f"{m}_iou_median"], out[f"{m}_iou_min"] = round(float(np.median(v)), 4), round(float(v.min()), 4)
        out[f"{m}_ring"] = round(float(np.mean([r[f"{m}_ring"] for r in rows])), 4)
        out[f"{m}_seconds"] = round(float(np.mean([r[f"{m}_seconds"] for r in rows])), 3)
    for j in JOINT_METHODS:
        out[f"{j}_pck"] = round(float(np.mean([r[f"{j}_pck"] for r in rows])), 4)
        out[f"{j}_px"] = round(float(np.mean([r[f"{j}_px"] for r in rows])), 2)
    return out


def read_sample(d: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, str]:
    """Read a synth_photos seed directory: photo, true mask, (16, 2) joints and the drawing kind."""
    import numpy as np

    from tasks.common.joints import JOINT_NAMES
    from tasks.common.raster import read_mask, read_rgba

    rgb, _ = read_rgba(d / "photo.png", "photo.png")
    doc = json.loads((d / "joints.json").read_text())
    return rgb, read_mask(d / "mask.png", "mask.png"), np.array([doc["joints"][n] for n in JOINT_NAMES], float), \
        doc["kind"]


def contact_sheet(pictures: list[tuple[str, np.ndarray]], columns: int = 6) -> np.ndarray:
    """Tile (label, (T, T, 3)) pictures in rows of `columns`, each label written in its corner."""
    import cv2
    import numpy as np

    tiles = []
    for label, img in pictures:
        img = img.copy()
        cv2.putText(img, label, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
        tiles.append(img)
    blank = np.full_like(tiles[0], 255)
    tiles += [blank] * (-len(tiles) % columns)
    return np.concatenate([np.concatenate(tiles[i:i + columns], 1) for i in range(0, len(tiles), columns)], 0)


@task(params=EvalPrepareParams, inputs=("data",), outputs=("metrics.json", "sheet.png"),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless", "torch"))
def eval_prepare(ctx: TaskContext, params: EvalPrepareParams, data: Path) -> None:
    """Score every held-out synthetic photo of `data` (synth_photos outputs); write metrics per kind."""
    from tasks.common.raster import write_png
    from tasks.synth.samples import synth_samples

    seeds = synth_samples(data)
    rows, pics, shown = [], [], {}
    for d in ctx.progress(seeds, label="photos"):
        rgb, truth, joints, kind = read_sample(d)
        row, pic = score_case(rgb, truth, joints, ~truth, params)
        rows.append({"seed": int(d.name), "kind": kind, **row})
        if shown.get(kind, 0) < params.sheet_per_kind:
            shown[kind] = shown.get(kind, 0) + 1
            pics.append((f"{kind} {int(d.name)}", pic))
    kinds = sorted({r["kind"] for r in rows})
    doc = {"all": summarise(rows), "kinds": {k: summarise([r for r in rows if r["kind"] == k]) for k in kinds},
           "rows": rows}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    write_png(ctx.out / "sheet.png", contact_sheet(pics))


@task(params=EvalPrepareParams, inputs=("drawing", "mask", "joints"), outputs=("score.json", "picture.png"),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless", "torch"))
def score_prepare(ctx: TaskContext, params: EvalPrepareParams, drawing: Path, mask: Path, joints: Path) -> None:
    """Score one real drawing against its given mask and char_cfg.yaml joints."""
    from tasks.common.joints import joints_array, read_joints
    from tasks.common.raster import read_mask, read_rgba, write_png

    rgb, _ = read_rgba(drawing, "drawing")
    h, w = rgb.shape[:2]
    truth = read_mask(mask, "mask", (w, h))
    row, pic = score_case(rgb, truth, joints_array(read_joints(joints, (w, h), "joints")), None, params)
    (ctx.out / "score.json").write_text(json.dumps(row, indent=1, sort_keys=True) + "\n", encoding="utf-8")
    write_png(ctx.out / "picture.png", pic)
