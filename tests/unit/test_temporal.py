"""Temporal stabilisation (issue 14): blending follows the surface, never the screen or the other side."""

from __future__ import annotations

import numpy as np

from tasks.common.frames import Frame, rest_points
from tasks.style.temporal import lendable, stabilise

R = 48


def _frame(shift: int = 0, z: float = 0.6) -> Frame:
    """A square patch of surface seen with a screen shift of `shift` pixels; rest_z = `z` everywhere."""
    mask = np.zeros((R, R), bool)
    mask[10:38, 10 + shift:38 + shift] = True
    yy, xx = np.mgrid[0:R, 0:R].astype(np.float32)
    pos = np.dstack([(xx - shift) / R, yy / R]) * mask[..., None]
    edge = np.zeros((R, R), bool)
    return Frame(np.zeros((R, R, 3), np.uint8), mask, pos.astype(np.float32), edge, mask.astype(np.float32),
                 np.where(mask, z, 0).astype(np.float32))


def _run(frames, outs, weight, band=0):
    memory, res = None, []
    for f, o in zip(frames, outs):
        s, memory = stabilise(o, rest_points(f) * R, f.mask, f.edge, memory, weight, 1.0, band)
        res.append(s)
    return res


def _change(frames, seq):
    """Mean |change| of the same surface point between consecutive frames (the patch moves by 1 px)."""
    return np.mean([np.abs(seq[t][12:36, 13:36].astype(float) - seq[t - 1][12:36, 12:35].astype(float)).mean()
                    for t in range(1, len(seq))])


def test_noise_on_a_moving_surface_is_damped_and_its_mean_kept():
    rng = np.random.default_rng(0)
    frames = [_frame(t) for t in range(8)]
    outs = [np.clip(128 + rng.normal(0, 20, (R, R, 3)), 0, 255).astype(np.uint8) for _ in frames]
    stab = _run(frames, outs, 0.7)
    assert _change(frames, stab) < 0.6 * _change(frames, outs)  # EMA at 0.7: the noise's change falls ~2.4x
    m = frames[-1].mask
    assert abs(stab[-1][m].mean() - outs[-1][m].mean()) < 3.0  # no drift of the colour


def test_a_constant_texture_that_moves_is_left_exactly_as_it_is():
    frames = [_frame(t) for t in range(5)]
    outs = []
    for f in frames:
        o = np.zeros((R, R, 3), np.uint8)
        o[f.mask] = (np.arange(f.mask.sum()) % 7 * 30)[:, None]  # a pattern bound to the surface
        outs.append(o)
    for s, o in zip(_run(frames, outs, 0.8), outs):
        assert np.array_equal(s, o)  # matches are exact, so nothing is smeared


def test_the_back_never_lends_to_the_front():
    front, back = _frame(0, z=0.8), _frame(0, z=0.2)  # same (x, y) of the rest pose, other side of the body
    dark, light = np.full((R, R, 3), 20, np.uint8), np.full((R, R, 3), 200, np.uint8)
    s = _run([back, front], [dark, light], 0.8)
    assert np.array_equal(s[1], light)


def test_strokes_near_an_edge_keep_the_nets_output():
    f0, f1 = _frame(0), _frame(0)
    edge = np.zeros((R, R), bool)
    edge[24, 10:38] = True
    f1 = Frame(f1.color, f1.mask, f1.pos, edge, f1.depth, f1.rest_z)
    a, b = np.full((R, R, 3), 50, np.uint8), np.full((R, R, 3), 150, np.uint8)
    s = _run([f0, f1], [a, b], 0.5, band=2)
    assert (s[1][23:26, 12:36] == 150).all()  # the band around the edge is the nets' own
    assert (s[1][14:18, 12:36] == 100).all()  # away from it: half of the previous frame
    assert not lendable(f1.mask, edge, 2)[24, 20] and lendable(f1.mask, edge, 2)[15, 20]


def test_weight_zero_is_the_identity():
    frames = [_frame(t) for t in range(3)]
    outs = [np.full((R, R, 3), 40 * (t + 1), np.uint8) for t in range(3)]
    assert all(np.array_equal(s, o) for s, o in zip(_run(frames, outs, 0.0), outs))


def test_working_on_the_masks_box_gives_the_full_frames_result():
    """stabilise() works on the box of the mask and edges (plus BOX_PAD): the same frames and memory as
    the computation over the whole frame."""
    from tasks.style.temporal import _stabilise

    rng = np.random.default_rng(3)
    frames = [_frame(s) for s in range(4)]
    for f in frames:
        f.edge[10:38, 10] = f.edge[20, 10:30] = True  # an outline and an occlusion line
    outs = [rng.integers(0, 255, (R, R, 3), dtype=np.uint8) for _ in frames]
    boxed = full = None
    for f, o in zip(frames, outs):
        p = rest_points(f) * R
        a, boxed = stabilise(o, p, f.mask, f.edge, boxed, 0.7, 1.0, 2)
        b, full = _stabilise(o, p, f.mask, f.edge, full, 0.7, 1.0, 2)
        assert np.array_equal(a[f.mask], b[f.mask]) and np.array_equal(a[~f.mask], o[~f.mask])
        assert np.array_equal(boxed.pos, full.pos) and np.array_equal(boxed.color, full.color)


def test_grid_nearest_finds_what_a_kd_tree_finds():
    """nearest_within (the grid that replaced scipy's cKDTree): the same matches, the same distances."""
    from scipy.spatial import cKDTree

    from tasks.style.temporal import nearest_within

    rng = np.random.default_rng(5)
    lo, hi = np.array([0, 0, 0]), np.array([60, 60, 3])  # a slab, as a surface seen from one side is
    pts = np.round(rng.uniform(lo, hi, (4000, 3)) * 8) / 8  # on a 1/8 grid: many equal distances
    qry = np.round(rng.uniform(lo - 2, hi + 2, (5000, 3)) * 8) / 8
    d, j = cKDTree(pts).query(qry, distance_upper_bound=1.0)
    got = nearest_within(pts, qry, 1.0)
    found = np.isfinite(d)
    assert 500 < found.sum() < 4500 and np.array_equal(got >= 0, found)
    assert np.array_equal(np.linalg.norm(pts[got[found]] - qry[found], axis=1), d[found])
    tie = got[found] != j[found]
    assert tie.sum() > 0 and np.all(got[found][tie] < j[found][tie])  # ties go to the lower index
    assert np.array_equal(nearest_within(pts[:0], qry, 1.0), np.full(len(qry), -1))
