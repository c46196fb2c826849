"""`spinup eval ...`: run an evaluation workflow through the engine (so it is cached) and tabulate it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from spinup import runs
from spinup.errors import SpinupError
from store import Store

DEMO_JOB = Path(__file__).resolve().parents[1] / "workflows" / "demo.toml"


def _read_json(store: Store, outcome, name: str) -> dict[str, Any]:
    entry = outcome.outputs["entries"][name]
    return json.loads(store.objects.read_bytes(entry["digest"]))


def contour(store: Store, executor, on_event, *, seeds: str, job: Path | None, weights: Path | None,
            targets: list[str] = ()) -> dict[str, Any]:
    """Evaluate contour removal on synthetic seeds and the job's drawings; return the results document."""
    options: dict[str, Any] = {"seeds": seeds}
    if weights is not None:
        options["weights"] = str(Path(weights).absolute())
    loaded = runs.load(job or DEMO_JOB, targets, workflow="workflows.contour_eval", options=options, motions=[])
    done = runs.make(loaded, store, executor, on_event)
    failed = [o for o in done.values() if o.status == "failed"]
    if failed:
        raise SpinupError(f"evaluation task {failed[0].node.task} ({failed[0].node.target}) failed: "
                          f"{failed[0].error}; log: {failed[0].log}")
    doc: dict[str, Any] = {"seeds": seeds, "synthetic": None, "real": {}}
    for nid, o in done.items():
        if o.node.task == "eval_contour" and o.outputs:
            doc["synthetic"] = _read_json(store, o, "metrics.json")
        elif o.node.task == "score_contour_removal" and o.outputs:
            doc["real"][o.node.target] = _read_json(store, o, "score.json")
            doc["real"][o.node.target]["overlay"] = o.outputs["entries"]["overlay.png"]["digest"]
    return doc


def contour_table(doc: dict[str, Any]) -> str:
    """Format the contour evaluation as plain-text tables."""
    lines = []
    syn = doc.get("synthetic")
    if syn:
        lines.append(f"synthetic held-out characters (seeds {doc['seeds']}, n={syn['count']}), pixel-level over all images")
        lines.append(f"{'method':<12}{'precision':>11}{'recall':>9}{'F1':>9}{'IoU':>9}{'s/image':>10}")
        for m, r in syn["methods"].items():
            lines.append(f"{m:<12}{r['precision']:>11.3f}{r['recall']:>9.3f}{r['f1']:>9.3f}{r['iou']:>9.3f}"
                         f"{r.get('seconds_per_image', float('nan')):>10.3f}")
    if doc.get("real"):
        lines.append("")
        lines.append("real drawings: stroke-coloured ink left in the silhouette band (lower is better)")
        lines.append(f"{'character':<12}{'drawing':>9}{'baseline':>10}{'ffc':>9}")
        for name, r in doc["real"].items():
            lines.append(f"{name:<12}{r['ink']['drawing']:>9.3f}{r['ink']['baseline']:>10.3f}{r['ink']['ffc']:>9.3f}")
    return "\n".join(lines)
