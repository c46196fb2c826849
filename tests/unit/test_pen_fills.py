"""Issue 12, pen-fills fine-tune: filled closed shapes inside the body (open mouths, coloured eyes, pockets,
shirt symbols...) drawn with the outline's pen round a crayon fill, labelled not contour; off by
default so every other consumer's data is unchanged."""

from __future__ import annotations

import hashlib
from pathlib import Path

import cv2
import numpy as np

from spinup.task import TaskContext


def _digests(d: Path) -> dict[str, str]:
    return {p.relative_to(d).as_posix(): hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(d.rglob("*"))
            if p.is_file()}


def _view(seed: int, res: int = 256):
    from tasks.synth.biped_model import primitives
    from tasks.synth.biped_spec import sample_character
    from tasks.synth.sdf_render import render

    prims = primitives(sample_character(seed))
    return render(prims, res, 0.05), {int(q.part): q.name for q in prims}


def test_filled_zero_writes_the_same_files(tmp_path: Path) -> None:
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_bipeds

    for name, kw in (("a", {}), ("b", {"filled": 0.0})):
        synth_bipeds(TaskContext(out=tmp_path / name), SynthBipedsParams(start=5, count=2, resolution=128, **kw))
    for seed in ("000005", "000006"):
        assert _digests(tmp_path / "a" / seed) == _digests(tmp_path / "b" / seed)


def test_fills_are_painted_inside_the_parts_and_outlined() -> None:
    from tasks.synth.pen_fills import pen_fills

    view, names = _view(3)
    hits = 0
    for k in range(6):
        lines, albedo, face = pen_fills(view.part, names, view.silhouette, view.albedo, np.random.default_rng(k))
        changed = (albedo != view.albedo).any(-1)
        assert not (changed & ~view.silhouette).any() and not (lines & ~view.silhouette).any()
        hits += bool(changed.sum() > 30 and lines.sum() > 20)
    assert hits >= 4
    none = pen_fills(view.part, names, view.silhouette, view.albedo, np.random.default_rng(0), 0.0)
    assert not none[0].any() and none[1] is view.albedo and not none[2]


def test_filled_shapes_are_not_contour_and_survive_restroking(tmp_path: Path) -> None:
    from tasks.common.raster import read_gray, read_rgba
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_bipeds
    from tasks.training.train_contour import load_arrays, restroke

    p = SynthBipedsParams(start=20, count=3, resolution=256, filled=1.0)
    synth_bipeds(TaskContext(out=tmp_path / "f"), p)
    synth_bipeds(TaskContext(out=tmp_path / "p"), p.model_copy(update={"filled": 0.0}))
    seeds = [tmp_path / "f" / f"{s:06d}" for s in range(20, 23)]
    filled_px = 0
    for d in seeds:
        plain = tmp_path / "p" / d.name
        fill = (read_rgba(d / "albedo.png", "a")[0] != read_rgba(plain / "albedo.png", "a")[0]).any(-1)
        edges = read_gray(d / "edges.png", "e") > 127
        contour = read_gray(d / "contour.png", "c") > 127
        pen = read_gray(d / "pen.png", "p") > 127
        far = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5) > 14
        # the fills and their pen outlines away from any contour line are drawn but never labelled
        assert not (contour & far & (fill | pen)).any()
        filled_px += int((fill & far).sum())
    assert filled_px > 200
    # re-strokings start from albedo.png: the fills are still there, and still not contour
    arrays = load_arrays(seeds, sources=True)
    rng = np.random.default_rng(1)
    for _ in range(6):
        restroke(arrays, rng, 0.35, 0.3)
    for i in range(len(seeds)):
        edges = arrays["edges"][i]
        far = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5) > 14
        assert not (arrays["contour"][i] & far & arrays["pen"][i]).any()
