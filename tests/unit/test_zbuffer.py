"""The z-buffer renderer (tasks.common.zbuffer): coverage, depth order, interpolation, clipping, camera."""

from __future__ import annotations

import numpy as np

from tasks.common.zbuffer import interpolate, project, rasterize, render_mesh
from tasks.render.framing import view_axes

SQUARE = np.array([[0, 1, 2], [0, 2, 3]])


def square(x0, y0, x1, y1, d):
    return np.array([[x0, y0, d], [x1, y0, d], [x1, y1, d], [x0, y1, d]], float)


def test_a_split_square_covers_its_pixel_centres_once_without_cracks():
    fid, dist, _ = rasterize(square(2.5, 3.5, 9.5, 7.5, 5.0), SQUARE, 16)
    want = np.zeros((16, 16), bool)
    want[4:8, 3:10] = True  # centres (integers) strictly inside 2.5..9.5 × 3.5..7.5
    assert np.array_equal(fid >= 0, want) and np.allclose(dist[want], 5.0, atol=1e-9) and np.isinf(dist[~want]).all()


def test_pixel_centres_on_a_shared_edge_fall_in_one_face_never_in_none():
    """Two faces on either side of an edge through pixel centres, listed so that the edge is opposite
    the third corner of both (where 1 - w0 - w1 rounding would open a crack)."""
    rng = np.random.default_rng(1)
    for _ in range(200):
        step, s = rng.integers(1, 7, 2).astype(float), rng.uniform(0.05, 0.45)
        a, b = 2 - s * step, 2 + (3 + s) * step
        n = np.array([-step[1], step[0]])
        pts = np.array([a, b, (a + b) / 2 + n * rng.uniform(0.5, 3), (a + b) / 2 - n * rng.uniform(0.5, 3)])
        fid, _, _ = rasterize(np.column_stack([pts, np.ones(4)]), np.array([[0, 1, 2], [1, 0, 3]]), 40)
        on_edge = [(int(2 + k * step[1]), int(2 + k * step[0])) for k in range(4)]
        assert all(fid[r, c] >= 0 for r, c in on_edge if r < 40 and c < 40)


def test_the_nearest_surface_wins_whatever_the_draw_order():
    near, far = square(0, 0, 10, 10, 3.0), square(5, 5, 15, 15, 8.0)
    for pts, faces, ids in ((np.concatenate([near, far]), np.concatenate([SQUARE, SQUARE + 4]), (0, 1)),
                            (np.concatenate([far, near]), np.concatenate([SQUARE, SQUARE + 4]), (2, 3))):
        fid, dist, _ = rasterize(pts, faces, 16)
        assert abs(dist[7, 7] - 3.0) < 1e-9 and fid[7, 7] in ids and abs(dist[12, 12] - 8.0) < 1e-9


def test_attributes_interpolate_linearly_and_clipping_drops_what_lies_outside():
    pts = square(-0.5, -0.5, 15.5, 15.5, 2.0)
    pts[:, 2] = [1.0, 2.0, 3.0, 2.0]  # a tilted plane: d = 1 + (u + v + 1) / 16
    fid, dist, bary = rasterize(pts, SQUARE, 16)
    vals = interpolate(fid, bary, SQUARE, pts[:, :2])  # attribute = the vertex's own (u, v)
    v, u = np.mgrid[0:16, 0:16]
    np.testing.assert_allclose(vals[..., 0], u, atol=1e-5)
    np.testing.assert_allclose(vals[..., 1], v, atol=1e-5)
    np.testing.assert_allclose(dist, 1 + (u + v + 1) / 16, atol=1e-12)
    fid, _, _ = rasterize(pts, SQUARE, 16, near=0.0, far=2.0)
    assert np.array_equal(fid >= 0, 1 + (u + v + 1) / 16 <= 2.0)


def test_the_camera_looks_at_the_centre_along_minus_direction():
    axes = view_axes(90.0, 0.0)  # camera on +x looking down -x: screen right is world -z
    scr = project(np.array([[0.0, 0.0, 0.0], [0.0, 10.0, -20.0], [5.0, 0.0, 0.0]]), axes, np.zeros(3), 64, 128.0)
    np.testing.assert_allclose(scr[0], [31.5, 31.5, 128.0])
    np.testing.assert_allclose(scr[1], [51.5, 21.5, 128.0])  # 20 px right, 10 px up
    np.testing.assert_allclose(scr[2], [31.5, 31.5, 123.0])  # nearer the camera


def test_render_mesh_fills_a_frame():
    verts = np.array([[-20, -20, 0], [20, -20, 0], [20, 20, 0], [-20, 20, 0]], float)
    colors = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
    rest = np.column_stack([np.linspace(0, 1, 4), np.linspace(1, 0, 4), np.full(4, 0.5)])
    raw, dist = render_mesh(verts, SQUARE, colors, rest, view_axes(0.0, 0.0), np.zeros(3), 64)
    assert dist == 128.0 and raw.mask.sum() == 40 * 40 and raw.color.shape == (64, 64, 3)
    assert np.isinf(raw.distance[~raw.mask]).all() and np.allclose(raw.distance[raw.mask], 128.0)
    assert raw.pos.shape == (64, 64, 2) and np.allclose(raw.rest_z[raw.mask], 0.5) and not raw.rest_z[~raw.mask].any()
    for (row, col), c in zip(((51, 12), (51, 51), (12, 51), (12, 12)), colors):  # y up: vertex 0 is bottom left
        np.testing.assert_allclose(raw.color[row, col], c, atol=0.05)
