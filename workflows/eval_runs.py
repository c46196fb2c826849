"""Run an evaluation workflow through the engine, read its outputs, write its contact sheet: what every
`spinup eval` table shares."""

from __future__ import annotations

import json
from pathlib import Path
from typing import TYPE_CHECKING, Any

from spinup import runs
from spinup.errors import SpinupError
from store import Store

if TYPE_CHECKING:
    import numpy as np

DEMO_JOB = Path(__file__).resolve().parent / "demo.toml"


def read_json(store: Store, outcome, name: str) -> dict[str, Any]:
    """Read output file `name` of a finished task's `outcome` from the store as JSON."""
    entry = outcome.outputs["entries"][name]
    return json.loads(store.objects.read_bytes(entry["digest"]))


def make_all(store: Store, executor, on_event, loaded) -> dict:
    """Make every node of a loaded job; raise SpinupError naming the first failed task and its log."""
    done = runs.make(loaded, store, executor, on_event)
    failed = [o for o in done.values() if o.status == "failed"]
    if failed:
        raise SpinupError(f"evaluation task {failed[0].node.task} ({failed[0].node.target}) failed: "
                          f"{failed[0].error}; log: {failed[0].log}")
    return done


def run_workflow(store: Store, executor, on_event, workflow: str, options: dict[str, Any], job: Path | None) -> dict:
    """Make `workflow` with `options` over `job`'s characters (the demo job's by default), no motions."""
    return make_all(store, executor, on_event, runs.load(job or DEMO_JOB, (), workflow=workflow, options=options,
                                                         motions=[]))


def write_sheet(path: Path, rgb: np.ndarray, default: str = ".png", jpeg_quality: int = 95) -> Path:
    """Write an (H, W, 3) uint8 RGB contact sheet to `path` outside the store, encoded as its suffix says
    (`default` without one): PNG through the deterministic encoder, JPEG at `jpeg_quality`."""
    import tempfile

    from store.outfiles import copy_file, write_file
    from tasks.common.raster import write_png

    path.parent.mkdir(parents=True, exist_ok=True)
    suffix = path.suffix or default
    if suffix.lower() == ".png":
        with tempfile.TemporaryDirectory(prefix="spinup-sheet-") as tmp:
            write_png(Path(tmp) / "sheet.png", rgb)  # the deterministic encoder, then the one outside writer
            copy_file(Path(tmp) / "sheet.png", path)
        return path
    import cv2
    import numpy as np

    try:
        ok, buf = cv2.imencode(suffix, np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
    except cv2.error:  # no encoder for that suffix
        ok = False
    if not ok:
        raise SpinupError(f"--sheet {path}: cannot encode a {path.suffix!r} image; expected .png or .jpg")
    write_file(path, buf.tobytes())
    return path
