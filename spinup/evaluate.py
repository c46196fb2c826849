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


def _run(store: Store, executor, on_event, workflow: str, options: dict[str, Any], job: Path | None) -> dict:
    loaded = runs.load(job or DEMO_JOB, (), workflow=workflow, options=options, motions=[])
    done = runs.make(loaded, store, executor, on_event)
    failed = [o for o in done.values() if o.status == "failed"]
    if failed:
        raise SpinupError(f"evaluation task {failed[0].node.task} ({failed[0].node.target}) failed: "
                          f"{failed[0].error}; log: {failed[0].log}")
    return done


def geometry(store: Store, executor, on_event, *, seeds: str) -> dict[str, Any]:
    """Evaluate the geometry stages on synthetic seeds with ground-truth meshes."""
    done = _run(store, executor, on_event, "workflows.geometry_eval", {"seeds": seeds}, None)
    o = next(o for o in done.values() if o.node.task == "eval_geometry")
    return {"seeds": seeds, **_read_json(store, o, "metrics.json")}


def geometry_table(doc: dict[str, Any]) -> str:
    """Format the geometry evaluation as a plain-text table."""
    lines = [f"synthetic characters (seeds {doc['seeds']}, n={doc['count']}), means; "
             f"{doc['seconds_per_character']:.1f} s per character (shape + 2 cuts + thin)",
             f"{'variant':<16}{'IoU':>8}{'watertight':>12}{'Chamfer px':>12}{'% height':>10}{'thin err px':>13}"]
    for var, label in (("nocut", "no-cut-no-thin"), ("cut", "only-cut"), ("thin", "cut-and-thin")):
        r = doc["mean"][var]
        lines.append(f"{label:<16}{r['iou']:>8.4f}{r['watertight']:>12.2f}{r['chamfer_px']:>12.2f}"
                     f"{r['chamfer_pct_height']:>10.2f}{r['thin_mae_px']:>13.2f}")
    return "\n".join(lines)


def contour(store: Store, executor, on_event, *, seeds: str, job: Path | None, weights: Path | None) -> dict[str, Any]:
    """Evaluate contour removal on synthetic seeds and the job's drawings; return the results document."""
    options: dict[str, Any] = {"seeds": seeds}
    if weights is not None:
        options["weights"] = str(Path(weights).absolute())
    done = _run(store, executor, on_event, "workflows.contour_eval", options, job)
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
