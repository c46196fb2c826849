"""The outline gate (tasks.style.outline_stroke): the drawing's stroke is measured, drawn where the nets left
it out, kept where they drew it, and dark paint on the body's back half far from any edge is taken back."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from tasks.evaluation.style_scores import false_ink
from tasks.style.outline_stroke import lay_stroke, luminance, measure_stroke, remove_false_ink

R = 128
INK = (40, 30, 120)  # a dark blue pen


def _gate(o, o1, edge, mask, rest_z, stroke, strength):
    """What stylize does to a frame (without its box): false ink taken back, then the stroke laid."""
    return lay_stroke(remove_false_ink(o, o1, edge, mask, rest_z, stroke), edge, mask, stroke, strength)


def _disc(r: int = 40) -> np.ndarray:
    yy, xx = np.mgrid[0:R, 0:R]
    return (xx - 64) ** 2 + (yy - 64) ** 2 <= r * r


def _edge(mask: np.ndarray) -> np.ndarray:
    """G_edge as the render makes it: the mask's boundary, one pixel on either side."""
    m = mask.astype(np.uint8)
    return (cv2.dilate(m, np.ones((3, 3), np.uint8)) - cv2.erode(m, np.ones((3, 3), np.uint8))) > 0


def _drawing(mask: np.ndarray, width: int, inset: int) -> np.ndarray:
    """A peach body on paper with a `width`-px outline whose outer side lies `inset` px inside the mask."""
    img = np.full((R, R, 3), 245, np.uint8)
    img[mask] = (235, 190, 150)
    inner = cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=inset) > 0
    core = cv2.erode(inner.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=width) > 0
    img[inner & ~core] = INK
    return img


@pytest.mark.parametrize("width,inset", [(2, 0), (3, 2), (5, 1)])
def test_the_stroke_is_measured_in_the_pens_colour_width_and_place(width, inset):
    mask = _disc()
    doc = measure_stroke(_drawing(mask, width, inset), _edge(mask), mask, 2.0)
    assert doc["found"]
    assert np.abs(np.subtract(doc["colour"], INK)).max() <= 6
    assert doc["width"] == pytest.approx(width, abs=1.6)
    assert doc["offset"] == pytest.approx(inset + width / 2, abs=1.3)
    assert doc["darkness"] > 100


def test_no_stroke_along_the_outline_is_said_and_nothing_is_drawn():
    mask = _disc()
    img = np.full((R, R, 3), 245, np.uint8)
    img[mask] = (235, 190, 150)
    doc = measure_stroke(img, _edge(mask), mask, 2.0)
    assert not doc["found"]
    o = img.copy()
    rest_z = np.full((R, R), 0.6, np.float32)
    out, alpha = _gate(o, o, _edge(mask), mask, rest_z, doc, 1.0)
    assert np.array_equal(out, o) and np.array_equal(alpha > 0, mask)


def test_a_missing_outline_is_drawn_half_beyond_the_silhouette_and_the_alpha_grows_with_it():
    mask = _disc()
    stroke = {"found": True, "colour": list(INK), "width": 3.0, "offset": 0.0, "darkness": 150.0}
    body = np.full((R, R, 3), 245, np.uint8)
    body[mask] = (235, 190, 150)  # the nets painted no outline at all
    rest_z = np.full((R, R), 0.6, np.float32)
    out, alpha = _gate(body, body, _edge(mask), mask, rest_z, stroke, 1.0)
    ring_out = (cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0) & ~mask
    ring_in = mask & ~(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    assert luminance(out[ring_in]).mean() < 90 and luminance(out[ring_out]).mean() < 110
    assert (alpha[ring_out] > 128).mean() > 0.9  # the outer half is drawn, not cut by the mask
    centre = _disc(30)
    assert np.array_equal(out[centre], body[centre])  # nothing inside the body changes


def test_the_nets_own_stroke_is_kept_where_they_drew_it():
    mask = _disc()
    drawn = _drawing(mask, 2, 2)  # the nets drew the outline 2 px inside, as the drawing has it
    stroke = measure_stroke(drawn, _edge(mask), mask, 2.0)
    rest_z = np.full((R, R), 0.6, np.float32)
    out, _ = _gate(drawn, drawn, _edge(mask), mask, rest_z, stroke, 1.0)
    inside = mask & ~(cv2.erode(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=1) > 0)
    # no second line on the silhouette: its inner ring keeps the body colour it had
    assert np.abs(out[inside].astype(int) - drawn[inside].astype(int)).mean() < 25


def test_dark_paint_far_from_edges_goes_on_the_back_half_only():
    mask = _disc()
    o1 = np.full((R, R, 3), 245, np.uint8)
    o1[mask] = (235, 190, 150)
    o = o1.copy()
    blot = _disc(8)
    o[blot] = INK  # a blotch in the middle of the body, far from every edge
    stroke = {"found": True, "colour": list(INK), "width": 2.0, "offset": 0.0, "darkness": 150.0}
    front, back = np.full((R, R), 0.6, np.float32), np.full((R, R), 0.4, np.float32)
    kept, _ = _gate(o, o1, _edge(mask), mask, front, stroke, 1.0)
    gone, _ = _gate(o, o1, _edge(mask), mask, back, stroke, 1.0)
    assert np.array_equal(kept[blot], o[blot])  # the front is the drawing's own side: its lines stay
    assert np.abs(gone[blot].astype(int) - o1[blot].astype(int)).max() <= 1
    assert false_ink(o, o1, _edge(mask), mask) == pytest.approx(blot.sum() / mask.sum(), abs=1e-4)
    assert false_ink(gone, o1, _edge(mask), mask) == 0.0


def test_the_gate_on_its_box_is_the_gate_on_the_whole_frame():
    from tasks.style.outline_stroke import box, lay_stroke, remove_false_ink

    big = np.zeros((200, 240), bool)
    big[40:168, 70:198] = _disc()  # the character away from the frame's middle
    rng = np.random.default_rng(0)
    o = rng.integers(0, 256, (200, 240, 3)).astype(np.uint8)
    o1 = rng.integers(0, 256, (200, 240, 3)).astype(np.uint8)
    rest_z = rng.uniform(0.4, 0.6, (200, 240)).astype(np.float32)
    edge = _edge(big)
    stroke = {"found": True, "colour": list(INK), "width": 3.0, "offset": 1.0, "darkness": 150.0}
    full = remove_false_ink(o, o1, edge, big, rest_z, stroke)
    full_rgb, full_alpha = lay_stroke(full, edge, big, stroke, 0.5)
    win = box(big, edge, stroke)
    part = o.copy()
    part[win] = remove_false_ink(o[win], o1[win], edge[win], big[win], rest_z[win], stroke)
    alpha = big.astype(np.uint8) * 255
    part[win], alpha[win] = lay_stroke(part[win], edge[win], big[win], stroke, 0.5)
    assert np.array_equal(part, full_rgb) and np.array_equal(alpha, full_alpha)
