"""Clip framing (tasks.render.framing): clips that fit keep the default; others stay inside the canvas."""

from __future__ import annotations

import numpy as np

from tasks.render.framing import BORDER_PX, Framing, extents, fit_framing, half_extents, view_axes

SIDE = 200
SIZE0 = 250


def _body(centre, rng, n=400, radius=(30.0, 60.0, 15.0)):
    """(n, 3) points of an ellipsoid around `centre` (a character's stand-in)."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return np.asarray(centre, float) + d * np.asarray(radius)


def _clip(bodies, azimuths, elevation=0.0):
    axes = np.stack([view_axes(a, elevation) for a in azimuths])
    return np.stack([extents(b, ax) for b, ax in zip(bodies, axes)]), axes


def _inside(fr, bodies, axes):
    """(F,) whether every point of frame i lands inside the canvas, projected point by point."""
    out = []
    for b, ax, c in zip(bodies, axes, fr.centres):
        off = (b - c) @ ax[:2].T
        out.append(np.abs(off).max() <= fr.size / 2 - BORDER_PX)
    return np.array(out)


def test_view_axes_are_orthonormal_and_front_is_plus_z():
    for az, el in ((0, 0), (37, 0), (90, 20), (200, -30)):
        m = view_axes(az, el)
        np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(view_axes(0, 0), np.eye(3), atol=1e-12)


def test_half_extents_match_the_points_offsets():
    rng = np.random.default_rng(6)
    bodies = [_body(rng.uniform(0, 200, 3), rng) for _ in range(5)]
    ext, axes = _clip(bodies, [0, 45, 90, 200, 300], 15.0)
    c = rng.uniform(0, 200, (5, 3))
    want = [np.abs((b - ci) @ ax[:2].T).max() for b, ax, ci in zip(bodies, axes, c)]
    np.testing.assert_allclose(half_extents(ext, axes, c), want)


def test_a_clip_on_the_spot_keeps_the_default_framing():
    rng = np.random.default_rng(0)
    bodies = [_body((100 + 5 * np.sin(i), 100, 0), rng) for i in range(12)]
    ext, axes = _clip(bodies, np.zeros(12))
    fr = fit_framing(ext, axes, SIDE, SIZE0, 3.0, 6.0, 5)
    assert fr.mode == "fixed" and fr.size == SIZE0 and fr.cut == 0
    np.testing.assert_array_equal(fr.centres, np.tile([100, 100, 0], (12, 1)))


def test_a_clip_that_leaves_the_default_canvas_is_fitted_at_the_same_scale():
    rng = np.random.default_rng(1)
    bodies = [_body((100 + 20 * i, 100 + 3 * i, 0), rng) for i in range(12)]
    ext, axes = _clip(bodies, np.zeros(12))
    home = Framing(SIZE0, np.tile([100, 100, 0], (12, 1)), "fixed", 0)
    assert not _inside(home, bodies, axes).all()
    fr = fit_framing(ext, axes, SIDE, SIZE0, 3.0, 6.0, 5)
    assert fr.mode == "fit" and SIZE0 < fr.size <= 3 * SIDE and fr.size % 16 == 0
    assert _inside(fr, bodies, axes).all() and fr.cut == 0
    assert np.ptp(fr.centres, axis=0).max() == 0  # one look-at point for the whole clip
    assert fit_framing(ext, axes, SIDE, SIZE0, 1.25, 6.0, 5).mode == "follow"  # no room to grow


def test_an_orbit_that_leaves_the_default_canvas_circles_the_character():
    rng = np.random.default_rng(7)
    n = 24
    bodies = [_body((100, 100, 8 * i), rng) for i in range(n)]  # walking towards the front camera
    ext, axes = _clip(bodies, np.linspace(0, 345, n))
    fr = fit_framing(ext, axes, SIDE, SIZE0, 3.0, 6.0, 5)
    assert fr.mode == "follow" and fr.size == SIZE0 and _inside(fr, bodies, axes).all()
    inner = slice(2, n - 2)  # the smoothing window's ends are padded
    np.testing.assert_allclose(fr.centres[inner, 2], 8 * np.arange(n)[inner], atol=0.5)


def test_a_clip_beside_the_centre_is_recentred_without_growing():
    rng = np.random.default_rng(5)
    bodies = [_body((210, 100, 0), rng) for _ in range(6)]
    ext, axes = _clip(bodies, np.zeros(6))
    fr = fit_framing(ext, axes, SIDE, SIZE0, 3.0, 6.0, 5)
    assert fr.mode == "fit" and fr.size == SIZE0 and _inside(fr, bodies, axes).all()


def test_a_long_walk_is_followed_smoothly_and_every_frame_stays_in():
    rng = np.random.default_rng(2)
    n = 40
    bodies = [_body((100 + 25 * i, 100, 0), rng) for i in range(n)]
    ext, axes = _clip(bodies, np.zeros(n))
    fr = fit_framing(ext, axes, SIDE, SIZE0, 3.0, 6.0, 9)
    assert fr.mode == "follow" and fr.size <= 3 * SIDE
    assert _inside(fr, bodies, axes).all() and fr.cut == 0
    assert np.abs(np.diff(fr.centres[:, 0], 2)).max() < 5  # a smoothed track, no jumps
    assert np.ptp(fr.centres[:, 1]) == 0  # the height is held


def test_follow_reports_frames_a_capped_canvas_still_cuts():
    rng = np.random.default_rng(3)
    bodies = [_body((100, 100, 0), rng, radius=(30.0, 400.0, 10.0))]
    ext, axes = _clip(bodies, np.zeros(1))
    fr = fit_framing(ext, axes, SIDE, SIZE0, 1.5, 6.0, 1)
    assert fr.size == 304 and fr.cut == 1


def test_framing_shift_is_zero_for_the_fixed_framing_and_follows_the_look_at_point():
    from tasks.render.framing import framing_shift

    fixed = {"count": 3, "size": 250, "camera": {"framing": "fixed"}}
    assert np.abs(framing_shift(fixed, SIDE, 250)).max() == 0
    c = np.array([[100.0, 100.0, 0.0], [130.0, 90.0, 0.0], [160.0, 100.0, 5.0]])
    fit = {"count": 3, "size": 300, "camera": {"framing": "follow", "centres": c.tolist()}}
    # a world point's pixel: column x - cx + size / 2, row cy - y + size / 2
    p = np.array([120.0, 80.0])
    old = np.array([p[0] - 100 + 125, 100 - p[1] + 125])
    new = np.stack([p[0] - c[:, 0] + 150, c[:, 1] - p[1] + 150], 1)
    np.testing.assert_allclose(framing_shift(fit, SIDE, 250), new - old)
