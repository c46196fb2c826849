"""Score the stylisation on held-out views against synthetic ground truth (`spinup eval style --novel`).

score_style_novel (per character): every rendered view's flat F, F + plain dark edges and stylised O
are aligned to the generator's view of the same azimuth and pose (a similarity fitted between the
render's mask and the view's silhouette, tasks.evaluation.novel_scores) and scored against the
view's drawing inside its mask: PSNR/SSIM/L1 and the stroke F1 of dark pixels against the
generator's contour strokes (contour.png). eval_style_novel pools them: per view, mean over seeds.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Field, Params, TaskContext, task

if TYPE_CHECKING:
    import numpy as np

METHODS = ("plain", "dark_edges", "stylized")  # F, F + dark edges, O
VIEWS = ("az045", "az090", "az180", "pose_arms_up", "pose_step")


class ScoreNovelParams(Params):
    """Which views came in (in the order of the `frames` and `stylized` lists) and how they are scored."""

    views: tuple[str, ...] = Field(VIEWS, min_length=1, description="synth_bipeds view names, one per frames entry")
    tol: float = Field(2.0, gt=0, le=16, description="stroke pixels match within this distance, pixels of the view")
    thumb: int = Field(96, ge=32, le=512, description="side of a contact-sheet cell, pixels")


def _read_rgb(path: Path) -> np.ndarray:
    from tasks.common.raster import composite_over_white, read_rgba

    rgb, alpha = read_rgba(path, path.name)
    return rgb if alpha is None else composite_over_white(rgb, alpha)


def _thumb(img: np.ndarray, side: int) -> np.ndarray:
    import cv2

    return cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)


def score_view(view: Path, frames: Path, stylized: Path, tol: float) -> tuple[dict, list[np.ndarray]]:
    """Score one view; return its scores and the (R, R, 3) uint8 target, F, F + edges, O in the view's frame."""
    from tasks.common.frames import on_white, read_frame
    from tasks.common.raster import read_mask
    from tasks.common.scores import iou
    from tasks.evaluation.novel_scores import STROKE_WINDOW, fit_similarity, stroke_f1, stroke_pixels, view_scores, warp
    from tasks.evaluation.style_scores import dark_edges, false_ink

    target = _read_rgb(view / "drawing.png")
    tmask, sil = read_mask(view / "mask.png", "view mask"), read_mask(view / "silhouette.png", "view silhouette")
    strokes = read_mask(view / "contour.png", "view contour")
    f = read_frame(frames, 0)
    if not f.mask.any():
        raise InputError(f"frames: the render of view {view.name} is empty; expected the character in view")
    flat = on_white(f)
    images = {"plain": flat, "dark_edges": dark_edges(flat, f.edge),
              "stylized": _read_rgb(Path(stylized) / "frames" / "0000_stylized.png")}
    sim = fit_similarity(f.mask, sil)
    shape = sil.shape
    window = max(3, round(STROKE_WINDOW * shape[0] / 256)) | 1
    warped = {k: warp(v, sim, shape) for k, v in images.items()}
    doc = {k: {**view_scores(v, target, tmask, strokes, tol, window),
               "false_ink": false_ink(images[k], flat, f.edge, f.mask)} for k, v in warped.items()}
    doc["alignment"] = {"mask_iou": round(iou(warp(f.mask, sim, shape), sil), 4), "scale": round(sim.scale, 5)}
    doc["stroke_ceiling"] = stroke_f1(stroke_pixels(target, tmask, window), strokes, tol)  # the detector on the target
    return doc, [target] + [warped[k] for k in METHODS]


@task(params=ScoreNovelParams, inputs=("seed", "frames", "stylized"), outputs=("scores.json", "row.png"),
      libraries=("numpy", "scipy", "scikit-image", "opencv-contrib-python-headless"))
def score_style_novel(ctx: TaskContext, params: ScoreNovelParams, seed: Path, frames: Path, stylized: Path) -> None:
    """Score every view of one character; write scores.json and its contact-sheet row (target | F | F+edges | O)."""
    import numpy as np

    from tasks.common.raster import write_png

    n = len(params.views)
    runs = [sorted(Path(d).iterdir(), key=lambda p: int(p.name)) for d in (frames, stylized)]
    if any(len(r) != n for r in runs):
        raise InputError(f"score_style_novel: {len(runs[0])} renders and {len(runs[1])} stylisations for {n} views; "
                         "expected one of each per view")
    views, cells = {}, []
    for name, fr, st in zip(params.views, *runs):
        views[name], imgs = score_view(Path(seed) / "views" / name, fr, st, params.tol)
        cells += [_thumb(i, params.thumb) for i in imgs] + [np.full((params.thumb, 4, 3), 255, np.uint8)]
    (ctx.out / "scores.json").write_text(json.dumps({"views": views}, indent=1) + "\n", encoding="utf-8")
    write_png(ctx.out / "row.png", np.concatenate(cells, 1))


class EvalNovelParams(Params):
    """How many characters the contact sheet shows."""

    sheet_rows: int = Field(3, ge=1, le=64, description="characters on the contact sheet (the first ones), count")


def pool(docs: list[dict]) -> dict:
    """Mean over characters of every score, per view and method (NaNs skipped; inf stays inf)."""
    import numpy as np

    views = list(docs[0]["views"])
    out: dict = {}
    for v in views:
        out[v] = {}
        for m in (*METHODS, "alignment", "stroke_ceiling"):
            keys = docs[0]["views"][v][m].keys()
            out[v][m] = {k: round(float(np.nanmean([d["views"][v][m][k] for d in docs])), 4) for k in keys}
    return out


def header(views: list[str], thumb: int) -> np.ndarray:
    """A white strip naming each view's four cells; (20, W, 3) uint8."""
    import cv2
    import numpy as np

    strip = np.full((20, len(views) * (4 * thumb + 4), 3), 255, np.uint8)
    for i, v in enumerate(views):
        x = i * (4 * thumb + 4)
        cv2.putText(strip, f"{v}: target | F | F+edges | O", (x + 3, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.38,
                    (30, 30, 30), 1, cv2.LINE_AA)
    return strip


@task(params=EvalNovelParams, inputs=("scores",), outputs=("metrics.json", "sheet.png"),
      libraries=("numpy", "opencv-contrib-python-headless"))
def eval_style_novel(ctx: TaskContext, params: EvalNovelParams, scores: Path) -> None:
    """Pool the characters' novel-view scores (scores/0, scores/1, ... from score_style_novel); write the sheet."""
    import numpy as np

    from tasks.common.raster import read_rgba, write_png

    dirs = sorted(Path(scores).iterdir(), key=lambda p: int(p.name))
    docs = [json.loads((d / "scores.json").read_text(encoding="utf-8")) for d in dirs]
    if not docs:
        raise InputError("eval_style_novel: no characters scored; expected at least one score_style_novel output")
    views = list(docs[0]["views"])
    doc = {"count": len(docs), "views": views, "mean": pool(docs), "per_character": docs,
           "methods": {"plain": "F", "dark_edges": "F + dark edges", "stylized": "O"}}
    (ctx.out / "metrics.json").write_text(json.dumps(doc, indent=1, allow_nan=True) + "\n", encoding="utf-8")
    rows = [read_rgba(d / "row.png", "row.png")[0] for d in dirs[: params.sheet_rows]]
    thumb = rows[0].shape[0]
    gap = np.full((4, rows[0].shape[1], 3), 255, np.uint8)
    body = [x for r in rows for x in (r, gap)]
    write_png(ctx.out / "sheet.png", np.concatenate([header(views, thumb)[:, : rows[0].shape[1]], *body], 0))
    if any(math.isnan(doc["mean"][v]["stylized"]["psnr"]) for v in views):
        ctx.warn("eval_style_novel: a view scored NaN (an empty target mask)")
