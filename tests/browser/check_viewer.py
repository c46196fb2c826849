"""Drive the report's 3D viewer in headless Chromium the way a reader would, offline, and say what it saw.

    python -m tests.browser.check_viewer DIR/index.html SHOTS_DIR [DRAWING MASK]

Prints one JSON line: whether the first viewer started, what its canvas shows (share of pixels that
are not the background, and how close the canvas comes to the drawing's main colours), whether two
canvas screenshots 0.5 s apart differ while playing and match while paused, whether a drag turns
the paused view, whether another motion at the same time looks different, the requests that were
not file:// under DIR (all refused), and the images and videos that did not decode. The
screenshots stay in SHOTS_DIR.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tests.browser.check_page import ARGS, chromium, media_failures

BACKGROUND = (238, 238, 238)  # the viewer's clear colour (spinup/viewer/src/viewer.js)


def main_colours(drawing: Path, mask: Path, k: int = 4) -> list[tuple[int, int, int]]:
    """Return the `k` commonest colours of the drawing inside its mask (5-bit bins, bin centres)."""
    import numpy as np
    from PIL import Image

    rgb = np.asarray(Image.open(drawing).convert("RGB"), np.int64)
    keep = np.asarray(Image.open(mask).convert("L").resize(rgb.shape[1::-1])) > 127
    bins = (rgb[keep] >> 3)
    codes, counts = np.unique(bins[:, 0] * 1024 + bins[:, 1] * 32 + bins[:, 2], return_counts=True)
    top = codes[np.argsort(-counts)[:k]]
    return [(int(c // 1024) * 8 + 4, int(c // 32 % 32) * 8 + 4, int(c % 32) * 8 + 4) for c in top]


def canvas_stats(shot: Path, colours: list[tuple[int, int, int]]) -> dict:
    """Share of the canvas that is not background, and per main colour the nearest canvas pixel's distance."""
    import numpy as np
    from PIL import Image

    px = np.asarray(Image.open(shot).convert("RGB"), np.int64).reshape(-1, 3)
    fg = px[np.abs(px - BACKGROUND).max(-1) > 12]
    near = [float(np.sqrt(((fg - c) ** 2).sum(-1)).min()) if len(fg) else 999.0 for c in colours]
    return {"foreground": len(fg) / len(px), "colour_distance": near}


def same(a: Path, b: Path) -> bool:
    """Whether two screenshots have identical pixels."""
    import numpy as np
    from PIL import Image

    return bool(np.array_equal(np.asarray(Image.open(a).convert("RGB")), np.asarray(Image.open(b).convert("RGB"))))


def check(page: Path, shots: Path, drawing: tuple[Path, Path] | None = None) -> dict:
    """Open `page` from disk, drive its first viewer, and return what was seen (see the module's docstring)."""
    from playwright.sync_api import sync_playwright

    page = page.resolve()
    root = page.parent.as_uri() + "/"
    shots.mkdir(parents=True, exist_ok=True)
    refused: list[str] = []
    outside: list[str] = []
    got: dict = {}

    def route(r):
        if r.request.url.startswith(root):
            r.continue_()
        else:
            refused.append(r.request.url)
            r.abort()

    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), headless=True, args=ARGS)
        ctx = browser.new_context(viewport={"width": 1400, "height": 1000}, service_workers="block")
        ctx.route("**/*", route)
        tab = ctx.new_page()
        errors: list[str] = []
        tab.on("pageerror", lambda e: errors.append(str(e)))
        # routes see http(s) only; every request, file:// included, is listed here
        tab.on("request", lambda r: outside.append(r.url) if not r.url.startswith(root) else None)
        tab.goto(page.as_uri(), wait_until="load")
        viewer = tab.locator(".viewer").first
        viewer.scroll_into_view_if_needed()  # a viewer starts when it comes near the screen
        tab.wait_for_function("window.spinupViewers && window.spinupViewers.length && "
                              "['ready', 'error'].includes(window.spinupViewers[0].el.dataset.state)", timeout=60_000)
        got["states"] = tab.evaluate("window.spinupViewers.map(v => v.state())")
        got["page_errors"] = errors
        canvas = viewer.locator("canvas")
        tab.wait_for_timeout(300)
        canvas.screenshot(path=str(shots / "play_a.png"))
        tab.wait_for_timeout(500)
        canvas.screenshot(path=str(shots / "play_b.png"))
        got["playing_differs"] = not same(shots / "play_a.png", shots / "play_b.png")
        viewer.locator("button.play").click()
        got["paused_state"] = tab.evaluate("window.spinupViewers[0].state()")
        canvas.screenshot(path=str(shots / "pause_a.png"))
        tab.wait_for_timeout(500)
        canvas.screenshot(path=str(shots / "pause_b.png"))
        got["paused_equal"] = same(shots / "pause_a.png", shots / "pause_b.png")
        # orbit: a drag across the paused canvas turns the camera, and the picture with it
        box = canvas.bounding_box()
        x, y = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
        tab.mouse.move(x, y)
        tab.mouse.down()
        tab.mouse.move(x + 60, y, steps=6)
        tab.mouse.up()
        canvas.screenshot(path=str(shots / "orbit.png"))
        got["orbit_differs"] = not same(shots / "pause_b.png", shots / "orbit.png")
        got["orbited_state"] = tab.evaluate("window.spinupViewers[0].state()")
        # the same moment of another motion: scrub to 40 % of the clip, switch, scrub there again
        scrub = ("el => { el.value = 400; el.dispatchEvent(new Event('input', {bubbles: true})); }")
        slider = viewer.locator("input.time")
        slider.evaluate(scrub)
        canvas.screenshot(path=str(shots / "motion_a.png"))
        options = viewer.locator("select.motion option").all_inner_texts()
        got["motions"] = options
        if len(options) > 1:
            viewer.locator("select.motion").select_option(index=1)
            # the second motion's model loads when first shown
            tab.wait_for_function(f"window.spinupViewers[0].state().motion === {json.dumps(options[1])}",
                                  timeout=60_000)
            slider.evaluate(scrub)
            canvas.screenshot(path=str(shots / "motion_b.png"))
            got["motion_differs"] = not same(shots / "motion_a.png", shots / "motion_b.png")
            got["switched_state"] = tab.evaluate("window.spinupViewers[0].state()")
            got["clip_shown"] = viewer.locator(".clip").evaluate_all(  # what is laid out, not what is marked
                "els => els.filter(e => e.getClientRects().length).map(e => e.dataset.motion)")
            viewer.locator("select.motion").select_option(index=0)
            tab.wait_for_function(f"window.spinupViewers[0].state().motion === {json.dumps(options[0])}")
        if drawing is not None:
            got["canvas"] = canvas_stats(shots / "pause_a.png", main_colours(*drawing))
        got["bad_images"], got["bad_videos"], got["counts"] = media_failures(tab)
        viewer.screenshot(path=str(shots / "viewer.png"))
        browser.close()
    got["refused_requests"] = refused
    got["outside_requests"] = outside
    return got


if __name__ == "__main__":
    d = (Path(sys.argv[3]), Path(sys.argv[4])) if len(sys.argv) > 4 else None
    print(json.dumps(check(Path(sys.argv[1]), Path(sys.argv[2]), d)))
