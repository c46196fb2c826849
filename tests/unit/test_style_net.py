"""Stylisation U-Nets (paper §3.4): RIC convolution, generator, patch training, the three tasks.

Toy keyframes (64², a coloured blob, a striped "drawing" with a dark outline) are written in
tasks.common.frames layout here, so nothing depends on the renderer or synth_bipeds.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from pydantic import ValidationError

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.scores import masked_scores
from tasks.style.style_net import build, discriminator, fuse_for_inference, perceptual_features, pick_device, ric_conv
from tasks.style.style_training import (
    infer,
    load_weights,
    patch_centres,
    split_holdout,
    texture_input,
    to_signed,
    to_uint8,
    train_patches,
)

TINY = dict(widths=(4, 8, 8, 8, 8, 4), blocks=1, k_outer=3, smoothers=1)
FAST = dict(width=4, blocks=1, smoothers=1, steps=60, batch=16, patch=16, tile=32, holdout=0.2, eval_every=20, patience=10)


pytestmark = pytest.mark.usefixtures("one_torch_thread")


def disc_mask(n: int, radius: float) -> np.ndarray:
    yy, xx = np.mgrid[0:n, 0:n] - (n - 1) / 2
    return np.hypot(yy, xx) <= radius


def toy(size: int = 64) -> dict[str, np.ndarray]:
    """Keyframe F (flat colours), mask, pos, edge; targets clean (F recoloured, shaded rim) and drawing (+ dark outline)."""
    import cv2

    mask = np.zeros((size, size), np.uint8)
    cv2.ellipse(mask, (size // 2, size // 2), (size // 3, size // 4), 20, 0, 360, 1, -1)
    mask = mask > 0
    color = np.full((size, size, 3), 255, np.uint8)
    color[mask] = (200, 80, 60)
    color[mask & (np.arange(size)[None, :] > size // 2)] = (60, 160, 90)
    yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
    pos = np.stack([xx / size, 1 - yy / size], -1) * mask[..., None]
    edge = cv2.Canny(mask.astype(np.uint8) * 255, 50, 150) > 0
    rim = mask & ~(cv2.erode(mask.astype(np.uint8), np.ones((7, 7), np.uint8)) > 0)
    clean = color.copy()  # the "style": warmer fills with a shaded rim (local, so learnable from F and the mask)
    clean[mask] = np.clip(clean[mask] * np.array([1.1, 0.85, 0.7]) + 20, 0, 255).astype(np.uint8)
    clean[rim] = (clean[rim] * 0.6).astype(np.uint8)
    drawing = clean.copy()
    ring = cv2.dilate(edge.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    drawing[ring] = (30, 30, 90)
    return dict(color=color, mask=mask, pos=pos.astype(np.float32), edge=edge, clean=clean, drawing=drawing,
                dmask=mask | ring)


def write_toy(root: Path, t: dict, frames: int = 1) -> dict[str, Path]:
    from tasks.common.frames import Frame, write_frame, write_index
    from tasks.common.raster import write_png

    d = {k: root / k for k in ("keyframe", "inpainted", "prepared", "frames")}
    for p in d.values():
        p.mkdir(parents=True)
    f = Frame(color=t["color"], mask=t["mask"], pos=t["pos"], edge=t["edge"], depth=t["mask"].astype(np.float32))
    write_frame(d["keyframe"], 0, f, 1000.0)
    write_index(d["keyframe"], 1, t["mask"].shape[0], 1.0, depth_scale=1000.0)
    for i in range(frames):
        g = f if i == 0 else Frame(*(np.ascontiguousarray(np.rot90(a, i)) for a in
                                     (f.color, f.mask, f.pos, f.edge, f.depth)))
        write_frame(d["frames"], i, g, 1000.0)
    write_index(d["frames"], frames, t["mask"].shape[0], 12.0, depth_scale=1000.0)
    write_png(d["inpainted"] / "inpainted.png", t["clean"])
    write_png(d["prepared"] / "drawing.png", t["drawing"])
    write_png(d["prepared"] / "mask.png", t["dmask"])
    return d


@pytest.mark.parametrize("rank", [0, 8, 15])
def test_ric_layer_rotates_with_its_input(rank):
    torch.manual_seed(0)
    x = torch.randn(2, 3, 32, 32)
    disc = torch.from_numpy(disc_mask(32, 13))
    ric = ric_conv(3, 5, rank=rank)
    plain = torch.nn.Conv2d(3, 5, 3, padding=1, bias=False)
    with torch.no_grad():
        for k in (1, 2):
            rx = torch.rot90(x, k, (2, 3))
            err = (torch.rot90(ric(x), k, (2, 3)) - ric(rx)).abs()[..., disc].max()
            perr = (torch.rot90(plain(x), k, (2, 3)) - plain(rx)).abs()[..., disc].max()
            scale = ric(x).abs()[..., disc].mean()
            assert err < 1e-4 * scale, (k, err, scale)
            assert perr > 0.3 * plain(x).abs().mean(), (k, perr)


def test_ric_low_rank_matches_grid_sample():
    torch.manual_seed(1)
    x = torch.randn(1, 4, 24, 24)
    exact, low = ric_conv(4, 3, rank=0), ric_conv(4, 3, rank=15)
    low.weight.data.copy_(exact.weight.data)
    with torch.no_grad():
        a, b = exact(x), low(x)
    assert a.shape == (1, 3, 24, 24) and (a - b).abs().max() < 1e-4 * a.abs().max()


def ric_tap_positions(rank: int, n: int) -> torch.Tensor:
    """(9 slots, 2, n, n): where each 3×3 kernel slot of a RIC conv samples, (x, y) in pixels, read through the layer.

    The input is the two pixel-coordinate ramps x and y, which bilinear sampling reproduces exactly, and output
    channel 2·s + c weighs only slot s (row-major) of ramp c: the output is then the tap's own position."""
    ric = ric_conv(2, 18, rank=rank)
    w = torch.zeros(18, 2, 3, 3)
    for s in range(9):
        for c in range(2):
            w[2 * s + c, c, s // 3, s % 3] = 1.0
    ric.weight.data.copy_(w)
    yy, xx = torch.meshgrid(torch.arange(n, dtype=torch.float32), torch.arange(n, dtype=torch.float32), indexing="ij")
    with torch.no_grad():
        return ric(torch.stack([xx, yy])[None])[0].view(9, 2, n, n)


@pytest.mark.parametrize("rank", [0, 15])
def test_ric_outer_taps_lie_on_the_unit_circle_at_the_polar_angle_plus_k_quarter_turns(rank):
    # Mo et al.'s definition: slot s of the 3×3 kernel, at rest angle φ_s = atan2(row - 1, col - 1) (y down:
    # 0 = east, π/4 = south-east, ...), samples p + (cos(θ + φ_s), sin(θ + φ_s)), θ the polar angle of p about
    # the map centre.
    n = 21
    taps = ric_tap_positions(rank, n).double()
    yy, xx = torch.meshgrid(torch.arange(n, dtype=torch.float64), torch.arange(n, dtype=torch.float64), indexing="ij")
    theta = torch.atan2(yy - (n - 1) / 2, xx - (n - 1) / 2)
    inner = (slice(1, n - 1), slice(1, n - 1))  # taps of the outermost ring reach past the map: border clamping
    for s in range(9):
        r, c = divmod(s, 3)
        dx, dy = taps[s, 0] - xx, taps[s, 1] - yy
        if s == 4:
            assert dx[inner].abs().max() < 1e-4 and dy[inner].abs().max() < 1e-4  # the centre tap stays put
            continue
        phi = np.arctan2(r - 1, c - 1)
        assert (torch.hypot(dx, dy)[inner] - 1).abs().max() < 1e-4, s  # radius 1, diagonals included (not √2)
        assert (dx - torch.cos(theta + phi))[inner].abs().max() < 1e-4, s
        assert (dy - torch.sin(theta + phi))[inner].abs().max() < 1e-4, s


@pytest.mark.parametrize("rank", [0, 15])
def test_ric_east_of_the_centre_is_a_plain_conv_and_the_kernel_turns_with_the_polar_angle(rank):
    # On the ray east of the centre θ = 0: the axis taps land on the plain conv's neighbours, so a RIC conv whose
    # diagonal slots are zero (they are interpolated at radius 1, not √2) is exactly a plain 3×3 conv there; on
    # the rays south / west / north (θ = π/2, π, -π/2) it is the plain conv with the kernel turned by θ.
    torch.manual_seed(2)
    n, m = 25, 12  # odd: the centre is a pixel, and each ray is a row or column
    x = torch.randn(1, 3, n, n)
    w = torch.randn(4, 3, 3, 3)
    w[..., [0, 0, 2, 2], [0, 2, 0, 2]] = 0
    ric = ric_conv(3, 4, rank=rank)
    ric.weight.data.copy_(w)
    rays = {0: (m, slice(m + 1, n - 1)), 1: (slice(m + 1, n - 1), m), 2: (m, slice(1, m)), 3: (slice(1, m), m)}
    with torch.no_grad():
        y = ric(x)
        for quarter, (rows, cols) in rays.items():
            turned = torch.zeros_like(w)
            for r in range(3):
                for c in range(3):
                    dx, dy = c - 1, r - 1
                    for _ in range(quarter):  # a quarter turn, y down: east -> south -> west -> north
                        dx, dy = -dy, dx
                    turned[..., 1 + dy, 1 + dx] = w[..., r, c]
            plain = torch.nn.functional.conv2d(x, turned, padding=1)
            err = (y - plain)[..., rows, cols].abs().max()
            assert err < 1e-5 * plain.abs().max(), (quarter, err)
        assert (y - torch.nn.functional.conv2d(x, w, padding=1))[..., 1:m, m].abs().max() > 0.1  # north: not unturned


@pytest.mark.parametrize("cfg", [TINY, {**TINY, "ric": "all"}, {**TINY, "ric": "inner", "residual": True},
                                 {**TINY, "k_outer": 7, "in_channels": 7}])
def test_generator_shapes_and_range(cfg):
    torch.manual_seed(0)
    net = build(**cfg)
    x = torch.rand(2, cfg.get("in_channels", 6), 32, 48) * 2 - 1
    y = net(x)
    assert y.shape == (2, 3, 32, 48) and y.min() >= -1 and y.max() <= 1
    assert net.multiple == 4 and net.config["widths"] == list(TINY["widths"])
    net.eval()
    with torch.no_grad():
        ref = net(x)
        fused = fuse_for_inference(net)(x)
    assert (ref - fused).abs().max() < 1e-4


def test_generator_rejects_bad_config():
    with pytest.raises(ValueError):
        build(widths=(4, 8))
    with pytest.raises(ValueError):
        build(colour=1)
    with pytest.raises(ValueError):
        build(ric="sometimes")


def test_discriminator_and_perceptual_features(tmp_path):
    d = discriminator(12, 2)
    assert d(torch.zeros(3, 3, 32, 32)).shape == (3, 1, 7, 7)
    assert perceptual_features("none") is None
    rnd = perceptual_features("random", seed=3)
    again = perceptual_features("random", seed=3)
    x = torch.rand(1, 3, 16, 16) * 2 - 1
    fa, fb = rnd(x), again(x)
    assert [f.shape[1] for f in fa] == [64, 64, 128] and all(torch.equal(a, b) for a, b in zip(fa, fb))
    assert not any(p.requires_grad for p in rnd.parameters())
    # a torchvision-style VGG19 state dict from a local file
    state = {f"features.{i}.{p}": torch.randn(s) for i, shp in ((0, (64, 3, 3, 3)), (2, (64, 64, 3, 3)),
                                                             (5, (128, 64, 3, 3)))
             for p, s in (("weight", shp), ("bias", shp[:1]))}
    torch.save(state, tmp_path / "vgg19.pth")
    from tasks.style.style_training import read_vgg

    vgg = perceptual_features("vgg", state=read_vgg(tmp_path))
    assert torch.equal(vgg.c3.weight, state["features.5.weight"])
    with pytest.raises(InputError, match="features.5"):
        perceptual_features("vgg", state={k: v for k, v in state.items() if not k.startswith("features.5")})
    with pytest.raises(InputError):
        perceptual_features("vgg")


def test_pick_device(monkeypatch):
    monkeypatch.setenv("SPINUP_DEVICE", "cpu")
    assert pick_device() == "cpu"
    monkeypatch.setenv("SPINUP_DEVICE", "auto")
    assert pick_device() == ("cuda" if torch.cuda.is_available() else "cpu")
    monkeypatch.setenv("SPINUP_DEVICE", "tpu")
    with pytest.raises(InputError, match="SPINUP_DEVICE"):
        pick_device()


def test_holdout_tiles_are_never_trained_on():
    t = toy(64)
    centres = patch_centres(t["mask"])
    tr, va, held = split_holdout(centres, (64, 64), 16, 16, 0.2, np.random.default_rng(0))
    assert held.any() and len(tr) and len(va)
    for r, c in tr:
        y0, x0 = np.clip(r - 8, 0, 48), np.clip(c - 8, 0, 48)
        assert not held[y0:y0 + 16, x0:x0 + 16].any()
    for r, c in va:
        y0, x0 = np.clip(r - 8, 0, 48), np.clip(c - 8, 0, 48)
        assert held[y0:y0 + 16, x0:x0 + 16].all()


@pytest.fixture
def cpu(monkeypatch):
    monkeypatch.setenv("SPINUP_DEVICE", "cpu")
    monkeypatch.setenv("SPINUP_THREADS", "1")  # tiny nets: one thread is as fast, and robust to a busy machine


def test_training_lowers_l1_and_is_deterministic(cpu):
    from tasks.style.train_texture import TrainTextureParams

    t = toy(64)
    p = TrainTextureParams(**FAST)
    x, y = texture_input(t["color"], t["mask"], t["pos"]), to_signed(t["clean"])
    centres = patch_centres(t["mask"])
    m1, rep = train_patches(p.net_config(), x, y, centres, p.train_settings())
    curve = rep["curve"]
    assert curve[-1]["l1"] < 0.7 * curve[0]["l1"], curve
    assert rep["best_val_l1"] is not None and rep["steps"] <= 60
    m2, _ = train_patches(p.net_config(), x, y, centres, p.train_settings())
    s1, s2 = m1.state_dict(), m2.state_dict()
    assert all(torch.equal(s1[k], s2[k]) for k in s1)
    m3, _ = train_patches(p.net_config(), x, y, centres, {**p.train_settings(), "seed": 1})
    assert not all(torch.equal(s1[k], m3.state_dict()[k]) for k in s1)
    a, b = infer(fuse_for_inference(m1), x), infer(m1, x)
    assert np.array_equal(a, b) and a.shape == (3, 64, 64)


def test_tasks_train_and_stylize(tmp_path, cpu):
    from tasks.style.stylize import StylizeParams, stylize
    from tasks.style.train_outline import TrainOutlineParams, train_outline
    from tasks.style.train_texture import TrainTextureParams, train_texture

    t = toy(64)
    d = write_toy(tmp_path, t, frames=3)
    outs = {k: tmp_path / "out" / k for k in ("texture", "outline", "stylize")}
    for o in outs.values():
        o.mkdir(parents=True)
    fast = {**FAST, "steps": 400, "lr": 3e-3, "patience": 30}
    train_texture(TaskContext(out=outs["texture"]), TrainTextureParams(**fast), d["keyframe"], d["inpainted"])
    train_outline(TaskContext(out=outs["outline"]), TrainOutlineParams(**fast), d["keyframe"], d["prepared"],
                  outs["texture"])
    for o in ("texture", "outline"):
        assert {"weights.pt", "train.json", "preview.png"} <= {p.name for p in outs[o].iterdir()}
        rep = json.loads((outs[o] / "train.json").read_text())
        assert rep["steps"] >= 1 and rep["config"]["widths"] == [4, 8, 16, 16, 16, 8]
    events = []
    ctx = TaskContext(out=outs["stylize"], emit=events.append)
    stylize(ctx, StylizeParams(batch=2, alpha_grow=1), d["frames"], outs["texture"], outs["outline"])
    doc = json.loads((outs["stylize"] / "stylized.json").read_text())
    assert doc == {"count": 3, "size": 64, "fps": 12.0}
    assert events and events[-1]["done"] == events[-1]["total"] == 2
    from tasks.common.raster import read_rgba

    o, alpha = read_rgba(outs["stylize"] / "frames" / "0000_stylized.png", "o")
    tex, _ = read_rgba(outs["stylize"] / "frames" / "0000_texture.png", "t")
    assert o.shape == (64, 64, 3) and alpha is not None and (alpha > 127).sum() >= t["mask"].sum()
    assert (outs["stylize"] / "frames" / "0002_stylized.png").is_file()
    region = t["dmask"]
    got = masked_scores(o, t["drawing"], region)
    base = masked_scores(t["color"], t["drawing"], region)
    assert got["l1"] < base["l1"], (got, base)
    assert masked_scores(tex, t["clean"], t["mask"])["l1"] < masked_scores(t["color"], t["clean"], t["mask"])["l1"]
    # stylize is deterministic: a second run gives the same bytes
    again = tmp_path / "again"
    again.mkdir()
    stylize(TaskContext(out=again), StylizeParams(batch=2, alpha_grow=1), d["frames"], outs["texture"],
            outs["outline"])
    for i in range(3):
        n = f"{i:04d}_stylized.png"
        assert (again / "frames" / n).read_bytes() == (outs["stylize"] / "frames" / n).read_bytes()


def test_bad_inputs(tmp_path, cpu):
    from tasks.style.train_texture import TrainTextureParams, train_texture

    t = toy(64)
    d = write_toy(tmp_path, t)
    with pytest.raises(InputError, match="texture"):
        load_weights(tmp_path / "nope", "texture")
    (tmp_path / "junk.pt").write_bytes(b"not torch")
    with pytest.raises(InputError, match="cannot be read"):
        load_weights(tmp_path / "junk.pt", "outline")
    torch.save({"format": "other"}, tmp_path / "other.pt")
    with pytest.raises(InputError, match="not a spinup style U-Net"):
        load_weights(tmp_path / "other.pt", "outline")
    from tasks.common.raster import write_png

    write_png(d["inpainted"] / "inpainted.png", np.zeros((32, 32, 3), np.uint8))
    out = tmp_path / "o"
    out.mkdir()
    with pytest.raises(InputError, match="32x32 but the keyframe is 64x64"):
        train_texture(TaskContext(out=out), TrainTextureParams(**FAST), d["keyframe"], d["inpainted"])
    with pytest.raises(InputError, match="vgg"):
        write_png(d["inpainted"] / "inpainted.png", t["clean"])
        train_texture(TaskContext(out=out), TrainTextureParams(**FAST, w_perc=1.0, perceptual="vgg"),
                      d["keyframe"], d["inpainted"])


def test_params_documented():
    from tasks.style.stylize import StylizeParams
    from tasks.style.train_outline import PAPER_OUTLINE, TrainOutlineParams
    from tasks.style.train_texture import PAPER_TEXTURE, TrainTextureParams

    for cls in (TrainTextureParams, TrainOutlineParams, StylizeParams):
        for name, f in cls.model_fields.items():
            assert f.description and "," in f.description, (cls.__name__, name)
    p = TrainTextureParams(**PAPER_TEXTURE)
    assert p.net_config()["widths"] == (32, 64, 128, 128, 128, 64) and p.ric == "all"
    assert TrainOutlineParams(**PAPER_OUTLINE).ric == "none"
    with pytest.raises(ValidationError):
        TrainTextureParams(colour=1)


def test_to_uint8_roundtrip():
    img = np.random.default_rng(0).integers(0, 256, (5, 7, 3), dtype=np.uint8)
    assert np.array_equal(to_uint8(to_signed(img)), img)
