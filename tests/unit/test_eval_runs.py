"""workflows/eval_runs.py: the contact sheet every `spinup eval --sheet` writes, PNG exact, JPEG close."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from spinup.errors import SpinupError
from workflows.eval_runs import write_sheet


def test_write_sheet_png_is_exact_rgb_and_jpeg_follows_the_suffix(tmp_path: Path):
    rgb = np.zeros((40, 60, 3), np.uint8)
    rgb[:, :20, 0] = 255  # red on the left: a swapped channel order shows as blue
    rgb[:, 20:40] = (30, 160, 90)
    assert write_sheet(tmp_path / "a" / "s.png", rgb) == tmp_path / "a" / "s.png"
    assert np.array_equal(cv2.imread(str(tmp_path / "a" / "s.png"))[:, :, ::-1], rgb)
    write_sheet(tmp_path / "s.jpg", rgb, jpeg_quality=95)
    back = cv2.imread(str(tmp_path / "s.jpg"))[:, :, ::-1].astype(int)
    assert np.abs(back - rgb).mean() < 4 and back[20, 5, 0] > 200 and back[20, 5, 2] < 50
    write_sheet(tmp_path / "bare", rgb, default=".jpg")
    assert (tmp_path / "bare").read_bytes()[:2] == b"\xff\xd8"  # JPEG bytes under a name without a suffix
    with pytest.raises(SpinupError, match="cannot encode"):
        write_sheet(tmp_path / "s.nope", rgb)
