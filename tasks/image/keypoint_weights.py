"""Where the shipped keypoint-network weights live, and their digest (issue 11).

prepare's cache key covers the source of the modules it imports, not data files: pinning the
weights' xxh3-128 here makes a retrained tasks/weights/keypoints.pt change prepare's key (make
weights-keypoints rewrites SHIPPED_XXH3). Kept apart from keypoint_net so that rewriting the
digest does not change the training task's key.
"""

from __future__ import annotations

import re
from pathlib import Path

from spinup.errors import SpinupError

SHIPPED = Path(__file__).resolve().parents[1] / "weights" / "keypoints.pt"
SHIPPED_XXH3 = "85244c8eacf826f1888f1c77c8ffc6d9"


def shipped_weights() -> Path | None:
    """The shipped weights file, checked against SHIPPED_XXH3; None when it is missing."""
    import xxhash

    if not SHIPPED.is_file():
        return None
    got = xxhash.xxh3_128_hexdigest(SHIPPED.read_bytes())
    if got != SHIPPED_XXH3:
        raise SpinupError(f"keypoint weights {SHIPPED} have xxh3 {got}, but keypoint_weights.SHIPPED_XXH3 is "
                          f"{SHIPPED_XXH3}; expected both updated together (make weights-keypoints)")
    return SHIPPED


def write_shipped_digest() -> str:
    """Record the xxh3-128 of the shipped weights as SHIPPED_XXH3 in this module's source; returns it."""
    import xxhash

    digest = xxhash.xxh3_128_hexdigest(SHIPPED.read_bytes())
    src = Path(__file__)
    text = re.sub(r'^SHIPPED_XXH3 = "[^"]*"$', f'SHIPPED_XXH3 = "{digest}"', src.read_text(), count=1, flags=re.M)
    src.write_text(text)
    return digest
