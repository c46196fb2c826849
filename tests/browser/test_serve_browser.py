"""`spinup serve` end to end in Debian's Chromium (tiny preset): upload, brush the mask, drag a joint, animate,
animate again (cached), move a joint (only what depends on it re-runs), two tabs animating at once.

Screenshots of each step go to $SPINUP_SERVE_SHOTS when set (docs/img/serve_*.png come from there).
"""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import EXAMPLES
from PIL import Image
from served import request, serving

from spinup.report_viewer import BUNDLE
from tests.browser.check_page import chromium

pytestmark = pytest.mark.browser
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--autoplay-policy=no-user-gesture-required"]
BUILD_S = 600_000  # ms: a cold tiny build on 2 busy cores


class Session:
    """The served project and the browser tabs the steps share."""

    def __init__(self, root: Path, base: str, browser, shots: Path):
        self.root, self.base, self.browser, self.shots = root, base, browser, shots
        self.tab = self.open()

    def open(self):
        tab = self.browser.new_page(viewport={"width": 1280, "height": 1000})
        tab.goto(self.base + "/")
        return tab

    def shot(self, name: str, tab=None) -> None:
        (tab or self.tab).screenshot(path=str(self.shots / f"serve_{name}.png"), full_page=True)

    def animate(self, tab=None) -> dict:
        """Press Animate and wait for the build's end; return the summary's state and what re-ran."""
        tab = tab or self.tab
        tab.click("#animate")
        tab.wait_for_function("document.querySelector('#summary').dataset.state !== 'running'", timeout=BUILD_S)
        s = tab.locator("#summary")
        return {"state": s.get_attribute("data-state"), "ran": json.loads(s.get_attribute("data-ran") or "[]"),
                "text": s.inner_text()}

    def wait_saved(self, what: str) -> None:
        self.tab.wait_for_function(f"document.querySelector('#edit-status').textContent.startsWith({what!r} + ' saved')"
                                   " || document.querySelector('#edit-status').classList.contains('error')",
                                   timeout=120_000)
        assert "error" not in (self.tab.get_attribute("#edit-status", "class") or ""), self.tab.inner_text("#edit-status")

    def drag(self, selector: str, start: tuple[float, float], end: tuple[float, float]) -> None:
        self.tab.locator(selector).scroll_into_view_if_needed()
        box = self.tab.locator(selector).bounding_box()
        m = self.tab.mouse
        m.move(box["x"] + start[0] * box["width"], box["y"] + start[1] * box["height"])
        m.down()
        m.move(box["x"] + end[0] * box["width"], box["y"] + end[1] * box["height"], steps=12)
        m.up()


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    from playwright.sync_api import sync_playwright

    root = tmp_path_factory.mktemp("serve-browser") / "project"
    root.mkdir()
    (root / "job.toml").write_text('preset = "tiny"\n')
    shots = Path(os.environ.get("SPINUP_SERVE_SHOTS") or tmp_path_factory.mktemp("shots"))
    shots.mkdir(parents=True, exist_ok=True)
    with serving(root, jobs=2) as (base, _app), sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=ARGS)  # Debian's, never a download
        yield Session(root, base, browser, shots)
        browser.close()


def foreground(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("L")) > 127


def test_upload_runs_prepare_and_shows_crop_mask_and_joints(session):
    tab = session.tab
    drawing = session.root.parent / "char1.png"  # the character is named after the file
    shutil.copy(EXAMPLES / "characters" / "char1" / "texture.png", drawing)
    tab.set_input_files("#drawing-file", str(drawing))
    tab.wait_for_function("document.querySelector('#upload-status').textContent.includes('prepared')", timeout=120_000)
    tab.wait_for_function("document.querySelector('#overlay').naturalWidth > 0 && "
                          "document.querySelectorAll('#joints circle').length === 16")
    assert tab.evaluate("[document.querySelector('#mask').width, document.querySelector('#mask').height]") == [508, 602]
    session.shot("1_upload")


def test_erasing_the_mask_and_moving_a_joint_save_the_characters_files(session):
    tab, root = session.tab, session.root
    status, shown = request(session.base, "GET", "/api/characters/char1/mask")  # the mask the page shows
    assert status == 200, shown
    shown = np.asarray(Image.open(io.BytesIO(shown)).convert("L")) > 127
    tab.click("#tool-erase")
    session.drag("#mask", (0.05, 0.96), (0.95, 0.96))  # a stripe along the soles, y = 578 of 602
    tab.click("#save-mask")
    session.wait_saved("mask")
    saved = foreground(root / "characters" / "char1" / "mask.png")
    removed, added = shown & ~saved, saved & ~shown
    rows = np.nonzero(removed.any(axis=1))[0]
    assert status == 200 and saved.shape == (602, 508) and added.sum() == 0 and removed.sum() > 300
    assert 550 < rows.min(), rows.min()  # only where the brush went
    before = {j["name"]: j["loc"] for j in tab.evaluate("state.skeleton")}
    tab.click("#tool-joints")
    box = tab.locator('#joints circle[data-name="left_hand"]').bounding_box()
    stage = tab.locator("#stage").bounding_box()
    cx, cy = box["x"] + box["width"] / 2 - stage["x"], box["y"] + box["height"] / 2 - stage["y"]
    session.drag("#stage", (cx / stage["width"], cy / stage["height"]),
                 ((cx + 30) / stage["width"], (cy - 40) / stage["height"]))
    session.shot("2_edit")
    tab.click("#save-joints")
    session.wait_saved("joints")
    cfg = yaml.safe_load((root / "characters" / "char1" / "char_cfg.yaml").read_text())
    after = {j["name"]: j["loc"] for j in cfg["skeleton"]}
    assert (cfg["width"], cfg["height"]) == (508, 602) and set(after) == set(before)
    moved = [n for n in after if np.hypot(*np.subtract(after[n], before[n])) > 2]
    assert moved == ["left_hand"], (moved, after["left_hand"], before["left_hand"])
    job = (root / "job.toml").read_text()
    assert 'mask = "characters/char1/mask.png"' in job and 'joints = "characters/char1/char_cfg.yaml"' in job


def test_animate_builds_and_the_clip_plays(session):
    got = session.animate()
    assert got["state"] == "ran", got
    session.tab.wait_for_function("(() => { const v = document.querySelector('#clips video');"
                                  " return v && v.readyState >= 2 && v.currentTime > 0 && !v.paused; })()",
                                  timeout=30_000)
    links = session.tab.eval_on_selector_all("#clips a", "as => as.map(a => [a.textContent, a.href])")
    assert [t for t, _ in links] == ["GIF", "MP4", "GLB", "FBX"]
    for _, href in links:
        path = session.root / "out" / href.split("/files/")[1].split("?")[0]
        assert path.is_file() and path.stat().st_size > 0, href
    href = session.tab.get_attribute("#viewer-3d a", "href")  # the report, whose 3D viewer the slot shows
    status, page = request(session.base, "GET", href.removeprefix(session.base))
    assert status == 200 and b"char1/dab/front" in page
    viewer = session.tab.frame_locator("#report-frame").locator("section#viewer-char1")
    viewer.wait_for(timeout=30_000)
    if BUNDLE.is_file():  # built by `make viewer` (make test builds it first)
        viewer.locator("canvas").wait_for(timeout=30_000)
    session.shot("3_animate")


def test_a_second_animate_is_cached(session):
    got = session.animate()
    assert got["state"] == "cached" and got["ran"] == [] and got["text"].startswith("cached"), got
    session.tab.wait_for_function("document.querySelector('#clips video') !== null")
    session.shot("4_cached")


def test_moving_a_joint_reruns_only_what_depends_on_it(session):
    from spinup import runs
    from store import Store

    tab = session.tab
    box = tab.locator('#joints circle[data-name="right_foot"]').bounding_box()
    stage = tab.locator("#stage").bounding_box()
    cx, cy = box["x"] + box["width"] / 2 - stage["x"], box["y"] + box["height"] / 2 - stage["y"]
    session.drag("#stage", (cx / stage["width"], cy / stage["height"]),
                 ((cx - 20) / stage["width"], (cy - 10) / stage["height"]))
    tab.click("#save-joints")
    session.wait_saved("joints")
    loaded = runs.load(session.root / "job.toml", ["char1"])
    plan = runs.dry_run(loaded, Store(session.root / ".spinup"))
    may = {f"{o.node.task} ({o.node.target})" for o in plan.values() if o.status != "cached"}
    got = session.animate()
    assert got["state"] == "ran" and "rig (char1)" in got["ran"], got
    assert set(got["ran"]) <= may and len(may) < len(plan), (got["ran"], may)
    assert not any(r.startswith(("read_motion", "prepare")) for r in got["ran"]), got["ran"]
    assert "re-ran" in got["text"] and "rig (char1)" in got["text"]
    session.shot("5_rerun")


def test_two_tabs_animating_at_once_share_the_store_safely(session):
    from store import Store, maintenance

    tabs = [session.tab, session.open()]
    for tab in tabs:
        tab.wait_for_function("!document.querySelector('#step-animate').hidden")
        tab.check('#cameras input[value="side"]')
    for tab in tabs:
        tab.click("#animate")
    for tab in tabs:
        tab.wait_for_function("document.querySelector('#summary').dataset.state !== 'running'", timeout=BUILD_S)
    ran = [set(json.loads(t.get_attribute("#summary", "data-ran") or "[]")) for t in tabs]
    states = [t.get_attribute("#summary", "data-state") for t in tabs]
    assert "failed" not in states and ran[0] | ran[1], (states, ran)
    assert not ran[0] & ran[1], ran[0] & ran[1]  # each key computed once: the other tab waited on its lock
    for tab in tabs:
        tab.wait_for_selector('#clips figure[data-target="char1/dab/side"] video')
    rep = maintenance.verify(Store(session.root / ".spinup"))
    assert rep.ok and rep.corrupt_objects == [] and rep.broken_entries == []
    session.shot("6_two_tabs", tabs[1])
