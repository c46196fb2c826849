"""Speed paths of stylisation (issue 18): character-box inference, the bf16 guard, the clip GIF palette.

Each speed-up must leave what the user sees unchanged: the cropped nets give the full frame's pixels
under the alpha, and the clip's GIF keeps one palette.
"""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tasks.common.frames import Frame, resize_to_height, write_gif
from tasks.style.style_net import build, receptive_radius, warn_bf16
from tasks.style.style_training import infer, prepare_for_inference
from tasks.style.stylize import stylize_frames
from tasks.style.train_texture import TrainTextureParams

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def trained_like(seed: int, **cfg):
    """A fused eval net with non-trivial batch-norm statistics (what training leaves), from a seed."""
    torch.manual_seed(seed)
    m = build(**{**TrainTextureParams().net_config(), **cfg})
    for mod in m.modules():
        if isinstance(mod, torch.nn.BatchNorm2d):
            mod.running_mean.uniform_(-0.1, 0.1)
            mod.running_var.uniform_(0.5, 1.5)
    return prepare_for_inference(m.eval())


def frames(n: int = 3, size: int = 320) -> list:
    rng = np.random.default_rng(0)
    out = []
    for k in range(n):
        mask = np.zeros((size, size), bool)
        mask[130 + 5 * k:190, 140:180 + 4 * k] = True
        color = rng.integers(0, 255, (size, size, 3)).astype(np.uint8) * mask[..., None]
        pos = rng.uniform(0, 1, (size, size, 2)).astype(np.float32) * mask[..., None]
        out.append(Frame(color, mask, pos, rng.uniform(0, 1, (size, size)) > 0.9, np.zeros((size, size), np.float32)))
    return out


@pytest.mark.parametrize("cfg", [{}, dict(blocks=5, k_outer=7, smoothers=2, residual=False)])
def test_receptive_radius_bounds_what_an_output_pixel_sees(cfg):
    m = trained_like(0, **cfg)
    x = np.random.default_rng(1).uniform(-1, 1, (1, 6, 192, 192)).astype(np.float32)
    poked = x.copy()
    poked[0, :, 96, 96] += 1.0
    changed = np.abs(infer(m, poked) - infer(m, x)).max(1)[0] > 0
    rows, cols = np.nonzero(changed)
    reach = max(np.abs(rows - 96).max(), np.abs(cols - 96).max())
    assert reach <= receptive_radius(m.config) <= reach + 4  # a bound, and a tight one


def test_cropped_stylisation_gives_the_full_frames_pixels_under_the_alpha():
    tex, outl = trained_like(0), trained_like(1)
    fr = frames()
    full = stylize_frames(tex, outl, fr, batch=2)
    cropped = stylize_frames(tex, outl, fr, batch=2, crop=0)
    for f, a, b in zip([*fr, *fr], [*full[1], *full[0]], [*cropped[1], *cropped[0]]):
        d = np.abs(a[f.mask].astype(int) - b[f.mask])  # the lean graph sums in another order (docs: ~3e-6)
        assert d.max() <= 1 and (d > 0).mean() <= 1e-4
    # the crop really skips the paper: outside the box (both nets' reach, 74 px here) O' is F itself
    assert np.array_equal(cropped[0][0][0, 0], fr[0].color[0, 0])


@pytest.mark.parametrize("cfg", [{}, dict(blocks=5, k_outer=7, smoothers=2, residual=False, widths=(8, 16, 32, 24, 32, 16))])
def test_the_lean_window_graph_computes_the_reference_nets_sums(cfg):
    from tasks.style.unet_window import WindowUNet

    m = trained_like(2, **cfg)  # the second config has a 7x7 stem and outer conv, a 1x1 projection, tanh
    x = torch.from_numpy(np.random.default_rng(3).uniform(-1, 1, (2, 6, 160, 128)).astype(np.float32))
    with torch.inference_mode():
        ref, got = m(x), WindowUNet(m)(x.contiguous(memory_format=torch.channels_last))
    r = receptive_radius(m.config)  # beyond that from the border only the padding differs
    diff = (ref - got)[..., r:-r, r:-r].abs().max().item()
    assert diff < 2e-5
    assert (ref - got).abs().max().item() > 1e-3  # and it does differ where the padding reaches


@pytest.mark.parametrize("cfg", [{}, dict(blocks=5, k_outer=7, smoothers=2, residual=False, widths=(8, 16, 32, 24, 32, 16))])
def test_a_window_cut_at_the_frames_border_pads_as_the_training_graph(cfg):
    """A character 8-11 px from the frame's top and left: the window is cut there and padded by replication,
    as the training graph pads a full frame, so the kept box gets the full frame's sums."""
    from tasks.style.style_training import texture_input
    from tasks.style.unet_window import window_passes

    m = trained_like(0, **cfg)
    f = frames(1, 400)[0]
    rows, cols = np.nonzero(f.mask)
    box = (slice(rows[0] - 9, rows[0] - 9 + 200), slice(cols[0] - 10, cols[0] - 10 + 200))
    near = texture_input(f.color, f.mask, f.pos)[None][:, :, box[0], box[1]]
    (_, (y0, y1, x0, x1), got), = window_passes(m, np.ascontiguousarray(near))
    assert (y0, x0) == (0, 0)  # cut at the frame's top and left
    kept = (slice(9, 9 + rows[-1] - rows[0] + 1), slice(10, 10 + cols[-1] - cols[0] + 1))  # the mask's box
    assert np.abs(got[0][:, kept[0], kept[1]] - infer(m, near)[0][:, kept[0], kept[1]]).max() < 2e-5


def test_an_empty_frame_passes_through_and_ric_nets_run_on_full_frames():
    x = np.zeros((1, 6, 64, 64), np.float32)
    x[0, :3] = 0.25
    m = trained_like(0)
    assert np.allclose(infer(m, x, crop=0), 0.25)  # no mask: nothing is run, O' = F
    ric = trained_like(0, ric="inner")
    x[0, 3, 20:40, 20:40] = 1
    assert np.array_equal(infer(ric, x, crop=0), infer(ric, x))


def test_stylize_window_passes_empty_frames_through_and_runs_ric_nets_on_full_frames():
    from tasks.style.style_training import to_uint8
    from tasks.style.unet_window import stylize_window

    x = np.zeros((1, 6, 64, 64), np.float32)
    x[0, :3] = 0.25
    base = np.full((1, 64, 64, 3), 7, np.uint8)
    assert np.array_equal(stylize_window(trained_like(0), x, base), base)  # no mask: nothing is run
    ric = trained_like(0, ric="inner")
    x[0, 3, 20:40, 20:40] = 1
    assert np.array_equal(stylize_window(ric, x, base), to_uint8(infer(ric, x)))


def test_bf16_on_a_cpu_without_native_bf16_warns(monkeypatch):
    import tasks.style.style_net as sn

    said = []
    monkeypatch.setattr(sn, "bf16_native", lambda: False)
    warn_bf16(said.append, True)
    warn_bf16(said.append, False)
    assert len(said) == 1 and "bf16 = true" in said[0] and "expected bf16 = false" in said[0]
    monkeypatch.setattr(sn, "bf16_native", lambda: True)
    warn_bf16(said.append, True)
    assert len(said) == 1


def test_clip_gif_shares_one_palette_and_keeps_the_colours(tmp_path):
    from PIL import Image

    rng = np.random.default_rng(0)
    clip = []
    for k in range(6):
        f = np.full((120, 120, 3), 255, np.uint8)
        f[20 + 5 * k:80 + 5 * k, 30:90] = (200, 40, 40)
        f[50:60, 40:100] = rng.integers(0, 255, 3)
        clip.append(f)
    write_gif(tmp_path / "a.gif", clip, 10.0, 60)
    with Image.open(tmp_path / "a.gif") as im:
        got = []
        for i in range(im.n_frames):
            im.seek(i)
            got.append(np.asarray(im.convert("RGB")))
    glob, tables = colour_tables(tmp_path / "a.gif")
    assert len(tables) == 6 and all(t in (b"", glob) for t in tables)  # one palette for the clip
    assert len(got) == 6 and got[0].shape == (60, 60, 3)
    for g, f in zip(got, clip):
        ref = resize_to_height(f, 60).astype(int)
        assert np.abs(g.astype(int) - ref).mean() < 2.0


def colour_tables(path) -> tuple[bytes, list[bytes]]:
    """A GIF file's global colour table and each image's local one (b"" when absent), by its block structure."""
    b = path.read_bytes()
    glob = b[13:13 + (3 << ((b[10] & 7) + 1))] if b[10] & 0x80 else b""
    i, tables = 13 + len(glob), []
    while b[i] != 0x3B:
        if b[i] == 0x21:  # extension: label, then sub-blocks
            i += 2
        else:  # image descriptor, optional local table, LZW code size, then sub-blocks
            packed = b[i + 9]
            n = 3 << ((packed & 7) + 1) if packed & 0x80 else 0
            tables.append(b[i + 10:i + 10 + n])
            i += 10 + n + 1
        while b[i]:
            i += b[i] + 1
        i += 1
    return glob, tables

