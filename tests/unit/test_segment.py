"""Classical segmentation ("ink", issue 11): tight edges, pen-lift gaps, ruled paper, several characters."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.raster import write_png
from tasks.common.scores import iou
from tasks.evaluation.prepare_scores import paper_ring_share
from tasks.image.prepare import PrepareParams, prepare
from tasks.image.segment import segment, segment_flood

PAPER = (236, 232, 224)
INK = (40, 40, 60)


def sheet(h: int = 480, w: int = 640) -> np.ndarray:
    """A sheet of slightly uneven paper: (h, w, 3) uint8."""
    rng = np.random.default_rng(0)
    img = np.empty((h, w, 3), np.float32)
    img[:] = PAPER
    img *= np.linspace(0.85, 1.0, w, dtype=np.float32)[None, :, None]  # a lighting gradient
    img += rng.normal(0, 2.0, img.shape).astype(np.float32)
    return np.clip(img, 0, 255).astype(np.uint8)


def pig_outline(img: np.ndarray, gap_deg: float = 0.0, centre=(320, 240), axes=(150, 90)) -> np.ndarray:
    """Draw an ellipse outline (a gap of `gap_deg` degrees) and a single-stroke tail; return the true mask."""
    cv2.ellipse(img, centre, axes, 0, gap_deg / 2, 360 - gap_deg / 2, INK, 4, cv2.LINE_AA)
    tail = (centre[0] + axes[0] + 1, centre[1]), (centre[0] + axes[0] + 40, centre[1] - 30)
    cv2.line(img, *tail, INK, 3, cv2.LINE_AA)
    truth = np.zeros(img.shape[:2], np.uint8)
    cv2.ellipse(truth, centre, (axes[0] + 2, axes[1] + 2), 0, 0, 360, 1, -1)
    cv2.line(truth, *tail, 1, 3)
    return truth > 0


def test_outline_with_a_pen_lift_gap_is_closed_and_filled() -> None:
    img = sheet()
    truth = pig_outline(img, gap_deg=6.0)  # a gap of about 3 % of the character's size
    seg = segment(img)
    assert iou(seg.mask, truth) > 0.95
    # The tail, one stroke wide, stays attached and inside the mask.
    assert seg.mask[240 - 15, 470 + 20]


def test_mask_edge_is_the_outline_edge_not_the_paper() -> None:
    img = sheet()
    truth = pig_outline(img)
    paper = ~truth
    # The true mask is drawn without anti-aliasing, so half a pixel of the stroke's edge counts as paper.
    assert paper_ring_share(segment(img).mask, paper) < 0.1
    assert paper_ring_share(segment_flood(img).mask, paper) > 0.5


def test_ruled_paper_lines_stay_out() -> None:
    img = sheet()
    for y in range(20, 480, 28):
        cv2.line(img, (0, y), (639, y + 6), (170, 185, 215), 1, cv2.LINE_AA)
    cv2.ellipse(img, (320, 240), (120, 80), 0, 0, 360, (60, 140, 60), -1, cv2.LINE_AA)
    cv2.ellipse(img, (320, 240), (120, 80), 0, 0, 360, INK, 3, cv2.LINE_AA)
    truth = np.zeros((480, 640), np.uint8)
    cv2.ellipse(truth, (320, 240), (121, 81), 0, 0, 360, 1, -1)
    assert iou(segment(img).mask, truth > 0) > 0.95


def test_several_characters_keep_the_largest_and_warn(tmp_path: Path) -> None:
    img = sheet(480, 800)
    cv2.circle(img, (250, 240), 130, (200, 90, 60), -1, cv2.LINE_AA)
    cv2.circle(img, (650, 240), 70, (60, 90, 200), -1, cv2.LINE_AA)
    seg = segment(img)
    assert seg.characters == 2 and seg.mask[240, 250] and not seg.mask[240, 650]
    write_png(tmp_path / "photo.png", img)
    events: list[dict] = []
    out = tmp_path / "out"
    out.mkdir()
    prepare(TaskContext(out=out, task="prepare", target="two", emit=events.append), PrepareParams(),
            drawing=tmp_path / "photo.png")
    assert json.loads((out / "joints.json").read_text())["characters_seen"] == 2
    warn = [e for e in events if e["event"] == "warning"]
    assert len(warn) == 1 and "2 characters" in warn[0]["message"] and "largest" in warn[0]["message"]


def run_prepare_on(tmp_path: Path, img: np.ndarray) -> None:
    write_png(tmp_path / "photo.png", img)
    (tmp_path / "out").mkdir(exist_ok=True)
    prepare(TaskContext(out=tmp_path / "out"), PrepareParams(), drawing=tmp_path / "photo.png")


@pytest.mark.parametrize("case", ["blank", "specks", "texture", "touching"])
def test_photos_without_a_drawing_get_one_line_errors(tmp_path: Path, case: str) -> None:
    img = sheet()
    rng = np.random.default_rng(1)
    if case == "specks":
        for x, y in rng.integers(20, 460, (6, 2)):
            cv2.circle(img, (int(x), int(y)), 1, INK, -1)
    elif case == "texture":  # a photo of a patterned surface, not of a drawing
        img = (rng.random((60, 80, 3)) * 255).astype(np.uint8).repeat(8, 0).repeat(8, 1)
    elif case == "touching":  # the paper cut off: the character runs off every border
        cv2.ellipse(img, (320, 240), (200, 150), 0, 0, 360, (200, 90, 60), -1)
        cv2.line(img, (0, 240), (639, 240), (200, 90, 60), 30)
        cv2.line(img, (320, 0), (320, 479), (200, 90, 60), 30)
    with pytest.raises(InputError) as e:
        run_prepare_on(tmp_path, img)
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("drawing: ") and "expected" in msg
