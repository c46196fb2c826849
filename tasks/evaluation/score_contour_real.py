"""Score contour detection and removal on a real drawing against hand-made labels (issue 12).

The labels (tests/fixtures/contour_labels/, made by its make_labels.py in the prepared 512² frame):
M_c by hand, every ink pixel, and the face ink (the not-contour ink inside hand-drawn face boxes).
Scores: pixel precision / recall / F1 / IoU of the detected M_c against the label (inside the mask);
face ink kept = share of the face-ink pixels left out of M_inpaint (not inpainted away); ink
removed = share of the label's contour ink that was inpainted. The overlay shows drawing | detected
M_c (magenta) | ink kept (green) vs removed (red) | the inpainted drawing.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING

from spinup.errors import InputError
from spinup.task import Params, TaskContext, task
from tasks.common.raster import draw_outline, read_gray, read_prepared, read_rgba, write_png

if TYPE_CHECKING:
    import numpy as np

KEPT, REMOVED = (0, 170, 60), (230, 30, 30)


class ScoreContourRealParams(Params):
    """No settings: the labels fix what is measured."""


def _label(path: Path, what: str, shape: tuple[int, int]) -> np.ndarray:
    gray = read_gray(path, what)
    if gray.shape != shape:
        raise InputError(f"{what}: label is {gray.shape[1]}x{gray.shape[0]} but the prepared drawing is "
                         f"{shape[1]}x{shape[0]}; expected labels made in the prepared frame")
    return gray > 127


def kept_removed(rgb: np.ndarray, ink: np.ndarray, m_in: np.ndarray) -> np.ndarray:
    """Paint ink pixels kept (green) and removed by inpainting (red) over a faded copy of the drawing."""
    import numpy as np

    out = (rgb.astype(np.float32) * 0.35 + 165).astype(np.uint8)
    out[ink & ~m_in] = KEPT
    out[ink & m_in] = REMOVED
    return out


def real_scores(pred: np.ndarray, m_in: np.ndarray, mask: np.ndarray, truth: np.ndarray, face: np.ndarray
                ) -> dict[str, float]:
    """Detection P/R/F1/IoU of `pred` vs `truth` inside `mask`, face ink kept, contour ink removed."""
    from tasks.common.scores import confusion, scores

    tp, fp, fn = confusion(pred & mask, truth & mask)
    doc = scores(tp, fp, fn)
    doc["face_kept"] = float((face & ~m_in).sum() / face.sum()) if face.any() else 1.0
    doc["contour_removed"] = float((truth & m_in).sum() / truth.sum()) if truth.any() else 1.0
    doc["counts"] = {"tp": tp, "fp": fp, "fn": fn, "face_ink": int(face.sum())}
    return doc


@task(
    params=ScoreContourRealParams,
    inputs=("prepared", "contour", "inpainted", "label", "ink", "face"),
    outputs=("score.json", "overlay.png"),
    libraries=("numpy", "opencv-contrib-python-headless"),
)
def score_contour_real(ctx: TaskContext, params: ScoreContourRealParams, prepared: Path, contour: Path,
                       inpainted: Path, label: Path, ink: Path, face: Path) -> None:
    """Write score.json (detection and removal against the hand labels) and the kept/removed overlay."""
    import numpy as np

    rgb, mask = read_prepared(prepared)
    shape = mask.shape
    pred = _label(Path(contour) / "contour_mask.png", "contour/contour_mask.png", shape)
    m_in = _label(Path(inpainted) / "inpaint_mask.png", "inpainted/inpaint_mask.png", shape) & mask
    result = read_rgba(Path(inpainted) / "inpainted.png", "inpainted/inpainted.png")[0]
    truth, all_ink, face_ink = (_label(Path(p), w, shape) for p, w in ((label, "label"), (ink, "ink"), (face, "face")))
    doc = real_scores(pred, m_in, mask, truth, face_ink)
    (ctx.out / "score.json").write_text(json.dumps(doc, indent=2, sort_keys=True) + "\n")
    shown = rgb.copy()
    shown[pred & mask] = (255, 0, 255)
    panels = [rgb, draw_outline(shown, mask, (0, 160, 255), 1), kept_removed(rgb, all_ink, m_in), result]
    write_png(ctx.out / "overlay.png", np.concatenate(panels, axis=1))
