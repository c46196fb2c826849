"""synth_photos: file contract, determinism, balanced kinds, exact masks and joints, effects off, bipeds unchanged."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.task import TaskContext
from tasks.common.joints import JOINT_NAMES, PARENTS, read_joints
from tasks.synth.synth_photos import KINDS, SynthPhotosParams, contact_sheet, photo_one, synth_photos

RES = 192  # small photos keep the module under ~20 s
FILES = ("photo.png", "mask.png", "joints.json", "char_cfg.yaml", "meta.json")


def gray(p: Path) -> np.ndarray:
    return cv2.imread(str(p), cv2.IMREAD_UNCHANGED)


@pytest.fixture(scope="module")
def chunk(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("photos")
    synth_photos(TaskContext(out=out), SynthPhotosParams(start=0, count=12, resolution=RES))
    return out


@pytest.fixture(scope="module")
def clean(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("clean")
    synth_photos(TaskContext(out=out), SynthPhotosParams(start=30, count=6, resolution=RES, effects=False))
    return out


def sample(d: Path):
    photo = cv2.cvtColor(cv2.imread(str(d / "photo.png")), cv2.COLOR_BGR2RGB)
    mask = gray(d / "mask.png")
    doc = json.loads((d / "joints.json").read_text())
    return photo, mask, doc


def test_contract_and_balanced_kinds(chunk):
    idx = json.loads((chunk / "index.json").read_text())
    assert idx["seeds"] == list(range(12)) and idx["resolution"] == RES and idx["version"] == 1
    assert idx["kinds"] == [KINDS[s % len(KINDS)] for s in range(12)]
    assert all(idx["kinds"].count(k) == 2 for k in KINDS)
    for seed in range(12):
        d = chunk / f"{seed:06d}"
        assert all((d / f).is_file() for f in FILES)
        photo, mask, doc = sample(d)
        H, W = mask.shape
        assert photo.shape == (H, W, 3) and photo.dtype == np.uint8 and max(H, W) == RES
        assert round(max(W, H) / min(W, H), 2) in (1.0, 1.33, 1.78)
        assert set(np.unique(mask)) <= {0, 255}
        assert doc["size"] == [W, H] and doc["kind"] == idx["kinds"][seed]
        assert tuple(doc["joints"]) == JOINT_NAMES
        cfg = read_joints(d / "char_cfg.yaml", (W, H))
        assert max(abs(cfg[n][0] - doc["joints"][n][0]) for n in JOINT_NAMES) <= 0.5 + 1e-9
        meta = json.loads((d / "meta.json").read_text())
        assert meta["seed"] == seed and meta["kind"] == doc["kind"] and meta["characters"] in (1, 2)
        assert 0 < meta["paper_level"] <= 255 and 60 <= meta["effects"]["jpeg_quality"] <= 95
        assert "stroke" in meta["character"] and "camera" in meta["effects"]


def test_kinds_param_cycles(tmp_path):
    p = SynthPhotosParams(start=5, count=4, resolution=96, kinds=("stick", "outline"))
    synth_photos(TaskContext(out=tmp_path), p)
    assert json.loads((tmp_path / "index.json").read_text())["kinds"] == ["outline", "stick", "outline", "stick"]
    with pytest.raises(ValueError):
        SynthPhotosParams(kinds=("crayon_monster",))


def test_same_seed_same_files(chunk, tmp_path):
    for seed in (1, 3):  # outline, stick
        photo_one(tmp_path / "again", seed, SynthPhotosParams(resolution=RES))
        for f in FILES:
            assert (tmp_path / "again" / f).read_bytes() == (chunk / f"{seed:06d}" / f).read_bytes(), (seed, f)


@pytest.mark.parametrize("which", ["chunk", "clean"])
def test_mask_is_one_character_inside_the_photo_with_its_joints(which, request):
    root = request.getfixturevalue(which)
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        _, mask, doc = sample(d)
        m = mask > 0
        assert m.mean() > 0.01, d.name
        n, lab, stats, _ = cv2.connectedComponentsWithStats(m.astype(np.uint8), connectivity=8)
        assert stats[1:, cv2.CC_STAT_AREA].max() >= 0.98 * m.sum(), (d.name, doc["kind"], stats[1:, 4])
        assert not (m[0].any() or m[-1].any() or m[:, 0].any() or m[:, -1].any()), d.name
        ys = np.nonzero(m.any(1))[0]
        assert 0.2 <= (ys[-1] - ys[0] + 1) / m.shape[0] <= 0.9, d.name  # character 30-80 % of the height
        dist = cv2.distanceTransform((~m).astype(np.uint8), cv2.DIST_L2, 5)
        for name, (x, y) in doc["joints"].items():
            xi, yi = int(round(x)), int(round(y))
            assert 0 <= xi < m.shape[1] and 0 <= yi < m.shape[0], (d.name, name)
            assert dist[yi, xi] <= 2.0, (d.name, doc["kind"], name, float(dist[yi, xi]))


@pytest.mark.parametrize("which", ["chunk", "clean"])
def test_joint_conventions(which, request):
    """AnimatedDrawings: neck (head centre) above torso above root = hip; left_* on the image right."""
    root = request.getfixturevalue(which)
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        j = {k: np.array(v) for k, v in sample(d)[2]["joints"].items()}
        assert np.allclose(j["root"], j["hip"])
        assert j["neck"][1] < j["torso"][1] < j["root"][1], d.name
        for part in ("hip", "foot"):
            assert j[f"left_{part}"][0] >= j[f"right_{part}"][0] - 1.5, (d.name, part)
        assert np.linalg.norm(j["torso"] - (j["left_shoulder"] + j["right_shoulder"] + j["left_hip"]
                                            + j["right_hip"]) / 4) < 0.05 * RES, d.name
        assert set(PARENTS) == set(j)


def test_outline_mask_edge_is_ink(chunk, clean):
    """The mask's outer 2-px ring of an outline drawing is the outer edge of its strokes: darker than paper."""
    dirs = [chunk / "000001", chunk / "000007", clean / "000031"]
    for d in dirs:
        photo, mask, doc = sample(d)
        assert doc["kind"] == "outline"
        g = photo.astype(np.float32).min(2)
        m = (mask > 0).astype(np.uint8)
        ring = (m > 0) & (cv2.erode(m, np.ones((3, 3), np.uint8), iterations=2) == 0)
        band = (cv2.dilate(m, np.ones((3, 3), np.uint8), iterations=8) > 0) & (
            cv2.dilate(m, np.ones((3, 3), np.uint8), iterations=4) == 0)
        k = (31, 31)
        paper = cv2.blur(g * band, k) / np.maximum(cv2.blur(band.astype(np.float32), k), 1e-6)
        ink = g < paper - 12
        assert ink[ring].mean() > 0.6, (d.name, float(ink[ring].mean()))


def test_effects_off_is_a_flat_scan(clean):
    for d in sorted(p for p in clean.iterdir() if p.is_dir()):
        meta = json.loads((d / "meta.json").read_text())
        assert meta["effects"]["enabled"] is False and meta["characters"] == 1
        assert meta["effects"]["camera"] == {"rotation_deg": 0.0, "perspective": 0.0}
        photo, mask, _ = sample(d)
        far = cv2.dilate((mask > 0).astype(np.uint8), np.ones((3, 3), np.uint8), iterations=6) == 0
        assert (photo[far] == 250).mean() > 0.99  # flat white paper, no light, noise or JPEG


def test_second_character_is_not_in_the_mask(tmp_path):
    p = SynthPhotosParams(resolution=RES, second=1.0)
    twos = 0
    for seed in (0, 2, 4):
        photo_one(tmp_path / str(seed), seed, p)
        meta = json.loads((tmp_path / str(seed) / "meta.json").read_text())
        if meta["characters"] != 2:
            continue
        twos += 1
        photo, mask, _ = sample(tmp_path / str(seed))
        m = mask > 0
        assert cv2.connectedComponents(m.astype(np.uint8), connectivity=8)[0] - 1 <= 2
        far = cv2.dilate(m.astype(np.uint8), np.ones((3, 3), np.uint8), iterations=4) == 0
        g = photo.astype(np.float32).min(2)
        assert (g[far] < meta["paper_level"] - 60).sum() > 20  # the other character's ink is there
    assert twos >= 2


def test_contact_sheet(chunk):
    img = contact_sheet([chunk / f"{s:06d}" for s in range(6)], cell=120, cols=3)
    assert img.dtype == np.uint8 and img.shape == (2 * 136, 3 * 120, 3)


def test_synth_bipeds_output_unchanged(tmp_path):
    """stroke_sheet gained `paper`/`scan` for synth_photos; synth_bipeds' bytes must not move."""
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_one

    synth_one(tmp_path, 0, SynthBipedsParams(resolution=128))
    want = {"drawing.png": "c2e42cf735d98758cfbc16fa275e9d24bfd7805c0decddb7c8cb0fee92ed7037",
            "mask.png": "d1576fafd78c33f06f8be720c8de99967a290960628c41c99624182fba79d37f"}
    for f, h in want.items():
        assert hashlib.sha256((tmp_path / f).read_bytes()).hexdigest() == h, f


def test_faint_kind_shows_a_table_light_strokes_and_a_shadow(tmp_path):
    from tasks.synth.drawn_layers import FAINT_INKS

    p = SynthPhotosParams(resolution=320, kinds=("faint",))
    darkest = [min(lo) for lo, _ in FAINT_INKS.values()]
    for seed in (0, 1, 2):
        photo_one(tmp_path / str(seed), seed, p)
        meta = json.loads((tmp_path / str(seed) / "meta.json").read_text())
        assert meta["kind"] == "faint" and "shadow" in meta["effects"] and meta["effects"]["table"]["edges"]
        stroke = meta["character"]["stroke"] if "stroke" in meta["character"] else None
        if stroke:
            assert min(stroke["color"]) >= min(darkest)  # a light medium, never a dark pen
        photo, mask, _ = sample(tmp_path / str(seed))
        h, w = mask.shape
        for e in meta["effects"]["table"]["edges"]:  # the table band along that side holds no character
            d = int(e["depth_px"] * 0.5)
            band = {"top": mask[:d], "bottom": mask[h - d:], "left": mask[:, :d], "right": mask[:, w - d:]}[e["side"]]
            assert not band.any()
    # Asked for by name only: the default kinds (and so every cached default photo) are unchanged.
    assert "faint" not in KINDS
