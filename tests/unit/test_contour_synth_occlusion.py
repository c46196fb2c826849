"""Issue 12, occlusion fine-tune: what the synthetic contour data lacked next to the real drawings —
occlusion contours inside the silhouette (a forearm across the body, a leg over the other),
sketchy re-traced outlines, colouring past the outline — each off by default and labelled by the
paper's rule (a line that closes a part's outline or separates overlapping parts is contour)."""

from __future__ import annotations

import dataclasses

import cv2
import numpy as np


def _view(spec: dict, res: int = 256):
    from tasks.synth.biped_model import primitives
    from tasks.synth.contour_strokes import contour_lines
    from tasks.synth.sdf_render import render

    prims = primitives(spec)
    view = render(prims, res, 0.05)
    names = {int(q.part): q.name for q in prims}
    return view, contour_lines(view.depth, view.normal, view.part, view.silhouette), names


def _crossed(seed: int = 3) -> dict:
    from tasks.synth.biped_spec import sample_character

    spec = dict(sample_character(seed), limb_style="normal", torso_shape="round", torso_w=0.18, arm_r=0.035,
                skirt="none", hands="ball")
    spec["arm_cross"] = [[1.0, 0.9, 0.5], [0.0, 0.0, 0.0]]
    spec["leg_cross"] = [1.0, 1.5]
    return spec


def test_occlusion_off_leaves_the_spec_and_on_sets_a_pose() -> None:
    from tasks.synth.biped_spec import sample_character, sample_occlusion

    spec = sample_character(11)
    assert sample_occlusion(spec, np.random.default_rng(0), 0.0) == spec
    posed = [sample_occlusion(spec, np.random.default_rng(k), 1.0) for k in range(20)]
    assert all("arm_cross" in p and "leg_cross" in p for p in posed)
    assert any(a[0] for p in posed for a in p["arm_cross"]) and any(p["leg_cross"][1] for p in posed)


def test_a_forearm_across_the_body_is_an_occlusion_contour_inside_the_silhouette() -> None:
    from tasks.synth.biped_model import skeleton

    spec = _crossed()
    j = skeleton(spec)
    # the right hand (viewer's left) ends past the body's middle and in front of the torso
    assert j["right_hand"][0] > j["root"][0] and j["right_hand"][2] > spec["torso_w"]
    view, edges, names = _view(spec)
    torso = np.isin(view.part, [i for i, n in names.items() if n == "torso"])
    arm = np.isin(view.part, [i for i, n in names.items() if n == "right_arm"])
    # the arm covers part of the torso, and where they meet the line is drawn: an occlusion contour
    # deep inside the silhouette, on the arm's (the occluder's) side
    deep = cv2.distanceTransform(view.silhouette.astype(np.uint8), cv2.DIST_L2, 5) > 6
    meet = arm & (cv2.dilate(torso.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    assert meet.sum() > 20 and (edges & meet & deep).sum() > 0.5 * (meet & deep).sum() > 10
    # the same character in its plain pose has no such line there
    plain = dict(spec, arm_cross=[[0.0] * 3] * 2, leg_cross=[0.0, 0.0])
    _, edges0, _ = _view(plain)
    assert (edges0 & meet & deep).sum() < 0.2 * (edges & meet & deep).sum()


def test_crossed_leg_passes_in_front_of_the_other() -> None:
    from tasks.synth.biped_model import skeleton

    j = skeleton(_crossed())
    # leg_cross side 1 = the left leg (x > 0): its foot lands past the right foot, in front of it
    assert j["left_foot"][0] < j["right_foot"][0] + 0.02 and j["left_foot"][2] > 0.05 and j["right_foot"][2] == 0


def test_sketchy_and_spill_draw_nothing_extra_when_off() -> None:
    from tasks.synth.contour_strokes import _sample_single, sample_style

    a = sample_style(np.random.default_rng(4), 512)
    b = _sample_single(np.random.default_rng(4), 1.0)
    assert a == b and a.passes == 1 and a.spill == 0 and set(a.meta()) == set(b.meta())
    assert "passes" not in a.meta() and "spill" not in a.meta()
    styles = [sample_style(np.random.default_rng(k), 512, sketchy=1.0, spill=1.0) for k in range(10)]
    assert all(2 <= s.passes <= 3 and 0 < s.sketch <= 7 and 2 <= s.spill <= 10 for s in styles)


def _sheet(style_kw: dict, seed: int = 3):
    from tasks.synth.contour_strokes import sample_style, stroke_sheet

    spec = _crossed(seed)
    view, edges, _ = _view(spec)
    base = dataclasses.replace(sample_style(np.random.default_rng(1), 256), gaps=0.0, width=2.0, **style_kw)
    return view, edges, stroke_sheet(view.albedo, view.silhouette, edges, np.random.default_rng(2), base)


def test_retraced_outline_is_wider_and_all_contour() -> None:
    from tasks.synth.contour_strokes import sample_style

    view, edges, one = _sheet({})
    _, _, three = _sheet({"passes": 3, "sketch": 4.0})
    foot1, foot3 = one.mask & ~view.silhouette | one.contour, three.mask & ~view.silhouette | three.contour
    assert three.contour.sum() > 1.3 * one.contour.sum()
    # no pen lines: every stroke pixel is contour, the strays included, and they stay near the line
    near = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5)
    # (displacements are unit-variance noise times sketch + wobble: 95 % lie within two of them)
    wobble = dataclasses.replace(sample_style(np.random.default_rng(1), 256)).wobble
    assert foot3.sum() >= foot1.sum() and np.quantile(near[three.contour], 0.95) < 2 * (4.0 + wobble) + 2.0


def test_spilt_colouring_puts_the_outline_inside_the_mask() -> None:
    view, edges, plain = _sheet({"fill": "flat"})
    _, _, spilt = _sheet({"fill": "flat", "spill": 8.0, "underfill": 0.0})
    out = spilt.mask & ~plain.mask
    assert out.sum() > 200
    dist = cv2.distanceTransform((~view.silhouette).astype(np.uint8), cv2.DIST_L2, 5)
    assert dist[out].max() <= 8.0 + 1.5
    # the spilt band is coloured (the parts' albedo), not paper, and never labelled contour
    assert not (spilt.contour & out & (dist > 4)).any()
    paper = np.median(spilt.clean[~spilt.mask].reshape(-1, 3), 0)
    assert np.abs(spilt.clean[out].astype(float) - paper).sum(1).mean() > 10
