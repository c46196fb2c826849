"""`spinup eval prepare`: run workflows.prepare_eval through the engine and print its tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from store import Store


def prepare(store: Store, executor, on_event, *, seeds: str, sheet: Path | None = None) -> dict[str, Any]:
    """Score segmentation and joints on held-out synthetic photos and the bundled real drawings."""
    from workflows.evaluate import _read_json, _run

    done = _run(store, executor, on_event, "workflows.prepare_eval", {"seeds": seeds}, None)
    doc: dict[str, Any] = {"seeds": seeds, "synthetic": None, "real": {}}
    for o in done.values():
        if o.node.task == "eval_prepare" and o.outputs:
            doc["synthetic"] = _read_json(store, o, "metrics.json")
            if sheet is not None:
                sheet.parent.mkdir(parents=True, exist_ok=True)
                sheet.write_bytes(store.objects.read_bytes(o.outputs["entries"]["sheet.png"]["digest"]))
        elif o.node.task == "score_prepare" and o.outputs:
            doc["real"][o.node.target] = _read_json(store, o, "score.json")
    doc["real"] = dict(sorted(doc["real"].items()))
    return doc


def _line(label: str, r: dict[str, Any], iou: str) -> str:
    return (f"{label:<13}" + "".join(f"{r[f'{m}{iou}']:>8.4f}{100 * r[f'{m}_ring']:>7.1f}%" for m in ("flood", "ink"))
            + "".join(f"{r[f'{j}_pck']:>8.3f}{r[f'{j}_px']:>7.1f}" for j in ("skeleton", "net")))


def prepare_table(doc: dict[str, Any]) -> str:
    """Format `spinup eval prepare` as two plain-text tables: synthetic per kind, then real drawings."""
    head = (f"{'':<13}{'old IoU':>8}{'ring':>8}{'new IoU':>8}{'ring':>8}"
            f"{'heur PCK':>8}{'px':>7}{'net PCK':>8}{'px':>7}")
    syn = doc["synthetic"]
    lines = [f"held-out synthetic photos (seeds {doc['seeds']}, n={syn['all']['count']}): median IoU, "
             "mean paper share of the mask's outer 2-px ring, mean PCK@0.1, mean joint error (px at 512)",
             "old = seg_method 'flood' (before issue 11), new = 'ink'; heur = skeleton heuristic, net = keypoint model",
             head]
    lines += [_line(k, r, "_iou_median") for k, r in syn["kinds"].items()]
    lines += [_line("all", syn["all"], "_iou_median"), f"{'worst kind':<13}{min(r['flood_iou_median'] for r in syn['kinds'].values()):>8.4f}"
              f"{'':>8}{min(r['ink_iou_median'] for r in syn['kinds'].values()):>8.4f}", "",
              "real drawings (examples/characters; never trained or tuned on): IoU against the given mask "
              "(and against it snapped to the ink's edge), paper share of the ring",
              head + f"{'tight old':>10}{'new':>7}{'given ring':>11}"]
    for name, r in doc["real"].items():
        lines.append(_line(name, r, "_iou") + f"{r['flood_iou_tight']:>10.4f}{r['ink_iou_tight']:>7.4f}"
                     f"{100 * r['truth_ring']:>10.1f}%")
    return "\n".join(lines)
