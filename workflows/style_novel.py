"""Score the stylisation on views the U-Nets never saw, against synthetic ground truth (`spinup eval style --novel`).

Per held-out seed: synth_bipeds (views and mesh) -> synth_seed (the files prepare reads, the generator's
SDF in the prepared frame) -> the character chain of workflows.drawing_spinup with the coarse shape
taken from it (coarse_shape backend "external": exact geometry, so the score isolates stylisation;
the job turns thinning off, which could only move it off the truth) -> per held-out view: novel_pose (rest, arms_up or step) -> render
at the view's azimuth -> stylize -> score_style_novel; eval_style_novel pools the seeds.

Two phases, because prepare reads files: without `data` the graph has only the target `data` (the
synth_seed outputs); `spinup eval style --novel` builds it, exports each seed to DATA/<seed>/ and
loads the job again with `data = DATA`, which adds the targets `s<seed>` and `novel`.

[options]
seeds = "100000:100008"   # held-out synthetic seeds A:B (training of the shipped nets used seeds < 100000)
chunk = 8                 # characters per generator task
data = "DIR"              # the exported synth_seed outputs, DIR/<seed:06d>/ (set by `spinup eval style --novel`)
contour = "ffc"           # contour detector of the chain, as workflows.drawing_spinup
style_prior = "shipped"   # the chain's style prior, as workflows.drawing_spinup ("none": from zero)
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Literal

from pydantic import Field

from spinup.graph import Graph, Node
from spinup.job import Character, Job
from spinup.workflow import Workflow
from tasks import STAGES
from tasks.evaluation.eval_style_novel import METHODS, VIEWS
from workflows import drawing_spinup
from workflows.contour_training import HeldoutOptions, Seeds, parse_seeds, synth_chunks
from workflows.presets import PRESETS

JOB = Path(__file__).resolve().parent / "style_novel.toml"
# view -> (pose of novel_pose, render azimuth in degrees): synth_bipeds.VIEWS, in our camera's convention
CAMERAS = {"az045": ("rest", 45.0), "az090": ("rest", 90.0), "az180": ("rest", 180.0),
           "pose_arms_up": ("arms_up", 0.0), "pose_step": ("step", 0.0)}
SEED_FILES = ("drawing.png", "mask.png", "char_cfg.yaml", "sdf.npz")


class Options(HeldoutOptions):
    seeds: Seeds = Field("100000:100008", description="synthetic held-out seeds A:B")
    chunk: int = Field(8, ge=1, le=1000, description="characters per generator task, count")
    data: str | None = Field(None, description="folder of exported synth_seed outputs <seed:06d>/ (phase 2)")
    contour: Literal["ffc", "baseline", "none"] = Field("ffc", description="contour-line detector of the chain")
    style_prior: str = Field("shipped", description='style prior of the chain: "shipped", "none" or a folder')


def seed_nodes(g: Graph, job: Job, opts: Options) -> dict[int, Node]:
    """Add the generator chunks and one synth_seed per seed; return {seed: synth_seed node}."""
    fixed: dict[str, Any] = {"views": True, "mesh": True}
    if opts.pen is not None:
        fixed["pen"] = opts.pen
    seeds = parse_seeds(opts.seeds)
    chunks = synth_chunks(g, job, seeds, opts.chunk, "heldout", **fixed)
    prep = job.params_for("prepare")
    out = {}
    for s in seeds:
        params = job.params_for("synth_seed", {"synth_seed": {"seed": s, "resolution": prep.resolution,
                                                              "margin": prep.margin}})
        out[s] = g.add("synth_seed", f"data/{s:06d}", params, data=chunks[(s - seeds.start) // opts.chunk])
    return out


def novel_views(g: Graph, job: Job, c: drawing_spinup.CharacterNodes, ch: Character, seed: Node) -> Node:
    """Add the held-out views of one character (pose, render, stylize) and their scoring; return the score node."""
    poses: dict[str, Node] = {}
    frames, styl = [], []
    for view in VIEWS:
        pose, azimuth = CAMERAS[view]
        if pose not in poses:
            poses[pose] = g.add("novel_pose", f"{ch.name}/{pose}", job.params_for("novel_pose", {"novel_pose": {
                "pose": pose}}), rig=c.rig, seed=seed if pose != "rest" else None)
        camera = {"render": {"azimuth": azimuth, "elevation": 0.0, "orbit": False}}
        where = f"{ch.name}/{view}"
        frames.append(g.add("render", where, job.params_for("render", ch.params, camera), mesh=c.mesh, rig=c.rig,
                            animation=poses[pose]))
        styl.append(g.add("stylize", where, job.params_for("stylize", ch.params), frames=frames[-1],
                          texture=c.texture, outline=c.outline, strokes=c.strokes))
    return g.add("score_style_novel", ch.name, job.params_for("score_style_novel", {"score_style_novel": {
        "views": VIEWS}}), seed=seed, frames=frames, stylized=styl)


def character(job: Job, data: Path, s: int) -> Character:
    """The job's character for seed `s` exported under `data`, its coarse shape from the generator's mesh."""
    d = data / f"{s:06d}"
    return Character(name=f"s{s}", drawing=d / "drawing.png", mask=d / "mask.png", joints=d / "char_cfg.yaml",
                     shape=d / "sdf.npz", params={"coarse_shape": {"backend": "external", "external_fit": "none"}})


def build(job: Job) -> Graph:
    """Return the graph with target `data`, and with `data` given, the targets s<seed> and `novel`."""
    opts = job.options_as(Options)
    g = Graph()
    seeds = seed_nodes(g, job, opts)
    g.target("data", list(seeds.values()))
    if opts.data is None:
        return g
    data, chain = job.resolve(opts.data), drawing_spinup.Options(contour=opts.contour, style_prior=opts.style_prior)
    scores, chars = [], []
    for i, (s, seed) in enumerate(seeds.items()):
        ch = character(job, data, s)
        chars.append(drawing_spinup.character_chain(g, job, chain, i, ch))
        scores.append(novel_views(g, job, chars[-1], ch, seed))
        g.target(ch.name, [scores[-1]])
    g.target("novel", [g.add("eval_style_novel", "novel", job.params_for("eval_style_novel"), scores=scores)])
    g.target("prior", prior_nodes(g, job, chars))
    return g


def prior_nodes(g: Graph, job: Job, chars: list[drawing_spinup.CharacterNodes]) -> list[Node]:
    """Add the style prior's two trainings over every character's rest keyframe; return [texture, outline]."""
    keys = [c.keyframe for c in chars]
    tex = g.add("train_style_prior", "prior/texture", job.params_for("train_style_prior", {"train_style_prior": {
        "role": "texture"}}), keyframes=keys, targets=[c.inpainted for c in chars])
    outl = g.add("train_style_prior", "prior/outline", job.params_for("train_style_prior", {"train_style_prior": {
        "role": "outline"}}), keyframes=keys, targets=[c.prepared for c in chars], texture=tex)
    return [tex, outl]


def novel(store, executor, on_event, *, job: Path | None, seeds: str | None, sheet: Path | None,
          target: str = "novel") -> dict[str, Any]:
    """Run both phases through the engine; return the pooled scores (and write the sheet, PNG or JPEG), or
    with `target = "prior"` {"texture", "outline": the train_style_prior outcomes}."""
    import tempfile
    import time

    from spinup import runs
    from spinup.job import load_job
    from workflows.eval_runs import make_all, read_json, write_sheet

    t0 = time.monotonic()
    path = Path(job or JOB)
    options = {**load_job(path).options, **({"seeds": seeds} if seeds else {})}
    with tempfile.TemporaryDirectory(prefix="spinup-novel-") as tmp:
        done = make_all(store, executor, on_event, runs.load(path, ["data"], options=options))
        for o in done.values():
            if o.node.task == "synth_seed":
                d = Path(tmp) / o.node.target.split("/")[1]
                d.mkdir(parents=True)
                store.objects.materialize({k: v for k, v in o.outputs["entries"].items() if k in SEED_FILES}, d,
                                          link=False)
        done = make_all(store, executor, on_event, runs.load(path, [target], options={**options, "data": tmp}))
    if target == "prior":
        return {o.node.target.split("/")[1]: o for o in done.values() if o.node.task == "train_style_prior"}
    o = next(o for o in done.values() if o.node.task == "eval_style_novel")
    doc = {"job": str(path), "seeds": options.get("seeds", Options().seeds), **read_json(store, o, "metrics.json"),
           "wall_s": round(time.monotonic() - t0, 1),
           "ran": sum(1 for x in done.values() if x.status == "ran")}
    if sheet is not None:
        import cv2
        import numpy as np

        png = store.objects.read_bytes(o.outputs["entries"]["sheet.png"]["digest"])
        rgb = cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)[:, :, ::-1]
        doc["sheet"] = str(write_sheet(sheet, rgb, default=".jpg", jpeg_quality=88))
    return doc


def novel_table(doc: dict[str, Any]) -> str:
    """Format `spinup eval style --novel` as a plain-text table: per view, mean over seeds."""
    heads = {"plain": "F", "dark_edges": "F + edges", "stylized": "O"}
    lines = [f"held-out views of synthetic characters (seeds {doc['seeds']}, n={doc['count']}), mean over seeds; "
             "inside the target's mask: PSNR dB / SSIM; stroke F1 (2 px) vs the generator's contour strokes",
             f"{'view':<14}{'mask IoU':>9}" + "".join(f"{heads[m]:>24}" for m in METHODS) + f"{'F1 ceiling':>11}"
             + f"{'false ink O':>12}"]
    for v in doc["views"]:
        r = doc["mean"][v]
        lines.append(f"{v:<14}{r['alignment']['mask_iou']:>9.3f}" + "".join(
            f"{r[m]['psnr']:>9.2f} /{r[m]['ssim']:>6.3f} /{r[m]['stroke_f1']:>6.3f}" for m in METHODS)
            + f"{r['stroke_ceiling']['f1']:>11.3f}" + f"{100 * r['stylized'].get('false_ink', 0.0):>11.2f}%")
    lines.append("mask IoU: render's mask vs the view's silhouette after the fitted similarity; F1 ceiling: the same "
                 "dark-pixel detector on the target itself; false ink: share of the character darker than F by 40 "
                 f"levels, 3 px (per 256) from any G_edge; {doc['wall_s']:.0f} s wall, {doc['ran']} tasks ran")
    return "\n".join(lines)


WORKFLOW = Workflow(build, tasks=STAGES, presets=PRESETS)


PRIOR_JOB = JOB.with_name("style_prior.toml")


def main(argv: list[str] | None = None) -> None:
    """`make weights-style`: build the style prior through the engine and copy it to tasks/weights/."""
    import argparse

    from spinup.console import Console
    from spinup.executors import LocalExecutor
    from store import Store
    from store.outfiles import copy_file

    ap = argparse.ArgumentParser(prog="python -m workflows.style_novel", description=main.__doc__)
    ap.add_argument("--store", type=Path, default=None, help="artifact store (default: $SPINUP_STORE or .spinup)")
    ap.add_argument("-j", "--jobs", type=int, default=2)
    ap.add_argument("--job", type=Path, default=PRIOR_JOB, help="the prior's job (default workflows/style_prior.toml)")
    ap.add_argument("--out", type=Path, default=None, help="write texture.pt and outline.pt here instead of "
                    "tasks/weights/style_*.pt")
    args = ap.parse_args(argv)
    store = Store(args.store).init()
    console, executor = Console(quiet_cached=True), LocalExecutor(args.jobs)
    try:
        done = novel(store, executor, console, job=args.job, seeds=None, sheet=None, target="prior")
    finally:
        console.close()
        executor.close()
    import tempfile

    for role, o in sorted(done.items()):
        with tempfile.TemporaryDirectory() as tmp:
            store.objects.materialize({"weights.pt": o.outputs["entries"]["weights.pt"]}, Path(tmp), link=False)
            dest = args.out / f"{role}.pt" if args.out else drawing_spinup.STYLE_PRIOR[role]
            copy_file(Path(tmp) / "weights.pt", dest)
        print(f"{role}: {dest}")



if __name__ == "__main__":
    main()
