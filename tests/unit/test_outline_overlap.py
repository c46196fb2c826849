"""The authors' stage-2 augmentation (issue 14): the keyframe over its own 90°-rotated copy."""

from __future__ import annotations

import numpy as np
import pytest

from spinup.errors import InputError
from tasks.style.train_outline import over_rotated, with_overlap


def _pair(h: int = 12, w: int = 12):
    mask = np.zeros((h, w), bool)
    mask[2:10, 3:6] = True  # an upright bar: its 90° copy is a lying bar crossing it
    x = np.zeros((6, h, w), np.float32)
    x[0] = np.arange(h * w).reshape(h, w)
    x[3] = mask
    y = np.full((3, h, w), -1.0, np.float32)
    y[:, mask] = 0.5
    return x, y, mask


def test_the_front_copy_stays_on_top_and_the_rotated_one_fills_in():
    x, _, mask = _pair()
    g = over_rotated(x, mask)
    rot = np.rot90(mask, -1)
    assert np.array_equal(g[0][mask], x[0][mask])  # the upright copy is untouched
    only_rot = rot & ~mask
    assert only_rot.any() and np.array_equal(g[0][only_rot], np.rot90(x[0], -1)[only_rot])
    bg = ~(mask | rot)
    assert np.array_equal(g[0][bg], x[0][bg])  # the background is the original's
    assert np.array_equal(g[3] > 0, mask | rot)  # G_mask of the pair is the union


def test_with_overlap_puts_the_pair_beside_the_plain_frame_with_centres_on_both():
    x, y, mask = _pair()
    cx, cy, centres = with_overlap(x, y, mask, mask, np.argwhere(mask))
    assert cx.shape == (6, 12, 24) and cy.shape == (3, 12, 24)
    assert np.array_equal(cx[:, :, :12], x) and np.array_equal(cy[:, :, :12], y)
    assert (centres[:, 1] >= 12).any() and (centres[:, 1] < 24).all()
    from scipy.ndimage import maximum_filter

    right = centres[centres[:, 1] >= 12] - [0, 12]
    union = mask | np.rot90(mask, -1)
    near = maximum_filter(union.astype(np.uint8), size=7) > 0
    assert near[right[:, 0], right[:, 1]].all()  # the new centres sit on the pair or within 3 px of it
    assert {tuple(p) for p in np.argwhere(union)} <= {tuple(p) for p in right}  # and cover all of it


def test_a_non_square_keyframe_is_refused_in_one_line():
    x, y, mask = _pair(12, 14)
    with pytest.raises(InputError, match="square"):
        with_overlap(x, y, mask, mask, np.argwhere(mask))
