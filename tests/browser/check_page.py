"""Open a report page from disk in headless Chromium and check it the way a reader would see it.

    python -m tests.browser.check_page DIR/index.html SCREENSHOT.png

Prints one JSON line: images that failed to decode, videos that cannot play, requests that left
DIR, and the screenshot's pixel spread (a blank page has none). `check_viewer` drives the 3D viewer.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

# Headless, no GPU, nothing the browser does on its own that could leave the machine; WebGL (the report's
# 3D viewer) through SwiftShader, Chromium's CPU rasteriser, since --disable-gpu leaves no other.
ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
        "--disable-background-networking", "--disable-component-update", "--disable-sync",
        "--use-angle=swiftshader", "--enable-unsafe-swiftshader", "--autoplay-policy=no-user-gesture-required"]


def chromium() -> str:
    """Return the system Chromium's path (Debian's `chromium` package)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        path = shutil.which(name)
        if path:
            return path
    raise FileNotFoundError("no chromium on PATH; install Debian's chromium package (make test does)")


# A video has decoded once it has a frame to show: readyState >= 2 now, or frames played. A playing,
# looping clip drops back to readyState 1 for a moment at each wrap, so "now" alone would be a race.
DECODED = "v => !v.error && v.videoWidth > 0 && (v.readyState >= 2 || v.currentTime > 0 || v.played.length > 0)"


def media_failures(tab) -> tuple[list[str], list, list[int]]:
    """Wait for the page's images and videos; return (images not decoded, [src, error code] of videos
    not decoded, [image count, video count])."""
    tab.wait_for_function("Array.from(document.images).every(i => i.complete)", timeout=30_000)
    try:
        tab.wait_for_function(f"Array.from(document.querySelectorAll('video')).every(v => ({DECODED})(v) || v.error)",
                              timeout=30_000)
    except Exception:  # noqa: BLE001 - reported as videos that cannot play
        pass
    bad_images = tab.evaluate("Array.from(document.images).filter(i => !(i.naturalWidth > 0)).map(i => i.src)")
    bad_videos = tab.evaluate(f"Array.from(document.querySelectorAll('video')).filter(v => !({DECODED})(v))"
                              ".map(v => [v.src, v.error ? v.error.code : null])")
    return bad_images, bad_videos, tab.evaluate("[document.images.length, document.querySelectorAll('video').length]")


def check(page: Path, screenshot: Path) -> dict:
    """Load `page`, wait for media, and return what a reader would notice is broken."""
    from playwright.sync_api import sync_playwright

    page = page.resolve()
    root = page.parent.as_uri()
    outside: list[str] = []
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=chromium(), args=ARGS)
        tab = browser.new_page(viewport={"width": 1200, "height": 900})
        tab.on("request", lambda r: outside.append(r.url) if not r.url.startswith(root) else None)
        tab.goto(page.as_uri(), wait_until="load")
        bad_images, bad_videos, counts = media_failures(tab)
        tab.screenshot(path=str(screenshot), full_page=False)
        browser.close()
    import numpy as np
    from PIL import Image

    shot = np.asarray(Image.open(screenshot).convert("L"), np.float64)
    return {"images": counts[0], "videos": counts[1], "bad_images": bad_images, "bad_videos": bad_videos,
            "outside_requests": outside, "screenshot_std": float(shot.std())}


if __name__ == "__main__":
    print(json.dumps(check(Path(sys.argv[1]), Path(sys.argv[2]))))
