"""Screenshot a report's first 3D viewer, paused and turned, for the docs (docs/img/report_viewer.png).

    python -m tests.browser.shoot_viewer DIR/index.html OUT.png [--motion NAME] [--at 0.4] [--drag 50]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from tests.browser.check_page import ARGS, chromium


def shoot(page: Path, out: Path, motion: str | None, at: float, drag: int) -> None:
    """Open `page`, pick `motion`, pause at fraction `at` of its clip, drag the canvas `drag` px, screenshot."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=ARGS)
        tab = browser.new_page(viewport={"width": 1400, "height": 1000})
        tab.route("**/*", lambda r: r.continue_() if r.request.url.startswith("file://") else r.abort())
        tab.goto(page.resolve().as_uri(), wait_until="load")
        viewer = tab.locator(".viewer").first
        viewer.scroll_into_view_if_needed()
        tab.wait_for_function("window.spinupViewers && window.spinupViewers[0].state().state === 'ready'",
                              timeout=120_000)
        if motion:
            viewer.locator("select.motion").select_option(label=motion)
            tab.wait_for_function(f"window.spinupViewers[0].state().motion === {json.dumps(motion)}", timeout=120_000)
        viewer.locator("button.play").click()
        viewer.locator("input.time").evaluate(
            f"el => {{ el.value = {round(at * 1000)}; el.dispatchEvent(new Event('input', {{bubbles: true}})); }}")
        box = viewer.locator("canvas").bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        tab.mouse.move(x, y)
        tab.mouse.down()
        tab.mouse.move(x + drag, y - drag / 6, steps=10)
        tab.mouse.up()
        tab.wait_for_timeout(300)
        viewer.screenshot(path=str(out))
        browser.close()


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("page", type=Path)
    ap.add_argument("out", type=Path)
    ap.add_argument("--motion", default=None)
    ap.add_argument("--at", type=float, default=0.4, help="where in the clip, fraction of its length")
    ap.add_argument("--drag", type=int, default=50, help="horizontal orbit drag, CSS pixels (OrbitControls: a canvas height is a full turn)")
    a = ap.parse_args()
    shoot(a.page, a.out, a.motion, a.at, a.drag)
