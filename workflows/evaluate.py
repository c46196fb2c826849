"""`spinup eval ...`: run an evaluation workflow through the engine (so it is cached) and tabulate it.

The command is a plugin of the CLI (entry point group "spinup.commands" in pyproject.toml), so the
engine never imports the workflows or their stages.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from spinup import runs
from store import Store
from workflows.eval_runs import DEMO_JOB, make_all, read_json, run_workflow, write_sheet


def geometry(store: Store, executor, on_event, *, seeds: str) -> dict[str, Any]:
    """Evaluate the geometry stages on synthetic seeds with ground-truth meshes."""
    done = run_workflow(store, executor, on_event, "workflows.geometry_eval", {"seeds": seeds}, None)
    o = next(o for o in done.values() if o.node.task == "eval_geometry")
    return {"seeds": seeds, **read_json(store, o, "metrics.json")}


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


def contour(store: Store, executor, on_event, *, seeds: str, job: Path | None, weights: Path | None,
            real: bool = False, pen: float | None = None, overlays: Path | None = None) -> dict[str, Any]:
    """Evaluate contour removal on synthetic seeds and the job's drawings; return the results document.

    With `real`, also score the hand-labelled drawings (doc["labelled"]); with `overlays`, write every
    real drawing's overlay PNGs into that folder (<name>_band.png, <name>_labelled.png)."""
    options: dict[str, Any] = {"seeds": seeds, "real": real}
    if pen is not None:
        options["pen"] = pen
    if weights is not None:
        options["weights"] = str(Path(weights).absolute())
    done = run_workflow(store, executor, on_event, "workflows.contour_eval", options, job)
    doc: dict[str, Any] = {"seeds": seeds, "synthetic": None, "real": {}}
    if real:
        doc["labelled"] = {}
    for o in done.values():
        if o.node.task == "eval_contour" and o.outputs:
            doc["synthetic"] = read_json(store, o, "metrics.json")
        elif o.node.task == "score_contour_removal" and o.outputs:
            doc["real"][o.node.target] = read_json(store, o, "score.json")
            doc["real"][o.node.target]["overlay"] = o.outputs["entries"]["overlay.png"]["digest"]
        elif o.node.task == "score_contour_real" and o.outputs:
            name = o.node.target.split("/")[0]
            doc["labelled"][name] = read_json(store, o, "score.json")
            doc["labelled"][name]["overlay"] = o.outputs["entries"]["overlay.png"]["digest"]
    doc["real"] = dict(sorted(doc["real"].items()))
    if real:
        doc["labelled"] = dict(sorted(doc["labelled"].items()))
    if real and doc["labelled"]:
        doc["labelled_summary"] = labelled_summary(doc["labelled"])
    if overlays is not None:
        from store.outfiles import write_inside

        for kind, rows in (("band", doc["real"]), ("labelled", doc.get("labelled", {}))):
            for name, r in rows.items():
                write_inside(overlays, f"{name}_{kind}.png", data=store.objects.read_bytes(r["overlay"]))
    return doc


def labelled_summary(rows: dict[str, dict[str, Any]]) -> dict[str, float]:
    """Pool the hand-labelled drawings: pixel P/R/F1 over all of them, median and minimum face ink kept."""
    import statistics

    from tasks.common.scores import scores

    pooled = scores(*(sum(r["counts"][k] for r in rows.values()) for k in ("tp", "fp", "fn")))
    kept = [r["face_kept"] for r in rows.values()]
    return {**pooled, "face_kept_median": statistics.median(kept), "face_kept_min": min(kept)}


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
    if doc.get("labelled"):
        lines.append("")
        lines.append("real drawings against hand labels (tests/fixtures/contour_labels): FFC M_c pixels; "
                     "face ink kept after inpainting")
        lines.append(f"{'character':<12}{'precision':>11}{'recall':>9}{'F1':>9}{'face kept':>11}")
        for name, r in doc["labelled"].items():
            lines.append(f"{name:<12}{r['precision']:>11.3f}{r['recall']:>9.3f}{r['f1']:>9.3f}{r['face_kept']:>11.3f}")
        s = doc["labelled_summary"]
        lines.append(f"{'pooled':<12}{s['precision']:>11.3f}{s['recall']:>9.3f}{s['f1']:>9.3f}"
                     f"{s['face_kept_median']:>11.3f}  (face kept: median; min {s['face_kept_min']:.3f})")
    return "\n".join(lines)


def motion(store: Store, executor, on_event, *, job: Path | None, sheet: Path | None = None,
           sheet_fps: float = 2.0) -> dict[str, Any]:
    """Retarget every motion of the job onto every character; collect the motion-consistency scores.

    With `sheet`, also render every clip from the front at `sheet_fps` and write a contact sheet
    (a row per character, the motions side by side)."""
    loaded = runs.load(job or DEMO_JOB, (), until="retarget")
    done = make_all(store, executor, on_event, loaded)
    rows = {o.node.target: read_json(store, o, "consistency.json")
            for o in done.values() if o.node.task == "retarget" and o.outputs}
    doc = {"job": str(loaded.job.path), "units": "degrees", "rows": dict(sorted(rows.items()))}
    if sheet is not None:
        from spinup.job import Camera

        params = {**loaded.job.params, "retarget": {**loaded.job.params.get("retarget", {}), "fps": sheet_fps}}
        clips = runs.load(loaded.job.path, (), until="render", params=params, cameras=[Camera(name="front")])
        done = make_all(store, executor, on_event, clips)
        doc["sheet"] = str(write_sheet(sheet, clip_sheet(store, done)))
    return doc


def clip_sheet(store: Store, done: dict, thumb: int = 128, per_clip: int = 4):
    """Compose an (H, W, 3) uint8 RGB contact sheet of `per_clip` evenly spaced frames of every rendered clip."""
    import tempfile

    import numpy as np

    from tasks.common.frames import on_white, read_frame, read_index

    clips: dict[str, dict[str, Any]] = {}
    for o in done.values():
        if o.node.task == "render" and o.outputs:
            char, motion_name, _ = o.node.target.split("/")
            clips.setdefault(char, {})[motion_name] = o
    rows = []
    with tempfile.TemporaryDirectory(prefix="spinup-sheet-") as tmp:
        for char in sorted(clips):
            cells = []
            for motion_name in sorted(clips[char]):
                d = Path(tmp) / char / motion_name
                d.mkdir(parents=True)
                store.objects.materialize(clips[char][motion_name].outputs["entries"], d, link=False)
                n = read_index(d)["count"]
                for i in np.linspace(0, n - 1, per_clip).round().astype(int):
                    cells.append(_thumb(on_white(read_frame(d, int(i))), thumb))
            rows.append(np.concatenate(cells, 1))
    width = max(r.shape[1] for r in rows)
    return np.concatenate([np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows])


def _thumb(img, side: int):
    import cv2

    return cv2.resize(img, (side, side), interpolation=cv2.INTER_AREA)


def motion_table(doc: dict[str, Any]) -> str:
    """Format the motion-consistency scores (mean / max angle per bone group) as a plain-text table."""
    groups = ("arms", "legs", "spine", "head", "overall")
    lines = ["angle between each mapped source bone and the retargeted bone, degrees (mean / max over frames)",
             f"{'character/motion':<24}{'skeleton':<24}" + "".join(f"{g:>15}" for g in groups)]
    for target, r in doc["rows"].items():
        cells = [r["overall"] if g == "overall" else r["groups"][g] for g in groups]
        lines.append(f"{target:<24}{r['table']:<24}" + "".join(
            f"{c['mean']:>7.4f} /{c['max']:>6.4f}" if c["mean"] is not None else f"{'-':>15}" for c in cells))
    return "\n".join(lines)


def style(store: Store, executor, on_event, *, job: Path | None) -> dict[str, Any]:
    """Score the stylisation: the rest-pose frame against the drawing, and frame-to-frame flicker.

    Per character: masked PSNR/SSIM against the drawing of the unstylised keyframe render, of the
    texture stage O' and of the stylised O; flicker on the first motion's first camera."""
    import tempfile

    from tasks.evaluation.style_scores import flicker, rest_scores

    base = runs.load(job or DEMO_JOB, ())
    chars = [c.name for c in base.job.characters]
    clip = f"{base.job.motions[0].name}/{base.job.cameras[0].name}" if base.job.motions else None
    targets = chars + ([f"{c}/{clip}" for c in chars] if clip else [])
    done = make_all(store, executor, on_event, runs.load(base.job.path, targets, until="stylize"))
    by = {(o.node.task, o.node.target): o for o in done.values() if o.outputs}
    rows = {}
    with tempfile.TemporaryDirectory(prefix="spinup-style-") as tmp:
        def get(task: str, target: str) -> Path:
            d = Path(tmp) / target / task
            if not d.exists():
                d.mkdir(parents=True)
                store.objects.materialize(by[(task, target)].outputs["entries"], d, link=False)
            return d

        for c in chars:
            rows[c] = rest_scores(get("prepare", c), get("inpaint", c), get("keyframe", c), get("stylize", c))
            if clip:
                rows[c]["flicker"] = flicker(get("render", f"{c}/{clip}"), get("stylize", f"{c}/{clip}"))
    return {"job": str(base.job.path), "clip": clip, "rows": rows}


TEXTURE_HEAD = "texture O'"


def style_table(doc: dict[str, Any]) -> str:
    """Format the style scores as a plain-text table."""
    lines = ["rest-pose front frame vs the drawing, inside the drawing's mask: PSNR dB / SSIM",
             f"{'character':<11}{'unstylized F':>16}{'F + dark edges':>16}{TEXTURE_HEAD:>16}{'stylized O':>16}"
             f"{'flicker F':>11}{'flicker O':>11}"]
    for c, r in doc["rows"].items():
        fl = r.get("flicker") or {}
        lines.append(f"{c:<11}" + "".join(f"{r[k]['psnr']:>9.2f} /{r[k]['ssim']:>5.3f}" for k in ("plain", "dark_edges", "texture", "stylized"))
                     + f"{fl.get('plain', float('nan')):>11.2f}{fl.get('stylized', float('nan')):>11.2f}")
    lines.append(f"flicker: mean |colour change| (8-bit levels) of the same surface point (matched by G_pos) "
                 f"between consecutive frames of {doc['clip']}")
    return "\n".join(lines)


def command(add_parser) -> None:
    """Add `spinup eval` to the CLI's subcommands."""
    ev = add_parser("eval", help="measure a stage (contour removal, geometry, motion retargeting)")
    ev.add_argument("what", choices=["contour", "geometry", "motion", "prepare", "style"])
    ev.add_argument("--seeds", default=None, help="synthetic held-out seeds A:B (contour: 100000:100064, "
                    "geometry: 100000:100008, prepare: 100000:100096)")
    ev.add_argument("--job", type=Path, default=None, help="real drawings (and motions) to score (default: the bundled demo job)")
    ev.add_argument("--weights", type=Path, default=None, help="FFC weights (default: the shipped ones)")
    ev.add_argument("--json", type=Path, default=None, metavar="FILE", help="also write the results as JSON")
    ev.add_argument("--real", action="store_true",
                    help="contour: also score the real drawings against their hand labels (P/R/F1, face ink kept)")
    ev.add_argument("--pen", type=float, default=None,
                    help="contour: interior pen linework chance of the synthetic held-out characters (0 = pre-issue-12)")
    ev.add_argument("--overlays", type=Path, default=None, metavar="DIR",
                    help="contour: write the real drawings' overlays (kept ink green, removed red) into DIR")
    ev.add_argument("--sheet", type=Path, default=None, metavar="PNG",
                    help="motion: also render every clip from the front at 2 fps and write a contact sheet; "
                    "prepare: write the contact sheet of masks and joints")
    ev.add_argument("--novel", action="store_true",
                    help="style: score held-out views of synthetic characters against their ground truth "
                    "(workflows/style_novel.toml; --seeds default 100000:100008, --sheet a JPEG/PNG)")
    ev.add_argument("-j", "--jobs", type=int, default=2)
    ev.set_defaults(handler=run_eval)


def run_eval(args) -> int:
    """Run `spinup eval WHAT` and print its table."""
    from spinup.cli import open_store
    from spinup.console import Console
    from spinup.executors import LocalExecutor

    console, executor = Console(quiet_cached=True), LocalExecutor(args.jobs)
    try:
        if args.what == "contour":
            doc = contour(open_store(args), executor, console, seeds=args.seeds or "100000:100064",
                           job=args.job, weights=args.weights, real=args.real, pen=args.pen,
                           overlays=args.overlays)
        elif args.what == "prepare":
            from workflows.prepare_report import prepare

            doc = prepare(open_store(args), executor, console, seeds=args.seeds or "100000:100096", sheet=args.sheet)
        elif args.what == "style" and args.novel:
            from workflows.style_novel import novel

            doc = novel(open_store(args), executor, console, job=args.job, seeds=args.seeds, sheet=args.sheet)
        elif args.what == "style":
            doc = style(open_store(args), executor, console, job=args.job)
        elif args.what == "motion":
            doc = motion(open_store(args), executor, console, job=args.job, sheet=args.sheet)
        else:
            doc = geometry(open_store(args), executor, console, seeds=args.seeds or "100000:100008")
    finally:
        console.close()
        executor.close()
    from workflows.prepare_report import prepare_table
    from workflows.style_novel import novel_table

    tables = {"contour": contour_table, "geometry": geometry_table, "motion": motion_table,
              "prepare": prepare_table, "style": style_table}
    print((novel_table if args.what == "style" and args.novel else tables[args.what])(doc))
    if args.json:
        from store.outfiles import write_file

        args.json.parent.mkdir(parents=True, exist_ok=True)
        write_file(args.json, json.dumps(doc, indent=1, sort_keys=True))
    return 0
