"""FFC-ResNet contour detector: shapes, global receptive field, metrics, training, weights, the task.

Stand-in data (blobs with a dark outline and unlabelled interior lines on noisy paper) is written
in synth_bipeds' layout, so none of this depends on the real generator.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.scores import mask_scores, summarise
from tasks.image.contour_mask import ContourMaskParams, contour_mask, load_model, predict
from tasks.image.ffc_resnet import FORMAT, build
from tasks.training.train_contour import TrainContourParams, train_contour

TINY = dict(width=8, blocks=1, downsamples=2, max_width=16)  # small enough for a CPU test


def standin_sample(seed: int, size: int = 128) -> dict[str, np.ndarray]:
    """One stand-in drawing: drawing, albedo (S, S, 3) uint8; mask, contour, silhouette, edges (S, S) bool."""
    rng = np.random.default_rng(seed)
    sil = np.zeros((size, size), np.uint8)
    for _ in range(int(rng.integers(1, 4))):
        c = (int(rng.integers(size // 3, 2 * size // 3)), int(rng.integers(size // 3, 2 * size // 3)))
        axes = (int(rng.integers(size // 8, size // 3)), int(rng.integers(size // 8, size // 3)))
        cv2.ellipse(sil, c, axes, float(rng.uniform(0, 180)), 0, 360, 1, -1)
    sil = sil > 0
    thick = int(rng.integers(2, 6))
    inner = cv2.erode(sil.astype(np.uint8), np.ones((2 * thick + 1,) * 2, np.uint8)) > 0
    ring = sil & ~inner
    paper = np.clip(rng.normal(240, 6, (size, size, 3)), 0, 255)
    img = np.where(sil[:, :, None], rng.uniform(90, 255, 3), paper)
    lines = np.zeros((size, size), np.uint8)
    for _ in range(2):
        p, q = rng.integers(size // 3, 2 * size // 3, (2, 2))
        cv2.line(lines, tuple(map(int, p)), tuple(map(int, q)), 1, int(rng.integers(1, 4)))
    ink = rng.uniform(0, 70, 3)
    img[(lines > 0) & inner] = ink
    albedo = np.where(sil[:, :, None], img, 255).astype(np.uint8)
    img[ring] = ink
    mask = cv2.dilate(sil.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    edges = sil & ~(cv2.erode(sil.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    return {"drawing": img.astype(np.uint8), "mask": mask, "contour": ring, "albedo": albedo, "silhouette": sil,
            "edges": edges}


def write_standin(root: Path, seeds: list[int], size: int = 128) -> Path:
    """Write stand-in samples as one synth_bipeds output under `root`; returns `root`."""
    root.mkdir(parents=True, exist_ok=True)
    (root / "index.json").write_text(json.dumps({"seeds": seeds, "resolution": size}))
    for s in seeds:
        d = root / f"{s:06d}"
        d.mkdir()
        smp = standin_sample(s, size)
        for k in ("drawing", "albedo"):
            cv2.imwrite(str(d / f"{k}.png"), smp[k][:, :, ::-1])
        for k in ("mask", "contour", "silhouette", "edges"):
            cv2.imwrite(str(d / f"{k}.png"), smp[k].astype(np.uint8) * 255)
    return root


@pytest.fixture(scope="module")
def standin(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A data directory of two synth outputs (0/, 1/) with 6 stand-in samples."""
    root = tmp_path_factory.mktemp("data")
    write_standin(root / "0", [0, 1, 2, 3])
    write_standin(root / "1", [4, 5])
    return root


def digest(path: Path) -> str:
    """Hash a weights file's tensors (not the zip container)."""
    sd = torch.load(path, weights_only=True)["state_dict"]
    h = hashlib.sha256()
    for k in sorted(sd):
        h.update(k.encode() + sd[k].numpy().tobytes())
    return h.hexdigest()


# Model --------------------------------------------------------------------------------------------

@pytest.mark.parametrize("size", [(32, 32), (64, 96), (128, 64)])
def test_output_size_equals_input_size(size: tuple[int, int]) -> None:
    model = build(**TINY).eval()
    with torch.no_grad():
        assert model(torch.zeros(2, 4, *size)).shape == (2, 1, *size)


@pytest.mark.parametrize("ratio,far", [(0.75, True), (0.0, False)])
def test_spectral_branch_sees_the_far_corner(ratio: float, far: bool) -> None:
    torch.manual_seed(0)
    model = build(width=8, blocks=1, downsamples=2, max_width=16, ratio=ratio).eval()
    x = torch.randn(1, 4, 96, 96, requires_grad=True)
    model(x)[0, 0, 48, 48].backward()
    corner = x.grad[0, :, :8, :8].abs().sum().item()
    assert (corner > 0) == far  # without the spectral branch a 1-block net's receptive field is local


def test_fused_inference_equals_eval_model() -> None:
    from tasks.image.ffc_resnet import fuse_for_inference

    torch.manual_seed(0)
    model = build(**TINY)
    model.train()
    for _ in range(3):  # give the batch norms non-trivial running statistics
        model(torch.randn(2, 4, 64, 64))
    model.eval()
    x = torch.randn(1, 4, 64, 64)
    with torch.no_grad():
        ref = model(x)
        fused = fuse_for_inference(model)(x)
    assert torch.allclose(ref, fused, atol=1e-4)


# Metrics ------------------------------------------------------------------------------------------

def test_metrics_by_hand() -> None:
    truth = np.array([[1, 1, 0, 0], [1, 0, 0, 0]], bool)
    pred = np.array([[1, 0, 1, 0], [1, 0, 0, 1]], bool)  # tp 2, fp 2, fn 1
    s = mask_scores(pred, truth)
    assert s["precision"] == pytest.approx(0.5)
    assert s["recall"] == pytest.approx(2 / 3)
    assert s["f1"] == pytest.approx(2 * 2 / (2 * 2 + 2 + 1))
    assert s["iou"] == pytest.approx(2 / 5)


def test_metrics_empty_masks() -> None:
    empty, full = np.zeros((3, 3), bool), np.ones((3, 3), bool)
    assert mask_scores(empty, empty) == {"precision": 1.0, "recall": 1.0, "f1": 1.0, "iou": 1.0}
    s = mask_scores(empty, full)  # found nothing of something
    assert (s["precision"], s["recall"], s["f1"], s["iou"]) == (1.0, 0.0, 0.0, 0.0)
    s = mask_scores(full, empty)  # claimed something of nothing
    assert (s["precision"], s["recall"], s["f1"], s["iou"]) == (0.0, 1.0, 0.0, 0.0)
    with pytest.raises(ValueError):
        mask_scores(empty, np.zeros((2, 2), bool))


def test_summary_pools_counts() -> None:
    s = summarise([(2, 0, 0), (0, 2, 2)])
    assert s["f1"] == pytest.approx(4 / 8) and s["mean_f1"] == pytest.approx(0.5) and s["images"] == 2


# Training -----------------------------------------------------------------------------------------

def small_params(**kw) -> TrainContourParams:
    base = dict(steps=2, batch=2, crop=64, val_seeds=2, eval_every=1, bf16=False, **TINY)
    return TrainContourParams(**{**base, **kw})


def test_training_reduces_the_loss(standin: Path, tmp_path: Path) -> None:
    train_contour(TaskContext(out=tmp_path), small_params(steps=30, eval_every=10, lr=5e-3), standin)
    doc = json.loads((tmp_path / "metrics.json").read_text())
    losses = [p["loss"] for p in doc["curve"]]
    assert losses[-1] < 0.8 * losses[0], losses
    assert doc["parameters"] > 0 and doc["train_samples"] == 4 and len(doc["val_samples"]) == 2
    assert set(doc["val"]) >= {"precision", "recall", "f1", "iou"}
    assert all(v.dtype == torch.float16 for v in torch.load(tmp_path / "weights.pt")["state_dict"].values()
               if v.is_floating_point())


def test_training_is_deterministic(standin: Path, tmp_path: Path) -> None:
    for run in ("a", "b", "c"):
        (tmp_path / run).mkdir()
        train_contour(TaskContext(out=tmp_path / run), small_params(restroke_every=1, seed=int(run == "c")), standin)
    a, b, c = (digest(tmp_path / run / "weights.pt") for run in ("a", "b", "c"))
    assert a == b and a != c


# Weights and the task -----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def weights(standin: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("trained")
    train_contour(TaskContext(out=out), small_params(steps=3), standin)
    return out / "weights.pt"


def test_weights_round_trip(weights: Path, tmp_path: Path) -> None:
    smp = standin_sample(7, 96)
    a = predict(load_model(weights), smp["drawing"], smp["mask"])
    copy = tmp_path / "copy.pt"
    copy.write_bytes(weights.read_bytes())
    b = predict(load_model(copy), smp["drawing"], smp["mask"])
    assert a.shape == (96, 96) and a.dtype == np.float32
    assert np.array_equal(a, b) and not a[~smp["mask"]].any()


def test_predict_pads_odd_sizes(weights: Path) -> None:
    smp = standin_sample(8, 128)
    prob = predict(load_model(weights), smp["drawing"][:101, :75], smp["mask"][:101, :75])
    assert prob.shape == (101, 75)


def bad_weights(tmp_path: Path) -> dict[str, Path]:
    files = {"missing": tmp_path / "none.pt", "garbage": tmp_path / "garbage.pt", "format": tmp_path / "other.pt",
             "config": tmp_path / "config.pt"}
    files["garbage"].write_bytes(b"\x00not a torch file" * 10)
    torch.save({"format": "something-else", "state_dict": {}}, files["format"])
    torch.save({"format": FORMAT, "config": dict(TINY), "state_dict": {"x": torch.zeros(1)}}, files["config"])
    return files


@pytest.mark.parametrize("kind", ["missing", "garbage", "format", "config"])
def test_bad_weights_are_refused(kind: str, tmp_path: Path) -> None:
    path = bad_weights(tmp_path)[kind]
    with pytest.raises(InputError) as info:
        load_model(path)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith("weights:") and str(path) in msg


def test_contour_mask_task(weights: Path, tmp_path: Path) -> None:
    smp = standin_sample(9, 128)
    prepared, out = tmp_path / "prepared", tmp_path / "out"
    prepared.mkdir()
    out.mkdir()
    cv2.imwrite(str(prepared / "drawing.png"), smp["drawing"][:, :, ::-1])
    cv2.imwrite(str(prepared / "mask.png"), smp["mask"].astype(np.uint8) * 255)
    contour_mask(TaskContext(out=out), ContourMaskParams(threshold=0.3), prepared=prepared, weights=weights)
    mc = cv2.imread(str(out / "contour_mask.png"), cv2.IMREAD_UNCHANGED)
    assert mc.shape == (128, 128) and set(np.unique(mc)) <= {0, 255}
    assert not (mc[~smp["mask"]]).any()
    assert cv2.imread(str(out / "overlay.png")).shape == (128, 128, 3)
