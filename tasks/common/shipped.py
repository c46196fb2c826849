"""The shipped model weights that tasks load from tasks/weights/, and their pinned digests.

A task's cache key covers the code it can run, not data files: pinning each file's xxh3-128 here
(a table `shipped` reads) makes a retrained file change the keys of the tasks that load it (prepare).
`make weights-keypoints` / `make weights-segment` re-pin with `python -m tasks.common.shipped NAME`.
The contour detector's weights travel as a task input instead (workflows.drawing_spinup).
"""

from __future__ import annotations

import re
import sys
from collections.abc import Callable
from functools import lru_cache
from pathlib import Path
from typing import Any

from spinup.errors import SpinupError

WEIGHTS = Path(__file__).resolve().parents[1] / "weights"
# file name -> (xxh3-128, the make target that writes it)
PINNED = {
    "keypoints.pt": ("85244c8eacf826f1888f1c77c8ffc6d9", "make weights-keypoints"),
    "segment_net.pt": ("0c81d5f01e415594f0d0f28e1e86c3f4", "make weights-segment"),
}


def shipped(name: str) -> Path:
    """Return the path of shipped weights `name`, checked against its pinned digest."""
    import xxhash

    digest, target = PINNED[name]
    path = WEIGHTS / name
    if not path.is_file():
        raise SpinupError(f"weights {path} are missing; expected the file {target} writes")
    got = xxhash.xxh3_128_hexdigest(path.read_bytes())
    if got != digest:
        raise SpinupError(f"weights {path} have xxh3 {got}, but tasks.common.shipped pins {digest}; "
                          f"expected both updated together ({target})")
    return path


def load_weights(path: Path | str, load: Callable[[Path], Any]) -> Any:
    """Return `load(file)` for a weights file or a training task's output directory (its weights.pt),
    reusing the loaded model while the file keeps its modification time and size."""
    p = Path(path)
    if p.is_dir():
        p = p / "weights.pt"
    if not p.is_file():
        return load(p)  # the loader says what is wrong with the path
    st = p.stat()
    return _cached(load, str(p), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=8)
def _cached(load: Callable[[Path], Any], path: str, mtime_ns: int, size_bytes: int) -> Any:
    return load(Path(path))


def pin(name: str) -> str:
    """Record the xxh3-128 of shipped weights `name` in this module's source; return it."""
    import xxhash

    digest = xxhash.xxh3_128_hexdigest((WEIGHTS / name).read_bytes())
    src = Path(__file__)
    pattern = rf'^(    "{re.escape(name)}": \(")[0-9a-f]*(")'
    src.write_text(re.sub(pattern, rf"\g<1>{digest}\g<2>", src.read_text(), count=1, flags=re.M))
    return digest


if __name__ == "__main__":
    print(pin(sys.argv[1]))
