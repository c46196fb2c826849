"""The keypoint network (issue 11): shapes, decoding, augmentation geometry, a tiny training run,
determinism, the shipped weights, and prepare's confidence output."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.task import TaskContext
from tasks.common.joints import JOINT_NAMES, PARENTS
from tasks.evaluation.joint_scores import character_height, joint_errors, mean_error, pck, summarise_joints

ROOT = Path(__file__).resolve().parents[2]
CHAR1 = ROOT / "examples" / "characters" / "char1"


def stick_figure(rng: np.random.Generator, side: int = 160) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A random stick character: (side, side, 3) uint8 drawing, (side, side) bool mask, (16, 2) joints."""
    cx, top = side / 2 + rng.uniform(-8, 8), side * 0.15
    s = side * rng.uniform(0.7, 0.8)
    j = {"neck": (cx, top + 0.1 * s), "torso": (cx, top + 0.3 * s), "hip": (cx, top + 0.5 * s),
         "root": (cx, top + 0.55 * s)}
    for sign, side_name in ((-1, "right"), (1, "left")):
        sh = (cx + sign * 0.1 * s, top + 0.27 * s)
        el = (sh[0] + sign * rng.uniform(0.08, 0.15) * s, sh[1] + rng.uniform(-0.05, 0.12) * s)
        ha = (el[0] + sign * rng.uniform(0.05, 0.12) * s, el[1] + rng.uniform(-0.1, 0.12) * s)
        hp = (cx + sign * 0.06 * s, top + 0.55 * s)
        kn = (hp[0] + sign * rng.uniform(0.0, 0.06) * s, hp[1] + 0.2 * s)
        ft = (kn[0] + sign * rng.uniform(0.0, 0.05) * s, kn[1] + 0.2 * s)
        j.update({f"{side_name}_shoulder": sh, f"{side_name}_elbow": el, f"{side_name}_hand": ha,
                  f"{side_name}_hip": hp, f"{side_name}_knee": kn, f"{side_name}_foot": ft})
    xy = np.array([j[n] for n in JOINT_NAMES])
    mask = np.zeros((side, side), np.uint8)
    idx = {n: i for i, n in enumerate(JOINT_NAMES)}
    for n, p in PARENTS.items():
        if p is not None:
            a, b = (tuple(int(round(v)) for v in xy[idx[k]]) for k in (n, p))
            cv2.line(mask, a, b, 1, 5)
    cv2.circle(mask, tuple(int(round(v)) for v in xy[idx["neck"]]), int(0.08 * s), 1, -1)
    rgb = np.full((side, side, 3), 235, np.uint8)
    rgb[mask > 0] = rng.integers(0, 200, 3)
    return rgb, mask > 0, xy


def write_samples(root: Path, count: int, seed: int = 0) -> Path:
    """Write `count` stick characters as synth_bipeds-style seed directories with an index.json."""
    rng = np.random.default_rng(seed)
    root.mkdir(parents=True)
    for k in range(count):
        rgb, mask, xy = stick_figure(rng)
        d = root / f"{k:06d}"
        d.mkdir()
        cv2.imwrite(str(d / "drawing.png"), rgb[:, :, ::-1])
        cv2.imwrite(str(d / "mask.png"), mask.astype(np.uint8) * 255)
        (d / "meta.json").write_text(json.dumps({"joints": {"2d": {n: list(map(float, p)) for n, p in
                                                                   zip(JOINT_NAMES, xy)}}}))
    (root / "index.json").write_text(json.dumps({"seeds": list(range(count))}))
    return root


def test_import_does_not_load_torch() -> None:
    code = ("import sys, tasks.image.keypoint_net, tasks.training.train_keypoints, tasks.evaluation.eval_keypoints, "
            "tasks.evaluation.joint_scores, tasks.image.prepare; assert 'torch' not in sys.modules")
    subprocess.run([sys.executable, "-c", code], check=True, cwd=ROOT)


def test_scores() -> None:
    gt = np.zeros((4, 2))
    pred = np.array([[0, 0], [3, 4], [0, 9.9], [20, 0]], float)
    assert np.allclose(joint_errors(pred, gt), [0, 5, 9.9, 20])
    assert pck(pred, gt, 100.0) == 0.75 and pck(pred, gt, 100.0, thr=0.05) == 0.5
    assert mean_error(pred, gt) == pytest.approx(34.9 / 4)
    m = np.zeros((10, 10), bool)
    m[2:7, 3] = True
    assert character_height(m) == 5.0
    s = summarise_joints([pred, gt], [gt, gt], [100.0, 100.0], ("a", "b", "c", "d"))
    assert s["pck"] == 0.875 and s["per_joint"]["d"]["pck"] == 0.5


@pytest.mark.parametrize("stride", [2, 4, 8])
def test_net_shapes(stride: int) -> None:
    import torch

    from tasks.image.keypoint_net import build, n_parameters

    model = build(size=64, stride=stride, width=8)
    assert model(torch.zeros(2, 4, 64, 64)).shape == (2, 16, 64 // stride, 64 // stride)
    assert 5_000 < n_parameters(build()) < 1_000_000


def test_decode_and_pixel_mapping() -> None:
    from tasks.image.keypoint_net import FLIP_INDEX, cells_to_pixels, decode, pixels_to_cells

    h = 32
    g = np.arange(h)
    prob = np.zeros((16, h, h))
    true = np.random.default_rng(1).uniform(3, h - 4, (16, 2))
    for j, (x, y) in enumerate(true):
        prob[j] = np.exp(-0.5 * ((g[None] - x) ** 2 + (g[:, None] - y) ** 2) / 0.8 ** 2)
        prob[j] /= prob[j].sum()
    xy, conf = decode(prob)
    assert np.abs(xy - true).max() < 0.15 and (conf > 0.9).all() and (conf <= 1).all()
    flat = np.full((16, h, h), 1 / h**2)
    assert (decode(flat)[1] < 0.05).all()
    px = cells_to_pixels(xy, 4, 128, 512)
    assert np.allclose(pixels_to_cells(px, 4, 128, 512), xy)
    assert np.allclose(cells_to_pixels(np.array([[0.0, h - 1.0]]), 4, 128, 512), [[7.5, 503.5]])
    assert sorted(FLIP_INDEX) == list(range(16)) and all(FLIP_INDEX[FLIP_INDEX[i]] == i for i in range(16))
    assert JOINT_NAMES[FLIP_INDEX[JOINT_NAMES.index("left_hand")]] == "right_hand"


def test_augment_keeps_joints_on_the_body() -> None:
    from tasks.training.train_keypoints import TrainKeypointsParams, augment, targets

    rng = np.random.default_rng(3)
    p = TrainKeypointsParams(mask_jitter=0.0)
    for _ in range(20):
        rgb, mask, xy = stick_figure(rng, 128)
        img, m, out = augment(rgb, mask.astype(np.float32), xy, p, rng)
        assert img.shape == (128, 128, 3) and m.shape == (128, 128)
        xs, ys = np.rint(out).astype(int).T
        ok = (xs >= 0) & (xs < 128) & (ys >= 0) & (ys < 128)
        assert m[ys[ok], xs[ok]].min() > 0.3  # the joints moved with the drawing
        # the character's right (JOINT_NAMES' right_*) stays on the viewer's left after any mirror
        assert out[JOINT_NAMES.index("right_hand"), 0] < out[JOINT_NAMES.index("left_hand"), 0]
    t = targets(xy[None] * 128 / 160, 128, 4, 1.0)
    assert t.shape == (1, 16, 32, 32) and np.allclose(t.sum((2, 3)), 1)


def test_training_crop_is_prepares() -> None:
    from tasks.common.raster import read_mask, read_rgba
    from tasks.image.prepare import prepare_arrays
    from tasks.training.train_keypoints import crop_like_prepare

    rgb, _ = read_rgba(CHAR1 / "texture.png", "drawing")
    mask = read_mask(CHAR1 / "mask.png", "mask")
    xy = np.array([[10.0, 5.0]] + [[200.0, 300.0]] * 15)  # one joint off the mask widens the crop
    p = prepare_arrays(rgb, mask, xy, 512, 0.05)
    d, m, j = crop_like_prepare(rgb, mask, xy)
    assert np.array_equal(d, p.drawing) and np.array_equal(m, p.mask) and np.allclose(j, p.joints)


def test_tiny_training_lowers_the_loss() -> None:
    import torch

    from tasks.image.keypoint_net import build
    from tasks.training.train_keypoints import TrainKeypointsParams, heatmap_loss, make_batch

    torch.manual_seed(0)
    rng = np.random.default_rng(0)
    p = TrainKeypointsParams(size=64, width=8)
    arrays = {"rgb": [], "mask": [], "joints": []}
    for _ in range(4):
        rgb, mask, xy = stick_figure(rng, 64)
        arrays["rgb"].append(rgb)
        arrays["mask"].append(mask.astype(np.float32))
        arrays["joints"].append(xy)
    x, t = (torch.from_numpy(a) for a in make_batch({k: np.stack(v) for k, v in arrays.items()},
                                                    np.arange(4), p, rng))
    model = build(size=64, stride=4, width=8)
    opt = torch.optim.AdamW(model.parameters(), lr=3e-3)
    losses = []
    for _ in range(25):
        loss = heatmap_loss(model(x), t)
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.8 * losses[0]


def _train(out: Path, data: Path, seed: int) -> dict:
    from tasks.training.train_keypoints import TrainKeypointsParams, train_keypoints

    out.mkdir(parents=True)
    p = TrainKeypointsParams(seed=seed, steps=4, batch=4, size=64, width=8, val_seeds=2, eval_every=2)
    train_keypoints(TaskContext(out=out), p, data)
    return json.loads((out / "metrics.json").read_text())


def test_training_task_is_deterministic(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import torch

    from tasks.image.keypoint_net import predict_joints

    monkeypatch.setenv("SPINUP_THREADS", "1")
    data = write_samples(tmp_path / "data", 8)
    a, b, c = (_train(tmp_path / n, data, s) for n, s in (("a", 0), ("b", 0), ("c", 1)))
    assert a["train_samples"] == 6 and a["val_samples"] == b["val_samples"] and len(a["curve"]) == 2
    wa, wb, wc = (torch.load(tmp_path / n / "weights.pt", weights_only=True)["state_dict"] for n in "abc")
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    assert not all(torch.equal(wa[k], wc[k]) for k in wa)
    rgb, mask, _ = stick_figure(np.random.default_rng(5), 160)
    xy, conf = predict_joints(rgb, mask, tmp_path / "a")
    assert xy.shape == (16, 2) and conf.shape == (16,)


def test_shipped_weights() -> None:
    from tasks.common.shipped import WEIGHTS, shipped

    SHIPPED = WEIGHTS / "keypoints.pt"

    assert shipped("keypoints.pt") == SHIPPED  # present, and its digest matches the pin
    assert SHIPPED.stat().st_size <= 10 * 2**20


def test_predict_on_a_bundled_character() -> None:
    from tasks.common.raster import read_mask, read_rgba
    from tasks.common.shipped import shipped
    from tasks.image.keypoint_net import predict_joints

    SHIPPED = shipped("keypoints.pt")
    from tasks.image.prepare import prepare_arrays

    rgb, _ = read_rgba(CHAR1 / "texture.png", "drawing")
    p = prepare_arrays(rgb, read_mask(CHAR1 / "mask.png", "mask"), None, 512, 0.05, "skeleton")
    xy, conf = predict_joints(p.drawing, p.mask, SHIPPED)
    assert xy.shape == (16, 2) and np.isfinite(xy).all() and (xy >= 0).all() and (xy <= 511).all()
    assert conf.shape == (16,) and (conf >= 0).all() and (conf <= 1).all()
    again, _ = predict_joints(p.drawing, p.mask, SHIPPED)
    assert np.array_equal(xy, again)


def test_prepare_writes_confidence_and_rings(tmp_path: Path) -> None:
    from tasks.image.prepare import PrepareParams, prepare

    docs = {}
    for name, kw in (("given", {"joints": CHAR1 / "char_cfg.yaml"}), ("net", {}), ("skeleton", {})):
        out = tmp_path / name
        out.mkdir()
        model = "skeleton" if name == "skeleton" else "net"
        prepare(TaskContext(out=out), PrepareParams(joints_model=model), drawing=CHAR1 / "texture.png",
                mask=CHAR1 / "mask.png", **kw)
        docs[name] = json.loads((out / "joints.json").read_text())
    assert docs["given"]["confidence"] == {n: 1.0 for n in JOINT_NAMES} and docs["given"]["joints_method"] == "given"
    for name in ("net", "skeleton"):
        assert docs[name]["joints_method"] == name and list(docs[name]["confidence"]) == list(JOINT_NAMES)
        assert all(0 <= c <= 1 for c in docs[name]["confidence"].values())


def test_low_confidence_ring() -> None:
    from tasks.image.keypoint_net import mark_low_confidence

    img = np.full((64, 64, 3), 255, np.uint8)
    xy = np.tile([[32.0, 32.0]], (16, 1))
    same = mark_low_confidence(img, xy, np.ones(16), 2)
    ring = mark_low_confidence(img, xy, np.r_[0.1, np.ones(15)], 2)
    assert np.array_equal(same, img)
    assert (ring[32, 38] == (230, 0, 0)).all() or ring[32, 38, 0] > 150 > ring[32, 38, 1]
    assert (ring[32, 32] == 255).all()  # hollow


@pytest.mark.parametrize("method", ["auto", "net"])
def test_estimate_survives_odd_masks(method: str) -> None:
    from tasks.common.shipped import shipped
    from tasks.image.keypoint_net import estimate

    SHIPPED = shipped("keypoints.pt")

    rng = np.random.default_rng(2)
    masks = {"pixel": np.zeros((256, 256), bool), "full": np.ones((256, 256), bool),
             "noise": rng.random((256, 256)) < 0.3}
    masks["pixel"][100, 30] = True
    for name, mask in masks.items():
        drawing = np.where(mask[..., None], 40, 230).astype(np.uint8).repeat(3, 2)
        xy, conf, used = estimate(drawing, mask, method, SHIPPED)
        assert xy.shape == (16, 2) and np.isfinite(xy).all() and used in ("net", "skeleton"), name
        assert ((conf >= 0) & (conf <= 1)).all()
        xs, ys = np.rint(xy).astype(int).T
        assert mask[ys, xs].all(), name
    with pytest.raises(Exception, match="keypoint weights"):
        estimate(masks["full"].astype(np.uint8)[..., None].repeat(3, 2), masks["full"], "net", None)
