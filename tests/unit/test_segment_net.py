"""The segmentation U-Net (issue 11): shapes, input features, mask post-processing, a few training steps,
the training task end to end on tiny photos, and the shipped weights on a bundled drawing."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[2]
CHAR1 = ROOT / "examples" / "characters" / "char1"
# IoU of the shipped network's mask with char1's given mask, measured 0.84 (docs/prepare.md,
# "Segmentation: learned net"); the given mask runs ~2 px onto the paper, so this is a floor with margin.
CHAR1_MIN_IOU = 0.78


def tiny_photo(rng: np.random.Generator, side: int = 96) -> tuple[np.ndarray, np.ndarray]:
    """A paper-coloured (side, side, 3) photo with one outlined, filled blob; and its (side, side) bool mask."""
    img = np.full((side, side, 3), rng.integers(200, 250), np.uint8)
    mask = np.zeros((side, side), np.uint8)
    c = (int(rng.integers(side // 3, 2 * side // 3)), int(rng.integers(side // 3, 2 * side // 3)))
    axes = (int(rng.integers(side // 8, side // 4)), int(rng.integers(side // 8, side // 4)))
    cv2.ellipse(mask, c, axes, 0, 0, 360, 1, -1)
    img[mask > 0] = rng.integers(80, 220, 3)
    cv2.ellipse(img, c, axes, 0, 0, 360, (20, 20, 20), 2)
    cv2.ellipse(mask, c, axes, 0, 0, 360, 1, 2)
    return img, mask > 0


def write_photos(root: Path, count: int, seed: int = 0) -> Path:
    """Write `count` tiny photos as synth_photos seed directories with an index.json."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    for k in range(count):
        img, mask = tiny_photo(rng)
        d = root / f"{k:06d}"
        d.mkdir()
        cv2.imwrite(str(d / "photo.png"), img[:, :, ::-1])
        cv2.imwrite(str(d / "mask.png"), mask.astype(np.uint8) * 255)
        (d / "joints.json").write_text(json.dumps({"joints": {}, "kind": "filled", "size": [96, 96]}))
    (root / "index.json").write_text(json.dumps({"seeds": list(range(count))}))
    return root


def test_import_does_not_load_torch() -> None:
    code = ("import sys, tasks.image.segment_net, tasks.training.train_segment, tasks.evaluation.eval_segment, "
            "workflows.segment_training; assert 'torch' not in sys.modules and 'numpy' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_shapes_and_input() -> None:
    import torch

    from tasks.image.segment_net import build, n_parameters, net_size, to_input

    x, (h, w) = to_input(np.full((300, 170, 3), 230, np.uint8), 64)
    assert (h, w) == net_size((300, 170), 64) == (64, 36)
    assert x.shape == (4, 64, 48) and x.dtype == np.float32
    assert np.all(x[:, :h, w:] == x[:, :h, w - 1:w])  # edge-replicated padding
    m = build(size=64, width=8).eval()
    with torch.no_grad():
        y = m(torch.from_numpy(x[None]))
    assert y.shape == (1, 1, 64, 48)
    assert n_parameters(m) > 0
    with pytest.raises(ValueError):
        build(size=60)


def test_mask_from_probability_keeps_one_character_and_fills_specks() -> None:
    from tasks.image.segment_net import mask_from_probability

    small = np.full((200, 200, 3), 240, np.uint8)
    prob = np.zeros((100, 100), np.float32)
    prob[20:80, 20:60] = 0.9  # the character, with a 1-cell speck hole
    prob[50, 40] = 0.1
    prob[20:50, 75:90] = 0.8  # a second, smaller character (> 15 % of the first's area)
    mask, count = mask_from_probability(small, prob, reach=0)
    assert count == 2
    assert mask.shape == (200, 200)
    assert mask[100, 80] and mask[60, 60] and not mask[60, 160]


def test_a_few_steps_lower_the_loss(tmp_path: Path) -> None:
    import torch

    from tasks.image.segment_net import build
    from tasks.synth.samples import synth_samples
    from tasks.training.train_segment import TrainSegmentParams, load_samples, make_batch, seg_loss

    torch.manual_seed(0)
    torch.set_num_threads(1)
    samples = synth_samples(write_photos(tmp_path / "data", 6))
    a = load_samples(samples)
    p = TrainSegmentParams(size=64, canvas=64, width=8)
    rng = np.random.default_rng(0)
    x, t = make_batch(a, np.arange(6), p, rng)
    assert x.shape == (6, 4, 64, 64) and t.shape == (6, 1, 64, 64) and 0 < t.mean() < 0.5
    model = build(size=64, width=8)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    xt, tt = torch.from_numpy(x), torch.from_numpy(t)
    losses = []
    for _ in range(25):
        loss = seg_loss(model(xt), tt, 1.0)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert np.mean(losses[-3:]) < 0.85 * np.mean(losses[:3])


def test_train_task_writes_loadable_weights(tmp_path: Path, monkeypatch) -> None:
    from spinup.task import TaskContext
    from tasks.image.segment_net import segment_net
    from tasks.training.train_segment import TrainSegmentParams, train_segment

    monkeypatch.setenv("SPINUP_THREADS", "1")
    data = write_photos(tmp_path / "data", 8)
    out = tmp_path / "out"
    out.mkdir()
    p = TrainSegmentParams(steps=4, batch=2, size=64, canvas=64, width=8, val_seeds=2, eval_every=2)
    train_segment(TaskContext(out=out), p, data)
    doc = json.loads((out / "metrics.json").read_text())
    assert doc["train_samples"] == 6 and doc["best_step"] in (2, 4) and len(doc["curve"]) == 2
    img = cv2.imread(str(data / "000000" / "photo.png"))[:, :, ::-1]
    seg = segment_net(np.ascontiguousarray(img), out / "weights.pt")
    assert seg.mask.shape == img.shape[:2] and seg.mask.dtype == bool


def test_shipped_weights_size_and_digest() -> None:
    from tasks.common.shipped import shipped

    assert shipped("segment_net.pt").stat().st_size <= 5_000_000  # present, and its digest matches the pin


def test_shipped_net_on_a_bundled_drawing() -> None:
    from tasks.common.raster import read_gray, read_rgba
    from tasks.common.scores import iou
    from tasks.image.segment_net import segment_net

    rgb, _ = read_rgba(CHAR1 / "texture.png", "texture")
    given = read_gray(CHAR1 / "mask.png", "mask") > 127
    seg = segment_net(rgb)
    assert seg.mask.shape == given.shape and seg.characters >= 1
    assert iou(seg.mask, given) >= CHAR1_MIN_IOU


def test_auto_keeps_the_classical_mask_unless_it_flooded_or_lost_the_character() -> None:
    from tasks.image.segment import Segmentation
    from tasks.image.segment_net import choose

    net = np.zeros((50, 50), bool)
    net[10:40, 10:30] = True
    close = net.copy()
    close[10:40, 30] = True  # a pixel-wide edge difference: agree
    lost = np.zeros_like(net)
    lost[10:14, 10:14] = True
    flooded = np.ones_like(net)
    shifted = np.roll(net, 12, axis=1)  # disagrees, but of the same size: keep the classical edge
    for mask, want in ((close, "classical"), (lost, "net"), (flooded, "net"), (shifted, "classical")):
        assert choose(Segmentation(mask, 1), Segmentation(net, 1))[1] == want
