"""`spinup eval prepare`: run workflows.prepare_eval through the engine and print its tables."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from store import Store
from tasks.evaluation.eval_prepare import SEG_METHODS as SEG


def prepare(store: Store, executor, on_event, *, seeds: str, sheet: Path | None = None) -> dict[str, Any]:
    """Score segmentation and joints on held-out synthetic photos and the bundled real drawings."""
    from workflows.eval_runs import read_json, run_workflow, write_sheet

    done = run_workflow(store, executor, on_event, "workflows.prepare_eval", {"seeds": seeds}, None)
    doc: dict[str, Any] = {"seeds": seeds, "synthetic": None, "faint": None, "real": {}}
    pictures: dict[str, bytes] = {}
    for o in done.values():
        if o.node.task == "eval_prepare" and o.outputs:
            doc[o.node.target] = read_json(store, o, "metrics.json")
            if o.node.target == "synthetic":
                pictures[""] = store.objects.read_bytes(o.outputs["entries"]["sheet.png"]["digest"])
            else:
                pictures["faint"] = store.objects.read_bytes(o.outputs["entries"]["sheet.png"]["digest"])
        elif o.node.task == "score_prepare" and o.outputs:
            doc["real"][o.node.target] = read_json(store, o, "score.json")
            pictures[o.node.target] = store.objects.read_bytes(o.outputs["entries"]["picture.png"]["digest"])
    doc["real"] = dict(sorted(doc["real"].items()))
    if sheet is not None:
        write_sheet(sheet, prepare_sheet(pictures))
    return doc


def prepare_sheet(pictures: dict[str, bytes]):
    """Compose the synthetic contact sheet with a last row of the real drawings' pictures under it, (H, W, 3) RGB."""
    import cv2
    import numpy as np

    from tasks.evaluation.eval_prepare import contact_sheet

    decode = lambda b: cv2.imdecode(np.frombuffer(b, np.uint8), cv2.IMREAD_COLOR)  # noqa: E731 (BGR is fine)
    syn = decode(pictures.pop(""))
    if "faint" in pictures:
        faint = decode(pictures.pop("faint"))
        faint = np.pad(faint, ((8, 0), (0, max(0, syn.shape[1] - faint.shape[1])), (0, 0)), constant_values=255)
        syn = np.concatenate([syn, faint[:, : syn.shape[1]]], 0)
    real = contact_sheet([(name, decode(b)[:, :, ::-1]) for name, b in sorted(pictures.items())])[:, :, ::-1]
    real = np.pad(real, ((8, 0), (0, max(0, syn.shape[1] - real.shape[1])), (0, 0)), constant_values=255)
    return np.ascontiguousarray(np.concatenate([syn, real[:, : syn.shape[1]]], 0)[:, :, ::-1])


def _line(label: str, r: dict[str, Any], iou: str) -> str:
    return (f"{label:<13}" + "".join(f"{r[f'{m}{iou}']:>8.4f}{100 * r[f'{m}_ring']:>7.1f}%" for m in SEG)
            + "".join(f"{r[f'{j}_pck']:>8.3f}{r[f'{j}_px']:>7.1f}" for j in ("skeleton", "net")))


def prepare_table(doc: dict[str, Any]) -> str:
    """Format `spinup eval prepare` as plain-text tables: synthetic per kind, faint photos, real drawings."""
    head = (f"{'':<13}" + "".join(f"{m + ' IoU':>8}{'ring':>8}" for m in SEG)
            + f"{'heur PCK':>8}{'px':>7}{'net PCK':>8}{'px':>7}")
    syn = doc["synthetic"]
    lines = [f"held-out synthetic photos (seeds {doc['seeds']}, n={syn['all']['count']}): median IoU, "
             "mean paper share of the mask's outer 2-px ring, mean PCK@0.1, mean joint error (px at 512)",
             "flood = AnimatedDrawings' recipe, ink / faint = classical, net = learned, auto = the default (picks "
             "among them); joints on the 'auto' mask: heur = skeleton heuristic, net = keypoint model",
             head]
    lines += [_line(k, r, "_iou_median") for k, r in syn["kinds"].items()]
    worst = "".join(f"{min(r[f'{m}_iou_median'] for r in syn['kinds'].values()):>8.4f}{'':>8}" for m in SEG)
    lines += [_line("all", syn["all"], "_iou_median"), f"{'worst kind':<13}{worst}"]
    if doc.get("faint"):
        f = doc["faint"]["all"]
        lines += ["", f"held-out faint phone photos (2000 px, n={f['count']}): median IoU; worst IoU below", head,
                  _line("faint", f, "_iou_median"), f"{'faint worst':<13}"
                  + "".join(f"{f[f'{m}_iou_min']:>8.4f}{'':>8}" for m in SEG),
                  f"{'seconds':<13}" + "".join(f"{f[f'{m}_seconds']:>8.2f}{'':>8}" for m in SEG)]
    lines += ["", "real drawings (examples/characters): IoU against the given mask (and against it snapped to "
              "the ink's edge), paper share of the ring",
              head + "".join(f"{'tight ' + m:>11}" for m in SEG) + f"{'given ring':>11}"]
    for name, r in doc["real"].items():
        lines.append(_line(name, r, "_iou") + "".join(f"{r[f'{m}_iou_tight']:>11.4f}" for m in SEG)
                     + f"{100 * r['truth_ring']:>10.1f}%")
    return "\n".join(lines)
