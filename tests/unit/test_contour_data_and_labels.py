"""Interior pen linework in the synthetic data, stick parts kept by inpainting, scoring
against the hand-labelled real drawings."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.task import TaskContext

LABELS = Path(__file__).resolve().parents[1] / "fixtures" / "contour_labels"
REAL = ("char1", "char2", "char3", "char4", "garlic")


# Synthetic pen linework ---------------------------------------------------------------------------

def _render(seed: int = 3, res: int = 256):
    from tasks.synth.biped_spec import sample_character
    from tasks.synth.contour_strokes import sample_style
    from tasks.synth.synth_bipeds import draw_view

    spec = sample_character(seed)
    style = sample_style(np.random.default_rng([seed, 1]), res)
    return draw_view(spec, "front", 0.0, res, 0.05, style, np.random.default_rng([seed, 2]),
                     np.random.default_rng([seed, 4]), 1.0)


def test_pen_lines_sit_inside_the_silhouette_and_are_never_contour() -> None:
    view, edges, sheet, pen = _render()
    assert pen.any() and not (pen & ~view.silhouette).any() and not (pen & edges).any()
    # the pen's strokes are drawn (ink over the clean sheet) but not labelled, away from the contour
    far = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, 5) > 16
    drawn = (sheet.clean.astype(float).mean(2) - sheet.drawing.astype(float).mean(2)) > 30
    assert (drawn & far).sum() > 20 and not (sheet.contour & far).any()


def test_without_pen_the_sheet_is_the_contour_alone() -> None:
    from tasks.synth.contour_strokes import stroke_sheet

    view, edges, _, _ = _render()
    a = stroke_sheet(view.albedo, view.silhouette, edges, np.random.default_rng(5))
    b = stroke_sheet(view.albedo, view.silhouette, edges, np.random.default_rng(5), pen=np.zeros_like(edges))
    assert np.array_equal(a.drawing, b.drawing) and np.array_equal(a.contour, b.contour)


def test_synth_writes_pen_and_restroke_uses_it(tmp_path: Path) -> None:
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_bipeds
    from tasks.training.train_contour import load_arrays

    synth_bipeds(TaskContext(out=tmp_path / "a"), SynthBipedsParams(start=7, count=2, resolution=128))
    synth_bipeds(TaskContext(out=tmp_path / "b"), SynthBipedsParams(start=7, count=2, resolution=128, pen=0.0))
    assert (tmp_path / "a" / "000007" / "pen.png").is_file()
    assert not (tmp_path / "b" / "000007" / "pen.png").exists()
    arrays = load_arrays([tmp_path / "a" / "000007", tmp_path / "a" / "000008"], sources=True)
    assert arrays["pen"].shape == arrays["mask"].shape


# Stick parts --------------------------------------------------------------------------------------

def test_stick_limb_keeps_its_ink_and_the_body_outline_goes() -> None:
    from tasks.image.inpaint import remove_contours, stick_parts

    img = np.full((200, 200, 3), 245, np.uint8)
    body = np.zeros((200, 200), np.uint8)
    cv2.circle(body, (80, 100), 50, 1, -1)
    img[body > 0] = (240, 200, 120)
    ink = np.zeros((200, 200), np.uint8)
    cv2.circle(ink, (80, 100), 48, 1, 4)
    cv2.line(ink, (128, 100), (190, 60), 1, 4)      # a stick arm: the stroke is the part
    img[ink > 0] = (30, 30, 30)
    mask = cv2.dilate(((body > 0) | (ink > 0)).astype(np.uint8), np.ones((5, 5), np.uint8)) > 0
    contour = ink > 0
    stick = stick_parts(mask, contour, 2.0)
    arm = np.zeros((200, 200), np.uint8)
    cv2.line(arm, (140, 92), (185, 63), 1, 1)
    assert stick[arm > 0].all() and not stick[(body > 0) & (cv2.erode(body, np.ones((9, 9))) > 0)].any()
    out, m_in = remove_contours(img, mask, contour, 2.0, 5.0, stick=2.0)
    assert out[arm > 0].mean() < 60  # the arm is still ink
    ring = np.zeros((200, 200), np.uint8)
    cv2.circle(ring, (80, 100), 48, 1, 1)
    ring[:, 120:] = 0
    assert out[ring > 0].mean() > 150  # the body's outline is inpainted from the fill
    out0, _ = remove_contours(img, mask, contour, 2.0, 5.0, stick=0.0)
    assert out0[arm > 0].mean() > 150  # without it the arm vanishes into the paper


# Hand labels and their scores ---------------------------------------------------------------------

def test_labels_are_committed_for_every_bundled_drawing() -> None:
    boxes = json.loads((LABELS / "faces.json").read_text())
    for name in REAL:
        label, ink, face = (cv2.imread(str(LABELS / f"{name}{s}.png"), 0) > 127 for s in ("", "_ink", "_face"))
        assert label.shape == (512, 512) and label.any() and face.any()
        assert not (label & ~ink).any() and not (face & label).any()
        assert boxes[name]


@pytest.mark.slow
def test_labels_regenerate_from_the_drawings() -> None:
    from tools.contour_labels.make_labels import label

    for name in REAL:
        _, _, mc = label(name)
        assert np.array_equal(mc, cv2.imread(str(LABELS / f"{name}.png"), 0) > 127), name


def test_real_scores_by_hand() -> None:
    from tasks.evaluation.score_contour_real import real_scores

    mask = np.ones((10, 10), bool)
    truth = np.zeros((10, 10), bool)
    truth[0] = True
    pred = np.zeros((10, 10), bool)
    pred[0, :5] = True
    pred[5, :5] = True
    face = np.zeros((10, 10), bool)
    face[8, :4] = True
    m_in = pred.copy()
    m_in[8, :1] = True
    r = real_scores(pred, m_in, mask, truth, face)
    assert r["precision"] == 0.5 and r["recall"] == 0.5 and r["face_kept"] == 0.75
    assert r["contour_removed"] == 0.5 and r["counts"] == {"tp": 5, "fp": 5, "fn": 5, "face_ink": 4}


def test_fine_tuning_starts_from_init(tmp_path: Path) -> None:
    import torch

    from tasks.training.train_contour import TrainContourParams, train_contour
    from tests.unit.test_contour_model import TINY, write_standin

    data = write_standin(tmp_path / "data", [0, 1, 2, 3])
    p = TrainContourParams(steps=1, batch=1, crop=64, val_seeds=1, eval_every=1, bf16=False, lr=1e-9, **TINY)
    for r in ("a", "b"):
        (tmp_path / r).mkdir()
    train_contour(TaskContext(out=tmp_path / "a"), p, data)
    train_contour(TaskContext(out=tmp_path / "b"), p.model_copy(update={"seed": 1}), data,
                  init=tmp_path / "a" / "weights.pt")
    a, b = (torch.load(tmp_path / r / "weights.pt")["state_dict"] for r in ("a", "b"))
    assert all(torch.allclose(a[k].float(), b[k].float(), atol=1e-3) for k in a if a[k].is_floating_point()
               and "running" not in k)
    assert json.loads((tmp_path / "b" / "metrics.json").read_text())["init"] is True


def test_weight_interpolation_moves_every_float_tensor_and_keeps_counters():
    """The weight blend (tests/fixtures/contour_labels/interpolate.py): alpha 0 and 1 give the two ends."""
    import torch

    from tools.contour_labels.interpolate import interpolate

    def doc(v):
        return {"format": "f", "config": {"a": 1},
                "state_dict": {"w": torch.full((2, 2), v, dtype=torch.float16), "n": torch.tensor(int(v))}}

    base, tuned = doc(1.0), doc(3.0)
    for alpha, want in ((0.0, 1.0), (0.5, 2.0), (1.0, 3.0)):
        got = interpolate(base, tuned, alpha)["state_dict"]
        assert got["w"].dtype == torch.float16 and torch.all(got["w"] == want)
        assert got["n"].item() == 1  # integer counters stay the base's
    with pytest.raises(ValueError, match="one architecture"):
        interpolate(base, {**tuned, "config": {"a": 2}}, 0.5)
