"""contour_mask_baseline and inpaint: a synthetic outlined disc, the invariants, the task wiring."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.errors import InputError
from spinup.task import TaskContext
from tasks.image.contour_mask_baseline import ContourMaskBaselineParams, contour_mask, contour_mask_baseline
from tasks.image.inpaint import InpaintParams, inpaint, remove_contours
from tasks.image.prepare import PrepareParams, prepare

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
FILL = (230, 150, 50)  # orange, grey ~162
INK = (30, 30, 40)


def outlined_disc() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A 512² orange disc on white with a 7 px dark outline and a dark interior line.

    Returns the (H, W, 3) RGB image, its mask (a little wider than the outline, as segmentation
    dilates), and the (H, W) bool ring and line."""
    img = np.full((512, 512, 3), 255, np.uint8)
    cv2.circle(img, (256, 256), 180, FILL, -1)
    ring = np.zeros((512, 512), np.uint8)
    cv2.circle(ring, (256, 256), 177, 1, 7)
    line = np.zeros((512, 512), np.uint8)
    cv2.line(line, (180, 230), (330, 300), 1, 4)
    img[ring > 0] = INK
    img[line > 0] = INK
    mask = np.zeros((512, 512), np.uint8)
    cv2.circle(mask, (256, 256), 184, 1, -1)
    return img, mask > 0, ring > 0, line > 0


def test_baseline_labels_the_outline_not_the_interior_line() -> None:
    img, mask, ring, line = outlined_disc()
    mc = contour_mask(img, mask)
    assert mc[ring].mean() > 0.95
    assert mc[line].mean() < 0.05
    assert not (mc & ~mask).any()


def test_inpaint_removes_the_outline_and_keeps_the_background() -> None:
    img, mask, ring, line = outlined_disc()
    out, m_in = remove_contours(img, mask, contour_mask(img, mask))
    assert (out[~mask] == img[~mask]).all()
    assert (m_in[~mask]).all()
    band = cv2.dilate(ring.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    band &= mask
    assert np.abs(out[band].mean(0) - FILL).max() < 12  # measured: 0.8 levels at most
    assert out[line].mean() < 80  # the interior line stays


def test_inpaint_with_empty_contour_changes_nothing() -> None:
    img, mask, _, _ = outlined_disc()
    out, m_in = remove_contours(img, mask, np.zeros_like(mask))
    assert (out == img).all() and (m_in == ~mask).all()


@pytest.fixture(scope="module")
def chain(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """prepare -> contour_mask_baseline -> inpaint on char2, through the task functions."""
    root = tmp_path_factory.mktemp("chain")
    dirs = {k: root / k for k in ("prepared", "contour", "inpainted")}
    for d in dirs.values():
        d.mkdir()
    char = EXAMPLES / "characters" / "char2"
    sources = {"drawing": char / "texture.png", "mask": char / "mask.png", "joints": char / "char_cfg.yaml"}
    prepare(TaskContext(out=dirs["prepared"]), PrepareParams(), **sources)
    contour_mask_baseline(TaskContext(out=dirs["contour"]), ContourMaskBaselineParams(), prepared=dirs["prepared"])
    inpaint(TaskContext(out=dirs["inpainted"]), InpaintParams(), prepared=dirs["prepared"], contour=dirs["contour"])
    return dirs


def test_chain_outputs(chain: dict[str, Path]) -> None:
    read = lambda d, n: cv2.imread(str(chain[d] / n), cv2.IMREAD_UNCHANGED)  # noqa: E731
    mc, m_in = read("contour", "contour_mask.png"), read("inpainted", "inpaint_mask.png")
    mask = read("prepared", "mask.png") > 0
    for m in (mc, m_in):
        assert m.shape == (512, 512) and set(np.unique(m)) <= {0, 255}
    assert 0.02 < (mc > 0)[mask].mean() < 0.5
    assert read("contour", "overlay.png").shape == (512, 512, 3)
    assert read("inpainted", "overlay.png").shape == (512, 1024, 3)
    before, after = read("prepared", "drawing.png"), read("inpainted", "inpainted.png")
    assert after.shape == (512, 512, 3)
    assert (after[~mask] == before[~mask]).all()  # outside the mask nothing changes
    # char2 is pencil on white paper: the inpainted outline pixels come out much lighter; its stick
    # arms and legs (the stroke is the part) keep their ink unchanged.
    ring = (mc > 0) & mask & (m_in > 0)
    assert after[ring].mean() > before[ring].mean() + 40
    stick = (mc > 0) & mask & (m_in == 0)
    assert stick.sum() > 1000 and (after[stick] == before[stick]).all()


def test_contour_of_other_size_is_refused(chain: dict[str, Path], tmp_path: Path) -> None:
    cv2.imwrite(str(tmp_path / "contour_mask.png"), np.zeros((256, 256), np.uint8))
    with pytest.raises(InputError) as info:
        inpaint(TaskContext(out=tmp_path), InpaintParams(), prepared=chain["prepared"], contour=tmp_path)
    assert "\n" not in str(info.value) and str(info.value).startswith("contour")


def test_missing_prepared_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(InputError) as info:
        contour_mask_baseline(TaskContext(out=tmp_path), ContourMaskBaselineParams(), prepared=tmp_path)
    assert "\n" not in str(info.value) and str(info.value).startswith("prepared")
