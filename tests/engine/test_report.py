"""`spinup report` writes a self-contained page that a real browser shows whole: images, videos, a 3D viewer
that plays, pauses and switches motions, nothing fetched; `spinup export` names clips by the motion as written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from conftest import EXAMPLES, spinup, tiny_job

MOTIONS = ("dab", "jumping_jacks")  # an "_" in a name, which exported paths keep as written


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    """The tiny char1 job with two motions, built once."""
    root = tiny_job(tmp_path_factory.mktemp("report"))
    shutil.copy(EXAMPLES / "motions" / "jumping_jacks.bvh", root / "jumping_jacks.bvh")
    job = (root / "job.toml").read_text().replace('name = "m"', 'name = "dab"')
    (root / "job.toml").write_text(job + '[[motions]]\nname = "jumping_jacks"\nbvh = "jumping_jacks.bvh"\n')
    spinup("make", "job.toml", "-j", "2", cwd=root)
    return root


def test_report_lists_every_task_and_copies_what_it_shows(built: Path):
    out = spinup("report", "job.toml", "rep", cwd=built).stdout
    assert "23 tasks, 23 built" in out  # 12 per character, 5 per motion, 1 read_motion per motion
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


def test_exported_clips_keep_the_motion_as_written_at_the_render_size(built: Path):
    import imageio_ffmpeg
    from PIL import Image

    spinup("export", "job.toml", "out", cwd=built)
    clips = sorted(p.relative_to(built / "out" / "animations") for p in (built / "out" / "animations").rglob("*")
                   if p.is_file())
    assert len(clips) == 3 * len(MOTIONS)  # GIF, MP4 and strip of each motion's one camera
    for rel in clips:  # char1/<motion>/front.gif, .../front.mp4, .../strips/front.gif
        assert rel.parts[:2] in {("char1", m) for m in MOTIONS}, rel
        assert f"/{rel.parts[1]}/" in f"/{rel.as_posix()}"
    assert {rel.parts[1] for rel in clips} == set(MOTIONS)
    for motion in MOTIONS:
        side = json.loads((built / "out" / "char1" / motion / "front" / "render" / "frames.json").read_text())["size"]
        clip = built / "out" / "animations" / "char1" / motion
        assert Image.open(clip / "front.gif").size == (side, side)  # not shrunk by default
        assert Image.open(clip / "strips" / "front.gif").size == (3 * side, side)
        meta = next(imageio_ffmpeg.read_frames(str(clip / "front.mp4")))
        assert tuple(meta["size"]) == (side, side) and meta["codec"] == "h264"


def test_report_viewer_plays_pauses_and_switches_offline(built: Path):
    from tests.browser.check_viewer import check

    spinup("report", "job.toml", "rep3d", cwd=built)
    got = check(built / "rep3d" / "index.html", built / "shots", (built / "char1" / "texture.png",
                                                                 built / "char1" / "mask.png"))
    print(json.dumps(got))
    assert [s["state"] for s in got["states"]] == ["ready"] and got["page_errors"] == []
    assert got["motions"] == list(MOTIONS)
    assert got["canvas"]["foreground"] > 0.05  # the character, not an empty canvas
    assert max(got["canvas"]["colour_distance"]) < 12  # the drawing's main colours are on it
    assert got["playing_differs"] and got["paused_equal"] and not got["paused_state"]["playing"]
    assert got["orbit_differs"] and got["orbited_state"]["time"] == got["paused_state"]["time"]  # turned, not played
    assert got["motion_differs"] and got["switched_state"]["motion"] == "jumping_jacks"
    assert got["clip_shown"] == ["jumping_jacks"]  # the stylised clip follows the motion
    assert got["refused_requests"] == [] and got["outside_requests"] == []
    assert got["bad_images"] == [] and got["bad_videos"] == [] and got["counts"][1] >= 2
    page = (built / "rep3d" / "index.html").read_text()
    assert "unstylised" in page and "the paper's result" in page


def test_report_without_the_viewer_build_says_how_to_get_it(built: Path, tmp_path: Path, monkeypatch):
    from spinup import report_viewer, runs
    from spinup.report import write_report
    from store import Store

    monkeypatch.setattr(report_viewer, "BUNDLE", tmp_path / "never-built.js")
    rep = write_report(runs.load(built / "job.toml"), Store(built / ".spinup"), tmp_path / "rep")
    page = rep.page.read_text()
    assert not rep.viewer_built and len(rep.panels) == 1 and "make viewer" in page
    assert "<script" not in page and "<video" in page  # the drawing and clips still there, no viewer
