"""seg_method "auto": faint strokes beside a table, the gate against the page, one-line refusals, and
the warning for drawings that are not bipeds."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.common.raster import write_png
from tasks.common.scores import iou
from tasks.image.prepare import PrepareParams, prepare
from tasks.image.segment import segment
from tasks.image.segment_auto import segment_auto, silly
from tasks.image.sheet import find_sheet

EXAMPLES = Path(__file__).resolve().parents[2] / "examples" / "characters"
W, H = 900, 680
TABLE_X = 780  # the sheet ends here; wood beyond it


def phone_photo(rng: np.random.Generator, table: bool = True) -> np.ndarray:
    """A sheet under a lamp (a light gradient and a soft shadow), a wooden table on its right; (H, W, 3) float32."""
    yy, xx = np.mgrid[0:H, 0:W].astype(np.float32)
    img = np.empty((H, W, 3), np.float32)
    img[:] = (238, 236, 230)
    light = 1.0 - 0.3 * xx / W - 0.1 * yy / H
    shadow = cv2.GaussianBlur((np.hypot(xx - 150, yy - 560) < 150).astype(np.float32), (0, 0), 40)
    img *= (light * (1 - 0.3 * shadow))[:, :, None]
    if table:
        wood = np.array([140, 95, 60], np.float32) * (1 + 0.05 * np.sin(yy / 5.0))[:, :, None]
        img[:, TABLE_X:] = wood[:, TABLE_X:]
    return img + rng.normal(0, 2.0, img.shape).astype(np.float32)


def faint_character(img: np.ndarray, colour=(150, 182, 235)) -> np.ndarray:
    """Draw a light-blue ballpoint bug (an outline body, a head, four stick legs) in place; return its true mask."""
    truth = np.zeros((H, W), np.uint8)
    body, head = ((420, 380), (130, 170)), ((420, 175), (60, 50))
    ink = np.zeros((H, W), np.float32)
    for c, ax in (body, head):
        cv2.ellipse(ink, c, ax, 0, 0, 360, 1.0, 2, cv2.LINE_AA)
        cv2.ellipse(truth, c, (ax[0] + 1, ax[1] + 1), 0, 0, 360, 1, -1)
    for sx in (-1, 1):
        for y in (320, 430):
            a, b = (420 + sx * 125, y), (420 + sx * 230, y + 60)
            cv2.line(ink, a, b, 1.0, 2, cv2.LINE_AA)
            cv2.line(truth, a, b, 1, 2)
    k = ink[:, :, None] * 0.8
    img[:] = img * (1 - k) + img * (np.array(colour, np.float32) / 255.0) * k
    return truth > 0


def as_uint8(img: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(img), 0, 255).astype(np.uint8)


def test_the_table_beside_the_sheet_is_found_and_a_shadow_is_not() -> None:
    rng = np.random.default_rng(0)
    sheet = find_sheet(as_uint8(phone_photo(rng)))
    assert abs(sheet[:, :TABLE_X].mean() - 1.0) < 0.02 and sheet[:, TABLE_X + 8:].mean() < 0.02
    assert find_sheet(as_uint8(phone_photo(rng, table=False))).all()  # the soft shadow is no table


def test_a_faint_drawing_beside_a_table_is_the_character_not_the_sheet() -> None:
    img = phone_photo(np.random.default_rng(1))
    truth = faint_character(img)
    photo = as_uint8(img)
    got = segment_auto(photo)
    assert iou(got.seg.mask, truth) >= 0.9, got.report
    assert got.seg.mask[:, TABLE_X - 40:].sum() == 0


@pytest.mark.parametrize("what", ["blank", "table", "text"])
def test_photos_without_one_drawing_get_the_one_line_error(tmp_path: Path, what: str) -> None:
    rng = np.random.default_rng(2)
    img = phone_photo(rng)
    if what == "table":  # a photo of the table alone, a pen lying on it
        yy = np.mgrid[0:H, 0:W][0].astype(np.float32)
        img[:] = np.array([140, 95, 60], np.float32) * (1 + 0.05 * np.sin(yy / 5.0))[:, :, None]
        cv2.line(img, (100, 500), (600, 380), (30, 30, 40), 12)
    elif what == "text":  # a page of handwriting: rows of small letters
        for row in range(60, H - 60, 34):
            x = 60
            while x < TABLE_X - 80:
                word = int(rng.integers(3, 8))
                for _ in range(word):
                    cv2.ellipse(img, (x + 6, row), (6, 9), 0, 0, 360, (60, 60, 80), 2, cv2.LINE_AA)
                    x += 14
                x += 22
    write_png(tmp_path / "photo.png", as_uint8(img))
    (tmp_path / "out").mkdir()
    with pytest.raises(InputError) as e:
        prepare(TaskContext(out=tmp_path / "out"), PrepareParams(), drawing=tmp_path / "photo.png")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("drawing: ") and "mask" in msg and "expected" in msg
    assert not any((tmp_path / "out").iterdir())  # nothing half-written


def test_the_gate_names_the_sheet_the_rectangle_and_the_frame() -> None:
    m = np.zeros((400, 600), bool)
    m[10:390, 10:590] = True
    assert "sheet" in silly(m)
    r = np.zeros((400, 600), bool)
    r[60:340, 100:470] = True
    assert "rectangle" in silly(r)
    f = np.zeros((400, 600), bool)
    f[20:380, 30:570] = True
    f[26:374, 36:564] = False
    assert "frame" in silly(f)
    c = np.zeros((400, 600), np.uint8)
    cv2.circle(c, (300, 200), 120, 1, -1)
    assert silly(c > 0) is None


def test_bold_drawings_keep_the_classical_mask() -> None:
    img = as_uint8(phone_photo(np.random.default_rng(3), table=False))
    cv2.ellipse(img, (420, 340), (160, 110), 0, 0, 360, (40, 40, 60), 4, cv2.LINE_AA)
    got = segment_auto(img)
    assert got.method == "ink" and iou(got.seg.mask, segment(img).mask) == 1.0


def _prepare_example(tmp_path: Path, name: str) -> list[dict]:
    events: list[dict] = []
    out = tmp_path / name
    out.mkdir()
    prepare(TaskContext(out=out, task="prepare", target=name, emit=events.append), PrepareParams(),
            drawing=EXAMPLES / name / "texture.png", mask=EXAMPLES / name / "mask.png")
    return [e["message"] for e in events if e["event"] == "warning"]


@pytest.mark.parametrize("name", ["pig", "bug"])
def test_a_drawing_that_is_no_biped_warns_and_says_how_to_give_joints(tmp_path: Path, name: str) -> None:
    warn = _prepare_example(tmp_path, name)
    assert len(warn) == 1 and "does not look like a biped" in warn[0] and "char_cfg.yaml" in warn[0]
    assert "confidence" in warn[0] and ("legs" in warn[0] if name == "pig" else "arms" in warn[0])


def test_a_biped_drawing_does_not_warn(tmp_path: Path) -> None:
    assert _prepare_example(tmp_path, "char1") == []


def test_a_dark_character_touching_the_border_is_no_table() -> None:
    from tasks.common.raster import read_rgba

    rgb, _ = read_rgba(EXAMPLES / "char3" / "texture.png", "drawing")
    assert find_sheet(rgb).all()
