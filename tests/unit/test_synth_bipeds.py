"""synth_bipeds: data contract, determinism, chunk independence, label sanity, variety, mesh and views."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.task import TaskContext
from tasks.common.joints import JOINT_NAMES
from tasks.synth.biped_model import primitives
from tasks.synth.biped_spec import sample_character
from tasks.synth.contour_strokes import contour_lines, draw_contour_strokes, sample_style, stroke_sheet
from tasks.synth.sdf_render import render
from tasks.synth.synth_bipeds import SynthBipedsParams, draw_view, synth_bipeds

FILES = ("drawing.png", "mask.png", "contour.png", "clean.png", "albedo.png", "silhouette.png", "edges.png",
         "interior.png", "pen.png", "depth.npy", "normal.png", "parts.png", "meta.json")


def digests(d: Path) -> dict[str, str]:
    return {p.relative_to(d).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*"))
            if p.is_file()}


def gray(p: Path) -> np.ndarray:
    return cv2.imread(str(p), cv2.IMREAD_UNCHANGED)


def front(seed: int, res: int, spec: dict | None = None):
    """Render and stroke one character front-on the way the task does."""
    spec = spec or sample_character(seed)
    style = sample_style(np.random.default_rng([seed, 1]), res)
    view, edges, sheet, _ = draw_view(spec, "front", 0.0, res, 0.05, style, np.random.default_rng([seed, 2]))
    return view, edges, sheet, style


@pytest.fixture(scope="module")
def chunk(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("chunk")
    synth_bipeds(TaskContext(out=out), SynthBipedsParams(start=0, count=4, resolution=128))
    return out


def test_task_writes_the_contract(chunk):
    assert json.loads((chunk / "index.json").read_text()) == {"seeds": [0, 1, 2, 3], "resolution": 128, "version": 1}
    for seed in range(4):
        d = chunk / f"{seed:06d}"
        assert all((d / f).is_file() for f in FILES)
        drawing = cv2.imread(str(d / "drawing.png"))
        assert drawing.shape == (128, 128, 3)
        mask, sil, con = (gray(d / f) for f in ("mask.png", "silhouette.png", "contour.png"))
        assert set(np.unique(mask)) <= {0, 255} and set(np.unique(con)) <= {0, 255}
        assert not ((sil > 0) & (mask == 0)).any() and not ((con > 0) & (mask == 0)).any()
        depth = np.load(d / "depth.npy")
        assert depth.dtype == np.float32 and depth.shape == (128, 128)
        assert np.array_equal(np.isfinite(depth), sil > 0)
        meta = json.loads((d / "meta.json").read_text())
        assert meta["seed"] == seed
        assert set(meta["joints"]["2d"]) == set(JOINT_NAMES) == set(meta["joints"]["3d"])
        assert meta["stroke"]["thickness_px"] > 0


def test_seeds_are_deterministic_and_independent_of_the_chunk(chunk, tmp_path):
    synth_bipeds(TaskContext(out=tmp_path), SynthBipedsParams(start=3, count=1, resolution=128))
    assert digests(tmp_path / "000003") == digests(chunk / "000003")
    again = tmp_path / "again"
    synth_bipeds(TaskContext(out=again), SynthBipedsParams(start=0, count=2, resolution=128))
    for seed in (0, 1):
        assert digests(again / f"{seed:06d}") == digests(chunk / f"{seed:06d}")


def discontinuities(view) -> np.ndarray:
    """Pixels by a depth jump (> 2 px), a normal turn (> 30° across 3 px) or the silhouette edge, found
    without the part ids."""
    R = view.depth.shape[0]
    sil = view.silhouette
    d = np.where(sil, view.depth * R, 1e6)
    out = cv2.morphologyEx(sil.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    n = np.moveaxis(view.normal, 2, 0)
    for axis in (1, 2):
        jump = np.abs(np.diff(d, axis=axis - 1)) > 2.0
        out |= np.pad(jump, [(0, 1) if a == axis - 1 else (0, 0) for a in range(2)])
        turn = (np.take(n, range(3, R), axis) * np.take(n, range(R - 3), axis)).sum(0) < np.cos(np.radians(30))
        for lo in (1, 2):
            out |= np.pad(turn, [(lo, 3 - lo) if a == axis - 1 else (0, 0) for a in range(2)])
    return out


def dist_to(mask: np.ndarray) -> np.ndarray:
    return cv2.distanceTransform((~mask).astype(np.uint8), cv2.DIST_L2, 5)


@pytest.mark.parametrize("seed", [0, 2, 5, 9])
def test_labels_follow_the_contour_lines(seed):
    view, edges, sheet, style = front(seed, 256)
    assert edges.any()
    # E lies on depth/normal discontinuities or the silhouette edge.
    near = dist_to(discontinuities(view))[edges]
    assert (near <= 2.0).mean() > 0.97
    # Every stroke pixel lies within the stroke's reach of E: radius at peak pressure plus the wobble.
    reach = 0.5 * style.width * (1 + 3 * style.pressure) + 3 * style.wobble + 1.5
    assert (dist_to(edges)[sheet.contour] <= reach).mean() > 0.99
    assert not (sheet.mask < (view.silhouette | sheet.contour)).any()
    frac = sheet.contour.sum() / sheet.mask.sum()
    assert 0.03 < frac < 0.6


def test_interior_texture_lines_are_not_contours():
    spec = sample_character(4)
    spec["torso_shape"], spec["torso_w"], spec["torso_len"], spec["skirt"] = "round", 0.2, 0.4, "none"
    spec["textures"]["torso"] = {"kind": "lines", "width": 0.04, "color2": [20, 20, 20],
                                 "curves": [[[-0.4, 0.1], [0.0, -0.05], [0.4, 0.1]],
                                            [[0.0, -0.5], [0.05, 0.0], [0.0, 0.5]]]}
    view, edges, sheet, _ = front(4, 256, spec)
    torso = next(p.part for p in primitives(spec) if p.name == "torso")
    torso_lines = view.interior & (view.part == torso)
    assert torso_lines.sum() > 50
    assert not (edges & torso_lines).any()
    far = dist_to(sheet.contour)[torso_lines] >= 3
    assert far.mean() > 0.9


def test_characters_and_strokes_vary():
    sils = [render(primitives(sample_character(s)), 96).silhouette for s in range(16)]
    ious = [(a & b).sum() / (a | b).sum() for i, a in enumerate(sils) for b in sils[i + 1:]]
    assert np.mean(np.array(ious) < 0.9) > 0.9
    widths = [sample_style(np.random.default_rng([s, 1]), 512).width for s in range(16)]
    assert min(widths) < 2.5 and max(widths) > 7.0


def test_restroking_is_fast_enough_and_varies():
    view = render(primitives(sample_character(1)), 192)
    edges = contour_lines(view.depth, view.normal, view.part, view.silhouette)
    a = draw_contour_strokes(view.albedo, view.silhouette, edges, np.random.default_rng(1))
    b = draw_contour_strokes(view.albedo, view.silhouette, edges, np.random.default_rng(2))
    for drawing, mask, con in (a, b):
        assert drawing.shape == (192, 192, 3) and drawing.dtype == np.uint8
        assert mask.dtype == bool and not (view.silhouette & ~mask).any() and not (con & ~mask).any()
    assert not np.array_equal(a[2], b[2])
    s = stroke_sheet(view.albedo, view.silhouette, edges, np.random.default_rng(1))
    assert np.array_equal(s.drawing, a[0])
    off = ~s.mask
    # Away from the strokes the clean sheet is the drawing (up to JPEG ringing).
    assert np.abs(s.clean[off].astype(int) - s.drawing[off].astype(int)).mean() < 3


def test_views_and_mesh(tmp_path):
    synth_bipeds(TaskContext(out=tmp_path), SynthBipedsParams(start=1, count=1, resolution=96, views=True, mesh=True,
                                                              mesh_resolution=48))
    d = tmp_path / "000001"
    for name in ("az045", "az090", "az180", "pose_arms_up", "pose_step"):
        for f in ("drawing.png", "mask.png", "contour.png"):
            assert (d / "views" / name / f).is_file()
    assert not np.array_equal(gray(d / "views/pose_arms_up/silhouette.png"), gray(d / "silhouette.png"))
    raw = (d / "mesh.ply").read_bytes()
    head = raw.index(b"end_header\n") + len(b"end_header\n")
    nv = int(raw.split(b"element vertex ")[1].split(b"\n")[0])
    v = np.frombuffer(raw[head:head + nv * 15], dtype=[("p", "<f4", 3), ("c", "u1", 3)])["p"]
    col = np.clip(np.rint((v[:, 0] + 0.5) * 96 - 0.5), 0, 95).astype(int)
    row = np.clip(np.rint((0.5 - v[:, 1]) * 96 - 0.5), 0, 95).astype(int)
    sil = cv2.dilate(gray(d / "silhouette.png"), np.ones((3, 3), np.uint8)) > 0
    assert sil[row, col].mean() > 0.97
