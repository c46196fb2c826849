"""prepare: masks, square crop, joints (given and estimated), bad inputs."""

from __future__ import annotations

import json
from pathlib import Path

import cv2
import numpy as np
import pytest
import yaml

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.joints import JOINT_NAMES
from tasks.common.raster import read_mask, read_rgba, resize_mask
from tasks.common.scores import iou
from tasks.evaluation.prepare_scores import paper_pixels, paper_ring_share
from tasks.image.ink import snap_edge
from tasks.image.joint_estimate import estimate_joints
from tasks.image.prepare import PrepareParams, prepare, prepare_arrays
from tasks.image.segment import segment_drawing, shrink

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
CHARS = [EXAMPLES / "characters" / f"char{i}" for i in range(1, 5)]

# Segmentation of texture.png vs the given mask.png (AnimatedDrawings' masks, whose outer 2-px ring is
# 55-88 % paper), measured with the defaults at the working size (tests below, docs/prepare.md):
#   flood (before issue 11): IoU 0.9982, 0.9956, 0.9963, 0.9939; ring paper 65, 87, 53, 84 %.
#   ink (now): IoU against the given mask snapped to the ink's edge 0.9946, 0.9593, 0.9901, 0.9494;
#   ring paper 2.8, 8.4, 4.5, 0.2 %. char4's photo: flood 0.983; ink 0.957 tight, ring 0.2 %.
SEG_IOU_MIN = 0.99
TIGHT_IOU_MIN = 0.94
RING_MAX = 0.10
PHOTO_IOU_MIN = 0.97
# Estimated vs char_cfg joints at 512 px (pixels), measured with the default joints_model "auto" (the
# keypoint network, tasks/weights/keypoints.pt, never trained on these drawings):
#   mean per character 7.0, 5.2, 10.2, 13.7 (all 9.0); max 14.1, 15.5, 31.8, 46.0 (char4's right hand).
JOINT_MEAN_MAX = 16.0
JOINT_ALL_MEAN_MAX = 11.0
JOINT_ERR_MAX = 48.0
# joints_model "skeleton" (the heuristic): mean 12.1, 16.1, 10.3, 13.0 (all 12.8); max 26.8, 43.7 (char2's
# hips: a skirt), 22.7, 30.6. Its constants were tuned on these same four characters, so these flatter it.
SKELETON_ALL_MEAN_MAX = 14.0


def run_prepare(out: Path, params: PrepareParams | None = None, **inputs: Path) -> dict:
    """Run prepare into `out` and return its joints.json."""
    out.mkdir(parents=True, exist_ok=True)
    prepare(TaskContext(out=out), params or PrepareParams(), **inputs)
    return json.loads((out / "joints.json").read_text())


def cfg_joints(char: Path) -> np.ndarray:
    """The (16, 2) joints of a char_cfg.yaml in JOINT_NAMES order."""
    cfg = yaml.safe_load((char / "char_cfg.yaml").read_text())
    locs = {j["name"]: j["loc"] for j in cfg["skeleton"]}
    return np.array([locs[n] for n in JOINT_NAMES], float)


def gray(path: Path) -> np.ndarray:
    return cv2.imread(str(path), cv2.IMREAD_UNCHANGED)


@pytest.mark.parametrize("char", CHARS, ids=lambda p: p.name)
def test_given_mask_and_joints(tmp_path: Path, char: Path) -> None:
    doc = run_prepare(tmp_path, drawing=char / "texture.png", mask=char / "mask.png", joints=char / "char_cfg.yaml")
    drawing = cv2.imread(str(tmp_path / "drawing.png"), cv2.IMREAD_UNCHANGED)
    mask = gray(tmp_path / "mask.png")
    assert drawing.shape == (512, 512, 3) and drawing.dtype == np.uint8
    assert mask.shape == (512, 512) and set(np.unique(mask)) == {0, 255}
    assert cv2.imread(str(tmp_path / "overlay.png")).shape == (512, 512, 3)
    assert doc["estimated"] is False and doc["size"] == [512, 512]
    assert list(doc["joints"]) == list(JOINT_NAMES) and doc["parents"]["root"] is None
    h, w = gray(char / "mask.png").shape
    assert doc["source_size"] == [w, h]
    xy = np.array([doc["joints"][n] for n in JOINT_NAMES])
    back = (xy - np.array(doc["transform"]["offset"])) / doc["transform"]["scale"]
    assert np.abs(back - cfg_joints(char)).max() < 1.0
    # The mask maps through the same transform: its area scales by scale².
    area = (gray(char / "mask.png") > 127).sum() * doc["transform"]["scale"] ** 2
    assert abs((mask > 0).sum() / area - 1) < 0.02


def test_joints_json_reads_back_as_joints(tmp_path: Path) -> None:
    first = run_prepare(tmp_path / "a", drawing=CHARS[2] / "texture.png", mask=CHARS[2] / "mask.png")
    again = run_prepare(
        tmp_path / "b", PrepareParams(margin=0.0), drawing=tmp_path / "a" / "drawing.png",
        mask=tmp_path / "a" / "mask.png", joints=tmp_path / "a" / "joints.json",
    )
    assert again["estimated"] is False
    a = np.array([first["joints"][n] for n in JOINT_NAMES])
    t = again["transform"]
    b = (np.array([again["joints"][n] for n in JOINT_NAMES]) - t["offset"]) / t["scale"]
    assert np.abs(a - b).max() < 1e-2


def test_output_is_deterministic(tmp_path: Path) -> None:
    a = run_prepare(tmp_path / "a", drawing=CHARS[1] / "texture.png")
    b = run_prepare(tmp_path / "b", drawing=CHARS[1] / "texture.png")
    assert a == b
    for name in ("drawing.png", "mask.png", "joints.json", "overlay.png"):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()


def test_format_comes_from_content_not_suffix(tmp_path: Path) -> None:
    png = tmp_path / "object-without-suffix"
    png.write_bytes((CHARS[3] / "texture.png").read_bytes())
    jpg = tmp_path / "jpeg-named.png"
    ok, buf = cv2.imencode(".jpg", cv2.imread(str(CHARS[3] / "texture.png")), [cv2.IMWRITE_JPEG_QUALITY, 95])
    jpg.write_bytes(buf.tobytes())
    for src in (png, jpg):
        doc = run_prepare(tmp_path / f"out-{src.name}", drawing=src, mask=CHARS[3] / "mask.png")
        assert doc["mask_source"] == "mask"


def test_translucent_alpha_gives_the_mask(tmp_path: Path) -> None:
    rgba = np.zeros((200, 120, 4), np.uint8)
    cv2.ellipse(rgba, (60, 100), (40, 80), 0, 0, 360, (30, 90, 200, 255), -1)
    src = tmp_path / "alpha.png"
    cv2.imwrite(str(src), rgba)
    doc = run_prepare(tmp_path / "out", drawing=src)
    assert doc["mask_source"] == "alpha" and doc["estimated"] is True
    drawing = cv2.imread(str(tmp_path / "out" / "drawing.png"))  # BGR, like the ellipse's colour
    mask = (gray(tmp_path / "out" / "mask.png") > 0).astype(np.uint8)
    kernel = np.ones((5, 5), np.uint8)
    assert (drawing[cv2.dilate(mask, kernel) == 0] == 255).all()  # transparent -> white
    assert np.abs(drawing[cv2.erode(mask, kernel) > 0].mean(0) - (30, 90, 200)).max() < 2


def test_small_resolution(tmp_path: Path) -> None:
    doc = run_prepare(tmp_path, PrepareParams(resolution=128), drawing=CHARS[0] / "texture.png")
    assert gray(tmp_path / "mask.png").shape == (128, 128) and doc["size"] == [128, 128]


def tight_scores(rgb: np.ndarray, given: np.ndarray, method: str) -> tuple[float, float, float]:
    """IoU against the given mask, IoU against it snapped to the ink's edge, and the paper share of
    the segmentation's outer 2-px ring; all at the segmentation's working size."""
    small = shrink(rgb, PrepareParams().seg_work_size)
    truth = resize_mask(given, small.shape[:2])
    seg = resize_mask(segment_drawing(rgb, method), small.shape[:2])
    tight = snap_edge(small.min(axis=2), truth, reach=3)
    return iou(seg, truth), iou(seg, tight), paper_ring_share(seg, paper_pixels(small, truth))


@pytest.mark.parametrize("char", CHARS, ids=lambda p: p.name)
def test_flood_segmentation_matches_given_mask(char: Path) -> None:
    # The recipe before issue 11 reproduces AnimatedDrawings' masks, paper ring included.
    rgb, _ = read_rgba(char / "texture.png", "drawing")
    assert iou(segment_drawing(rgb, "flood"), read_mask(char / "mask.png", "mask")) >= SEG_IOU_MIN


@pytest.mark.parametrize("char", CHARS, ids=lambda p: p.name)
def test_ink_segmentation_hugs_the_ink(char: Path) -> None:
    rgb, _ = read_rgba(char / "texture.png", "drawing")
    given = read_mask(char / "mask.png", "mask")
    _, tight, ring = tight_scores(rgb, given, "ink")
    _, _, given_ring = tight_scores(rgb, given, "flood")
    assert tight >= TIGHT_IOU_MIN
    assert ring <= RING_MAX and ring < 0.2 * given_ring


def test_segmentation_of_char4_photo() -> None:
    rgb, _ = read_rgba(CHARS[3] / "original_img.png", "drawing")
    given = read_mask(CHARS[3] / "photo_mask.png", "mask")
    assert iou(segment_drawing(rgb, "flood"), given) >= PHOTO_IOU_MIN
    _, tight, ring = tight_scores(rgb, given, "ink")
    assert tight >= TIGHT_IOU_MIN and ring <= 0.02


def test_segmentation_of_garlic_photo() -> None:
    rgb, _ = read_rgba(EXAMPLES / "drawings" / "garlic.png", "drawing")
    seg = segment_drawing(rgb)
    n, _ = cv2.connectedComponents(seg.astype(np.uint8))
    assert n == 2  # background + one character
    assert not (seg[0].any() or seg[-1].any() or seg[:, 0].any() or seg[:, -1].any())
    # Measured 17.7 % of the photo; the drawing fills about a fifth of the sheet.
    assert 0.10 < seg.mean() < 0.30


@pytest.mark.parametrize("char", CHARS, ids=lambda p: p.name)
def test_estimated_joints_near_annotation(tmp_path: Path, char: Path) -> None:
    given = run_prepare(
        tmp_path / "g", drawing=char / "texture.png", mask=char / "mask.png", joints=char / "char_cfg.yaml"
    )
    est = run_prepare(tmp_path / "e", drawing=char / "texture.png", mask=char / "mask.png")
    assert est["estimated"] is True
    a = np.array([given["joints"][n] for n in JOINT_NAMES])
    b = np.array([est["joints"][n] for n in JOINT_NAMES])
    err = np.hypot(*(a - b).T)
    assert err.mean() <= JOINT_MEAN_MAX and err.max() <= JOINT_ERR_MAX, dict(zip(JOINT_NAMES, err.round(1)))
    mask = gray(tmp_path / "e" / "mask.png") > 0
    xs, ys = np.rint(b).astype(int).T
    assert mask[ys, xs].all()


@pytest.mark.parametrize("model,limit", [("auto", JOINT_ALL_MEAN_MAX), ("skeleton", SKELETON_ALL_MEAN_MAX)])
def test_estimated_joints_overall_error(model: str, limit: float) -> None:
    errs = []
    for char in CHARS:
        rgb, _ = read_rgba(char / "texture.png", "drawing")
        mask = read_mask(char / "mask.png", "mask")
        p = prepare_arrays(rgb, mask, cfg_joints(char), 512, 0.05)
        q = prepare_arrays(rgb, mask, None, 512, 0.05, model)
        errs.append(np.hypot(*(p.joints - q.joints).T))
    assert np.concatenate(errs).mean() <= limit


def _blobs() -> dict[str, np.ndarray]:
    m = np.zeros((256, 256), np.uint8)
    shapes = {k: m.copy() for k in ("pixel", "disc", "bar", "ring", "two")}
    shapes["full"] = np.ones_like(m)
    shapes["pixel"][100, 30] = 1
    cv2.circle(shapes["disc"], (128, 128), 60, 1, -1)
    shapes["bar"][120:122, 10:250] = 1
    cv2.circle(shapes["ring"], (128, 128), 90, 1, 20)
    shapes["two"][10:60, 10:60] = 1
    shapes["two"][150:250, 100:200] = 1
    rng = np.random.default_rng(7)
    for k in range(6):
        a = m.copy()
        for _ in range(int(rng.integers(1, 7))):
            p, q = (tuple(int(v) for v in rng.integers(0, 256, 2)) for _ in range(2))
            cv2.line(a, p, q, 1, int(rng.integers(1, 30)))
        shapes[f"strokes{k}"] = a
    return {k: v.astype(bool) for k, v in shapes.items()}


@pytest.mark.parametrize("name", list(_blobs()))
def test_estimation_survives_any_blob(name: str) -> None:
    mask = _blobs()[name]
    xy = estimate_joints(mask)
    assert xy.shape == (16, 2) and np.isfinite(xy).all()
    xs, ys = np.rint(xy).astype(int).T
    assert mask[ys, xs].all()


# --- bad inputs -------------------------------------------------------------------------------


def _bad_inputs(tmp: Path) -> dict[str, tuple[str, dict[str, Path]]]:
    char = CHARS[0]
    text = tmp / "text.png"
    text.write_text("this is not an image\n")
    small = tmp / "small_mask.png"
    cv2.imwrite(str(small), np.full((480, 640), 255, np.uint8))
    empty = tmp / "empty_mask.png"
    cv2.imwrite(str(empty), np.zeros((602, 508), np.uint8))
    cfg = yaml.safe_load((char / "char_cfg.yaml").read_text())
    missing = tmp / "missing.yaml"
    missing.write_text(yaml.safe_dump({**cfg, "skeleton": [j for j in cfg["skeleton"] if j["name"] != "left_hand"]}))
    outside = tmp / "outside.yaml"
    moved = [dict(j, loc=[900, 10]) if j["name"] == "neck" else j for j in cfg["skeleton"]]
    outside.write_text(yaml.safe_dump({**cfg, "skeleton": moved}))
    malformed = tmp / "malformed.yaml"
    malformed.write_text("width: 508\nskeleton:\n  - name: root\n    loc: [1, 2\n")
    d = {"drawing": char / "texture.png"}
    return {
        "missing drawing": ("drawing", {"drawing": tmp / "nope.png"}),
        "text as png": ("drawing", {"drawing": text}),
        "mask of other size": ("mask", {**d, "mask": small}),
        "empty mask": ("mask", {**d, "mask": empty}),
        "text as mask": ("mask", {**d, "mask": text}),
        "missing joint": ("joints", {**d, "joints": missing}),
        "joint outside": ("joints", {**d, "joints": outside}),
        "malformed yaml": ("joints", {**d, "joints": malformed}),
        "binary as yaml": ("joints", {**d, "joints": char / "mask.png"}),
    }


BAD_CASES = ["missing drawing", "text as png", "mask of other size", "empty mask", "text as mask",
             "missing joint", "joint outside", "malformed yaml", "binary as yaml"]


@pytest.mark.parametrize("case", BAD_CASES)
def test_bad_input_gives_one_line_error(tmp_path: Path, case: str) -> None:
    role, inputs = _bad_inputs(tmp_path)[case]
    with pytest.raises(InputError) as info:
        prepare(TaskContext(out=tmp_path / "out"), PrepareParams(), **inputs)
    msg = str(info.value)
    assert "\n" not in msg and msg.startswith(f"{role}:"), msg
