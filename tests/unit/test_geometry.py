"""Geometry stages: inflation profile, cut, thin, colorize, mesh I/O; mesh invariants and bad masks."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.mesh_io import read_glb, read_ply, write_glb, write_ply
from tasks.common.mesh_raster import front_screen, rasterize
from tasks.common.raster import write_png
from tasks.common.scores import iou
from tasks.evaluation.geometry_metrics import chamfer, front_silhouette, thickness_map, topology
from tasks.shape.coarse_shape import CoarseShapeParams, coarse_shape, suppress_details
from tasks.shape.colorize import ColorizeParams, colorize, vertex_colors
from tasks.shape.cut import CutParams, cut, cut_field, extract_surface
from tasks.shape.inflation import half_depth, inflate_grid
from tasks.shape.thin import ThinParams, thin, thin_mesh

BODY, LIMB, HEAD = (230, 150, 50), (40, 120, 220), (250, 220, 190)


def character(side: int = 256, limb: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """A stick-limbed character: (side, side, 3) RGB drawing and (side, side) bool mask."""
    k = side / 256
    img = np.full((side, side, 3), 255, np.uint8)
    p = lambda *xy: tuple(int(round(v * k)) for v in xy)  # noqa: E731
    for a, b in ((p(128, 120), p(70, 70)), (p(128, 120), p(186, 70)), (p(112, 160), p(100, 240)),
                 (p(144, 160), p(156, 240))):
        cv2.line(img, a, b, LIMB, max(1, int(limb * k)))
    cv2.ellipse(img, p(128, 135), p(34, 45), 0, 0, 360, BODY, -1)
    cv2.circle(img, p(128, 66), int(26 * k), HEAD, -1)
    return img, (img != 255).any(axis=2)


def mesh_of(mask: np.ndarray, **kw) -> tuple[np.ndarray, np.ndarray]:
    """Inflate and cut a mask at one cell per pixel."""
    g = inflate_grid(mask, mask.shape[0], **kw)
    return extract_surface(cut_field(g, mask), g.origin, g.spacing)


def write_prepared(d: Path, rgb: np.ndarray, mask: np.ndarray) -> Path:
    """Write a prepared dir (drawing, mask) and an inpainted dir beside it; return the prepared dir."""
    (d / "prepared").mkdir(parents=True)
    (d / "inpainted").mkdir()
    write_png(d / "prepared" / "drawing.png", rgb)
    write_png(d / "prepared" / "mask.png", mask)
    write_png(d / "inpainted" / "inpainted.png", rgb)
    (d / "prepared" / "joints.json").write_text(json.dumps({"joints": {}}))
    return d / "prepared"


def run_chain(d: Path, shape: CoarseShapeParams | None = None, thin_params: ThinParams | None = None) -> Path:
    """Run coarse_shape -> cut -> thin -> colorize on d/prepared; return the colorize dir."""
    outs = {n: d / n for n in ("shape", "cut", "thin", "color")}
    for o in outs.values():
        o.mkdir()
    prep, inp = d / "prepared", d / "inpainted"
    coarse_shape(TaskContext(out=outs["shape"]), shape or CoarseShapeParams(), prepared=prep, inpainted=inp)
    cut(TaskContext(out=outs["cut"]), CutParams(), prepared=prep, shape=outs["shape"])
    thin(TaskContext(out=outs["thin"]), thin_params or ThinParams(), prepared=prep, mesh=outs["cut"])
    colorize(TaskContext(out=outs["color"]), ColorizeParams(turntable_views=2, turntable_size=64), prepared=prep,
             inpainted=inp, shape=outs["shape"], mesh=outs["thin"])
    return outs["color"]


def test_profile_strip_is_a_round_tube_and_disc_a_dome() -> None:
    strip = np.zeros((120, 200), bool)
    strip[50:70, 10:190] = True  # 20 rows: half-width 10.5 to the background pixel centres
    h = half_depth(strip)
    u = np.abs(np.arange(50, 70) - 59.5)
    np.testing.assert_allclose(h[50:70, 100], np.sqrt(10.5 ** 2 - u ** 2), atol=0.6)
    yy, xx = np.mgrid[:301, :301]
    disc = (yy - 150) ** 2 + (xx - 150) ** 2 < 100 ** 2
    assert abs(half_depth(disc)[150, 150] - 100 / np.sqrt(2)) < 1.5  # Poisson dome: 0.71 R deep


def test_mesh_is_symmetric_about_the_mid_plane_unless_asked() -> None:
    _, mask = character(128)
    v, _ = mesh_of(mask)
    assert abs(v[:, 2].max() + v[:, 2].min()) < 1.0
    v2, _ = mesh_of(mask, back_ratio=0.5)
    assert -v2[:, 2].min() == pytest.approx(0.5 * v2[:, 2].max(), abs=1.5)


def test_cut_mesh_is_watertight_and_its_front_projection_is_the_mask() -> None:
    _, mask = character(256)
    v, f = mesh_of(mask)
    top = topology(v, f)
    assert top.ok and top.components == 1
    sil = front_silhouette(v, f, 256)
    assert iou(sil, mask) >= 0.99
    # Every disagreement lies on the mask's boundary (one-pixel tolerance).
    edge = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3))) != cv2.erode(mask.astype(np.uint8), np.ones((3, 3)))
    assert not (sil ^ mask)[~edge].any()


def test_no_cut_of_a_coarse_shape_bloats_and_cut_restores_the_silhouette(tmp_path: Path) -> None:
    rgb, mask = character(128)
    prep = write_prepared(tmp_path, rgb, mask)
    (tmp_path / "shape").mkdir()
    coarse_shape(TaskContext(out=tmp_path / "shape"), CoarseShapeParams(blur=8, grow=8), prepared=prep)
    ious = {}
    for en in (False, True):
        out = tmp_path / f"cut{en}"
        out.mkdir()
        cut(TaskContext(out=out), CutParams(enabled=en), prepared=prep, shape=tmp_path / "shape")
        v, f, _ = read_ply(out / "mesh.ply")
        assert topology(v, f).ok
        ious[en] = iou(front_silhouette(v, f, 128), mask)
    assert ious[False] < 0.95 and ious[True] > 0.98


def test_thinning_keeps_fixed_handles_and_thins_a_fat_shape() -> None:
    _, mask = character(256)
    v, f = mesh_of(mask, min_half_depth=10.0)  # limbs 5 px wide but 20 px deep
    out, maps, fixed, moved = thin_mesh(v, f, mask, ThinParams())
    assert fixed.any() and moved.any()
    assert np.array_equal(out[fixed], v[fixed])
    assert np.array_equal(out[:, :2], v[:, :2])  # only z moves: the silhouette is kept
    before, after = thickness_map(v, f, 256), thickness_map(out, f, 256)
    sel = maps.mov & np.isfinite(before)
    assert sel.sum() > 20
    assert (after[sel] < before[sel] - 1).mean() > 0.95
    assert np.median(np.abs(after[sel] - 2 * maps.dist[sel])) < 1.5  # target thickness 2·D
    assert topology(out, f).ok


def test_thinning_leaves_a_shape_already_thin_enough() -> None:
    _, mask = character(256)
    v, f = mesh_of(mask)
    out, _, _, moved = thin_mesh(v, f, mask, ThinParams(smooth_iterations=0))
    # Round tubes are already about 2·D thick: the mesh barely changes (the largest moves sit where
    # a limb meets the body, whose Poisson height runs a little above D).
    assert moved.any()
    dz = np.abs(out[:, 2] - v[:, 2])
    assert dz.mean() < 0.1 and np.quantile(dz, 0.9) < 0.5 and dz.max() < 3.0


def test_front_visible_vertices_take_the_drawing_colours() -> None:
    rgb, mask = character(128)
    v, f = mesh_of(mask)
    back = np.full_like(rgb, 7)
    col, seen_f, seen_b = vertex_colors(v, f, rgb, back, mask, 1.5)
    assert seen_f.mean() > 0.3 and seen_b.mean() > 0.3
    cr = np.rint(front_screen(v, 128)[:, :2]).astype(int)
    # Away from colour edges the sampled colour is the drawing's pixel.
    flat = cv2.erode((rgb == HEAD).all(2).astype(np.uint8), np.ones((7, 7))) > 0
    sel = seen_f & flat[cr[:, 1], cr[:, 0]]
    assert sel.sum() > 50
    assert np.abs(col[sel].astype(int) - np.array(HEAD)).max() <= 2
    assert (col[seen_b & ~seen_f] == 7).all()


def side_paper_share(tmp_path: Path, ring: int, **colorize_kw) -> float:
    """Run the chain on a character whose mask runs `ring` pixels onto the paper; return the share of
    side-wall vertices (facing left or right, as a 90-degree turn shows them) that are paper-white."""
    rgb, mask = character(256)
    wide = cv2.dilate(mask.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=ring) > 0
    write_prepared(tmp_path, rgb, wide)
    out = run_chain(tmp_path) if not colorize_kw else None
    if out is None:  # the same chain, colouring with other settings
        out = run_chain(tmp_path)
        v, f, _ = read_ply(out / "mesh.ply")
        back = cv2.imread(str(tmp_path / "shape" / "back.png"))[:, :, ::-1]
        c, _, _ = vertex_colors(v, f, rgb, back, wide, 1.5, **colorize_kw)
    else:
        v, f, c = read_ply(out / "mesh.ply")
    from tasks.common.mesh_raster import vertex_normals

    side = np.abs(vertex_normals(v, f)[:, 0]) > 0.7
    return float((c[side] >= 235).all(axis=1).mean())


def test_turned_character_shows_no_paper_from_a_wide_mask(tmp_path: Path) -> None:
    # The drawing has no white: a mask 4 px (8 px at 512) wider than the ink must not paint the sides
    # white. Reading colours only 1.5 px in (the setting before issue 11) does.
    assert side_paper_share(tmp_path / "new", 4) < 0.02
    assert side_paper_share(tmp_path / "old", 4, rim_inset=1.5) > 0.2


def test_back_image_drops_small_marks_and_keeps_regions() -> None:
    img = np.full((256, 256, 3), 255, np.uint8)
    cv2.circle(img, (128, 128), 100, (230, 150, 50), -1)
    cv2.rectangle(img, (28, 128), (228, 228), (40, 120, 220), -1)
    img[(np.hypot(*np.mgrid[-128:128, -128:128]) >= 100)] = 255
    mask = (img != 255).any(2)
    face = img.copy()
    for x in (100, 156):
        cv2.circle(face, (x, 90), 6, (20, 20, 20), -1)
    back = suppress_details(face, mask, 31, 45, 0.04)
    assert (back[mask].astype(int).sum(1) < 150).sum() == 0  # no dark eye pixel left
    assert np.abs(back[200, 128].astype(int) - (40, 120, 220)).max() < 10
    assert np.abs(back[60, 128].astype(int) - (230, 150, 50)).max() < 10


def test_full_chain_writes_valid_outputs(tmp_path: Path) -> None:
    rgb, mask = character(128)
    write_prepared(tmp_path, rgb, mask)
    out = run_chain(tmp_path)
    v, f, c = read_ply(out / "mesh.ply")
    assert c is not None and topology(v, f).ok
    doc, attrs = read_glb(out / "mesh.glb")
    assert doc["asset"]["version"] == "2.0"
    np.testing.assert_allclose(attrs["POSITION"], v, atol=1e-4)
    assert np.array_equal(attrs["indices"].reshape(-1, 3), f)
    assert cv2.imread(str(out / "turntable.png")).shape == (64, 128, 3)
    assert cv2.imread(str(tmp_path / "thin" / "handles.png")).shape == (128, 128, 3)


def _line(s):
    m = np.zeros((s, s), bool)
    m[20:100, 60] = True
    return m


def _ring(s):
    yy, xx = np.mgrid[:s, :s]
    r = np.hypot(yy - s / 2, xx - s / 2)
    return (r < 40) & (r > 20)


def _parts(s):
    m = np.zeros((s, s), bool)
    m[10:40, 10:40] = m[70:120, 60:90] = True
    m[5, 100] = True  # a lone pixel
    return m


def _border(s):
    m = np.zeros((s, s), bool)
    m[:, :30] = True
    m[60:70, 30:100] = True
    return m


def _full(s):
    return np.ones((s, s), bool)  # outside the image counts as background


@pytest.mark.parametrize("make", [_line, _ring, _parts, _border, _full],
                         ids=["one_pixel_line", "ring", "components", "border", "all_foreground"])
def test_degenerate_masks_give_a_valid_mesh(tmp_path: Path, make) -> None:
    mask = make(128)
    rgb = np.where(mask[:, :, None], np.uint8(90), np.uint8(255)).astype(np.uint8)
    write_prepared(tmp_path, rgb, mask)
    out = run_chain(tmp_path)
    v, f, _ = read_ply(out / "mesh.ply")
    assert len(f) > 0 and topology(v, f).ok


def test_masks_that_cannot_make_a_mesh_raise_input_error(tmp_path: Path) -> None:
    mask = _line(128)
    write_prepared(tmp_path, np.full((128, 128, 3), 90, np.uint8), mask)
    (tmp_path / "shape").mkdir()
    (tmp_path / "cut").mkdir()
    coarse_shape(TaskContext(out=tmp_path / "shape"), CoarseShapeParams(resolution=32), prepared=tmp_path / "prepared")
    with pytest.raises(InputError, match="thinner than one grid cell"):
        cut(TaskContext(out=tmp_path / "cut"), CutParams(), prepared=tmp_path / "prepared", shape=tmp_path / "shape")
    assert not (tmp_path / "cut" / "mesh.ply").exists()


def test_external_backend_takes_a_mesh(tmp_path: Path) -> None:
    rgb, mask = character(128)
    prep = write_prepared(tmp_path, rgb, mask)
    v, f = mesh_of(mask, min_half_depth=6.0)
    ext = tmp_path / "given"  # no suffix: the store drops them
    write_ply(ext, v * 0.01, f)  # another unit: fitted back onto the mask's box
    (tmp_path / "shape").mkdir()
    (tmp_path / "cut").mkdir()
    coarse_shape(TaskContext(out=tmp_path / "shape"), CoarseShapeParams(backend="external"), prepared=prep,
                 external=ext)
    cut(TaskContext(out=tmp_path / "cut"), CutParams(), prepared=prep, shape=tmp_path / "shape")
    v2, f2, _ = read_ply(tmp_path / "cut" / "mesh.ply")
    assert topology(v2, f2).ok and iou(front_silhouette(v2, f2, 128), mask) > 0.97
    shift = (v[:, 2].max() + v[:, 2].min()) / 2
    assert chamfer(v2 + [0, 0, shift], f2, v, f, 5000)["chamfer"] < 1.0


def test_ply_roundtrip_and_rasteriser_coverage(tmp_path: Path) -> None:
    v = np.array([[0, 0, 0], [10, 0, 0], [10, 10, 1], [0, 10, 1]], float)
    f = np.array([[0, 1, 2], [0, 2, 3]])
    c = np.array([[1, 2, 3], [4, 5, 6], [7, 8, 9], [10, 11, 12]], np.uint8)
    write_ply(tmp_path / "m.ply", v, f, c)
    v2, f2, c2 = read_ply(tmp_path / "m.ply")
    assert np.array_equal(v2, v) and np.array_equal(f2, f) and np.array_equal(c2, c)
    write_ply(tmp_path / "c.ply", v, f, c, comment="frame: x right")  # synth_bipeds names its frame
    head = (tmp_path / "c.ply").read_bytes().split(b"end_header")[0]
    assert head.startswith(b"ply\nformat binary_little_endian 1.0\ncomment frame: x right\nelement vertex 4\n")
    assert all(np.array_equal(a, b) for a, b in zip(read_ply(tmp_path / "c.ply"), (v, f, c)))
    fid, depth, _ = rasterize(v, f, 16, 16)
    assert (fid >= 0).sum() == 121  # pixel centres 0..10 inclusive: shared diagonal leaves no crack
    assert depth[5, 5] == pytest.approx(0.5)
    with pytest.raises(ValueError):
        write_ply(tmp_path / "e.ply", v[:0], f[:0])
    write_glb(tmp_path / "m.glb", v, f, c, np.tile([0.0, 0.0, 1.0], (4, 1)))
    _, attrs = read_glb(tmp_path / "m.glb")
    assert attrs["COLOR_0"].shape == (4, 4)
