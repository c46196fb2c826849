"""`spinup report` writes a self-contained page that a real browser shows whole: images, videos, nothing fetched."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from conftest import EXAMPLES, spinup, tiny_job


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    root = tiny_job(tmp_path_factory.mktemp("report"))
    spinup("make", "job.toml", "-j", "2", cwd=root)
    return root


def test_report_lists_every_task_and_copies_what_it_shows(built: Path):
    out = spinup("report", "job.toml", "rep", cwd=built).stdout
    assert "17 tasks, 17 built" in out  # 16 stages, stylize twice (rest pose and clip)
    page = (built / "rep" / "index.html").read_text()
    for task in ("prepare", "contour_mask", "inpaint", "colorize", "rig", "train_outline", "render", "encode"):
        assert f">{task} <" in page, task
    assert "http://" not in page and "https://" not in page  # nothing to fetch from a network
    srcs = [s.split("'")[0] for s in page.split("src='")[1:]]
    assert srcs and all((built / "rep" / s).is_file() for s in srcs)


def test_report_of_an_unbuilt_target_says_so(built: Path, tmp_path: Path):
    shutil.copy(EXAMPLES / "motions" / "zombie.bvh", built / "zombie.bvh")
    job = (built / "job.toml").read_text() + '[[motions]]\nname = "zombie"\nbvh = "zombie.bvh"\n'
    (built / "job2.toml").write_text(job)
    out = spinup("report", "job2.toml", str(tmp_path / "rep"), cwd=built).stdout
    assert "not built yet" in out
    assert "not built" in (tmp_path / "rep" / "index.html").read_text()


def test_report_opens_whole_in_chromium(built: Path):
    from tests.browser.check_page import check

    spinup("report", "job.toml", "rep", cwd=built)
    got = check(built / "rep" / "index.html", built / "shot.png")
    print(json.dumps(got))
    assert got["images"] >= 10 and got["videos"] >= 1
    assert got["bad_images"] == [] and got["bad_videos"] == [] and got["outside_requests"] == []
    assert got["screenshot_std"] > 10  # a blank or unstyled-white page has (almost) none
