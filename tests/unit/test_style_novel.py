"""The novel-view style scores (tasks.evaluation.novel_scores): known answers, tolerance, alignment."""

from __future__ import annotations

import math

import numpy as np
import pytest

from tasks.common.scores import iou
from tasks.evaluation.novel_scores import Similarity, fit_similarity, stroke_f1, stroke_pixels, view_scores, warp
from tasks.evaluation.style_scores import dark_edges


def _figure(r: int = 128) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A light two-colour blob with a dark 1-px outline: (r, r, 3) drawing, (r, r) mask, (r, r) strokes."""
    import cv2

    yy, xx = np.mgrid[0:r, 0:r] * (128 / r)
    mask = ((xx - 64) ** 2 / 30 ** 2 + (yy - 60) ** 2 / 45 ** 2) <= 1
    mask |= (abs(xx - 64) < 4) & (yy > 90) & (yy < 120)  # a leg
    img = np.full((r, r, 3), 250, np.uint8)
    img[mask] = (230, 180, 120)
    img[mask & (yy > 60)] = (240, 150, 60)
    edge = mask & ~(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    img[edge] = (20, 20, 20)
    return img, mask, edge


def test_a_perfect_prediction_scores_infinite_psnr_ssim_1_f1_1():
    img, mask, strokes = _figure()
    s = view_scores(img, img, mask, strokes)
    assert s["psnr"] == math.inf and s["ssim"] == pytest.approx(1.0) and s["l1"] == 0
    assert s["stroke_f1"] == 1.0 and s["stroke_precision"] == 1.0 and s["stroke_recall"] == 1.0


def test_the_dark_pixel_detector_finds_the_outline_and_not_the_colour_boundary():
    img, mask, strokes = _figure()
    found = stroke_pixels(img, mask)
    assert stroke_f1(found, strokes, tol=0.5)["f1"] > 0.95  # the orange/peach boundary is no stroke


@pytest.mark.parametrize("shift, matched", [(1, True), (2, True), (-2, True), (3, False), (-4, False)])
@pytest.mark.parametrize("axis", [0, 1])
def test_a_stroke_matches_within_2_px_and_not_beyond(shift, matched, axis):
    truth = np.zeros((64, 64), bool)
    if axis == 0:
        truth[32, 10:54] = True  # a horizontal line, moved up or down
    else:
        truth[10:54, 32] = True  # a vertical line, moved sideways
    s = stroke_f1(np.roll(truth, shift, axis=axis), truth, tol=2.0)
    assert s["f1"] == (1.0 if matched else 0.0), s


def test_a_diagonal_shift_matches_within_the_euclidean_radius():
    truth = np.zeros((64, 64), bool)
    truth[32, 32] = truth[10, 50] = True
    assert stroke_f1(np.roll(truth, (1, 1), axis=(0, 1)), truth)["f1"] == 1.0  # 1.41 px
    assert stroke_f1(np.roll(truth, (2, 2), axis=(0, 1)), truth)["f1"] == 0.0  # 2.83 px


def test_empty_stroke_maps():
    empty = np.zeros((8, 8), bool)
    some = empty.copy()
    some[4, 4] = True
    assert stroke_f1(empty, empty)["f1"] == 1.0
    assert stroke_f1(some, empty)["f1"] == 0.0 and stroke_f1(empty, some)["f1"] == 0.0


@pytest.mark.parametrize("scale", [0.8, 1.3])
def test_a_scaled_and_shifted_mask_is_recovered(scale):
    _, mask, _ = _figure(256)
    truth = Similarity(scale, (128.0, 120.0), (171.3, 188.6))
    moved = warp(mask, truth, (380, 340))  # the same silhouette, framed another way on another canvas
    sim = fit_similarity(mask, moved)
    assert sim.scale == pytest.approx(scale, rel=0.02)
    assert iou(warp(mask, sim, moved.shape), moved) > 0.98
    back = fit_similarity(moved, mask)
    assert iou(warp(moved, back, mask.shape), mask) > 0.98


def test_warp_keeps_colours_and_fills_white():
    img, mask, _ = _figure()
    out = warp(img, Similarity(1.0, (0.0, 0.0), (10.0, 0.0)), img.shape[:2])
    assert (out[:, :10] == 255).all() and (out[:, 10:] == img[:, :-10]).all()


def test_dark_edges_is_the_rest_scores_baseline():
    color = np.full((8, 8, 3), 200, np.uint8)
    edge = np.zeros((8, 8), bool)
    edge[3, 3] = True
    out = dark_edges(color, edge)
    assert (out[3:5, 3:5] == 30).all() and (out[0, 0] == 200).all() and int((out[..., 0] == 30).sum()) == 4


def test_fit_similarity_refuses_an_empty_mask():
    with pytest.raises(ValueError):
        fit_similarity(np.zeros((4, 4), bool), np.ones((4, 4), bool))
