"""A wide, horizontal body is shaped like a tall one: inflation and thinning do not care which way
a drawing is longer (issue 17). The pig (wider than tall, four thin legs) turned by 90° is a tall
character; its shapes must be the pig's turned by 90°."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tasks.shape.inflation import half_depth
from tasks.shape.thin import handle_maps

PIG = Path(__file__).resolve().parents[2] / "examples" / "characters" / "pig" / "mask.png"


@pytest.fixture(scope="module")
def pig() -> np.ndarray:
    import cv2

    m = cv2.imread(str(PIG), cv2.IMREAD_GRAYSCALE) > 127
    ys, xs = np.nonzero(m)
    m = np.pad(m[ys.min():ys.max() + 1, xs.min():xs.max() + 1], 4)
    assert m.shape[1] > 1.2 * m.shape[0]  # the fixture really is wider than tall
    return m


def test_inflation_of_a_wide_body_is_the_tall_body_turned(pig):
    for k in (1, 3):
        np.testing.assert_allclose(half_depth(np.rot90(pig, k)), np.rot90(half_depth(pig), k), atol=1e-6)


def test_thin_legs_of_a_wide_body_are_round_tubes(pig):
    from scipy import ndimage as ndi

    h = half_depth(pig)
    d = ndi.distance_transform_edt(pig)
    maps = handle_maps(pig, 20.0, 14.0, 0.0)
    legs = maps.mov_raw & (d >= 6)  # medial pixels of the thin parts (legs ~10 px half-wide), ends left out
    assert legs.sum() > 20
    # a strip's Poisson profile is a circle: half-depth on the medial axis ~ the half-width there
    ratio = np.median(h[legs] / d[legs])
    assert 0.8 < ratio < 1.4


def test_thinning_handles_of_a_wide_body_are_the_tall_bodys_turned(pig):
    from scipy import ndimage as ndi

    a = handle_maps(pig, 20.0, 14.0, 8.0, 2.0)
    b = handle_maps(np.rot90(pig), 20.0, 14.0, 8.0, 2.0)
    np.testing.assert_allclose(np.rot90(a.dist), b.dist, atol=1e-9)
    np.testing.assert_array_equal(np.rot90(a.fix), b.fix)
    # Lee's skeleton is not exactly rotation-equivariant on a pixel grid: compare within one pixel
    near = ndi.binary_dilation(np.rot90(a.mov_raw), np.ones((3, 3), bool))
    assert (b.mov_raw & ~near).sum() <= 0.05 * max(b.mov_raw.sum(), 1)

