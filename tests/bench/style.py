"""Speed/quality of the stylisation U-Nets' design choices (paper §3.4) on synthetic characters.

    .venv/bin/python -m tests.bench.style            # full table (~30-40 min on 2 cores)
    .venv/bin/python -m tests.bench.style --quick    # smoke run (~3 min): two configs, few steps

Stand-in keyframe pairs come from tasks.synth.synth_bipeds: F = albedo (flat colours), G_mask = silhouette,
G_pos = (x/R, 1 - y/R), G_edge = Canny (50/150) on 8-bit depth, texture target = clean.png (the sheet
without strokes), drawing target = drawing.png, drawing mask = mask.png. synth_bipeds' views/ have no
positional hint or contour-free image, so held-out quality is scored on held-out tiles of the
keyframe (never touched by a training patch, see tasks.style.style_training.split_holdout), plus on the
keyframe rotated by 180° (a head-down frame: what RIC convs are for), over the whole mask.
Run it with SPINUP_THREADS=1 on a shared machine (two 2-thread torch processes on 2 cores stall
each other ~20-40×). Each config trains both stages (train_texture, train_outline) through the task functions; times are
from one run on a shared machine, so compare them as ratios within the run.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from store.outfiles import write_file

R = 512


def write_standin(seed: int, root: Path, resolution: int = R, rotate: int = 0) -> dict[str, Path]:
    """Write one synthetic keyframe pair: root/{keyframe, inpainted, prepared}; rotate = quarter turns (np.rot90)."""
    import cv2
    import numpy as np

    from tasks.common.frames import Frame, write_frame, write_index
    from tasks.common.raster import read_gray, read_rgba, write_png
    from tasks.synth.synth_bipeds import SynthBipedsParams, synth_one

    src = root / "synth"
    if not (src / "meta.json").is_file():
        synth_one(src, seed, SynthBipedsParams(resolution=resolution))
    albedo = read_rgba(src / "albedo.png", "albedo")[0]
    sil = read_gray(src / "silhouette.png", "silhouette") > 127
    depth = np.load(src / "depth.npy")
    fin = np.isfinite(depth)
    near = np.zeros_like(depth)
    if fin.any():
        lo, hi = depth[fin].min(), depth[fin].max()
        near[fin] = 1.0 + (hi - depth[fin]) / max(hi - lo, 1e-6)  # 1 (far) .. 2 (near), 0 = background
    d8 = np.clip(near * 127.5, 0, 255).astype(np.uint8)
    edge = cv2.Canny(d8, 50, 150) > 0
    yy, xx = np.mgrid[0:resolution, 0:resolution].astype(np.float32)
    pos = np.stack([xx / resolution, 1 - yy / resolution], -1) * sil[..., None]
    clean = read_rgba(src / "clean.png", "clean")[0]
    drawing = read_rgba(src / "drawing.png", "drawing")[0]
    dmask = read_gray(src / "mask.png", "mask") > 127
    rot = (lambda a: np.ascontiguousarray(np.rot90(a, rotate))) if rotate else (lambda a: a)
    out = {k: root / (k if not rotate else f"{k}_rot{rotate}") for k in ("keyframe", "inpainted", "prepared")}
    for d in out.values():
        d.mkdir(parents=True, exist_ok=True)
    frame = Frame(color=rot(albedo), mask=rot(sil), pos=rot(pos), edge=rot(edge), depth=rot(near))
    write_frame(out["keyframe"], 0, frame, 20000.0)
    write_index(out["keyframe"], 1, resolution, 1.0, depth_scale=20000.0)
    write_png(out["inpainted"] / "inpainted.png", rot(clean))
    write_png(out["prepared"] / "drawing.png", rot(drawing))
    write_png(out["prepared"] / "mask.png", rot(dmask))
    return out


def _ctx(out: Path):
    from spinup.task import TaskContext

    out.mkdir(parents=True, exist_ok=True)
    return TaskContext(out=out)


def run_config(name: str, tex_params, out_params, pair: dict, rotated: dict, work: Path, infer_frames: int = 4) -> dict:
    """Train both stages with the given params, time inference, score held-out tiles and the rotated frame."""
    import numpy as np

    from tasks.common.frames import read_frame
    from tasks.common.raster import read_prepared, read_rgba
    from tasks.common.scores import masked_scores
    from tasks.style.style_training import load_weights, split_holdout
    from tasks.style.stylize import stylize_frames
    from tasks.style.train_outline import train_outline
    from tasks.style.train_texture import train_texture

    t0 = time.perf_counter()
    tdir, odir = work / name / "texture", work / name / "outline"
    train_texture(_ctx(tdir), tex_params, pair["keyframe"], pair["inpainted"])
    t1 = time.perf_counter()
    train_outline(_ctx(odir), out_params, pair["keyframe"], pair["prepared"], tdir)
    t2 = time.perf_counter()
    rt, ro = (json.loads((d / "train.json").read_text()) for d in (tdir, odir))
    tex, outl = load_weights(tdir, "texture"), load_weights(odir, "outline")
    frame = read_frame(pair["keyframe"], 0)
    frames = [frame] * infer_frames
    stylize_frames(tex, outl, frames[:1], tex_params.bf16)  # warm-up
    ti = time.perf_counter()
    o1, o2 = stylize_frames(tex, outl, frames, tex_params.bf16, batch=2)
    per_frame = (time.perf_counter() - ti) / infer_frames
    clean = read_rgba(pair["inpainted"] / "inpainted.png", "clean")[0]
    drawing, dmask = read_prepared(pair["prepared"])
    region = frame.mask | dmask
    # the tiles held out by each stage (same rng stream as train_patches: seed → split first)
    from tasks.style.style_training import patch_centres
    held = {}
    for stage, p, m in (("texture", tex_params, frame.mask), ("outline", out_params, frame.mask | dmask)):
        if p.holdout > 0:
            _, _, h = split_holdout(patch_centres(m), m.shape, p.patch, p.tile, p.holdout,
                                    np.random.default_rng(p.seed))
            held[stage] = h
    row = {"config": name, "tex_steps": rt["steps"], "out_steps": ro["steps"],
           "tex_steps_per_s": rt["steps_per_second"], "out_steps_per_s": ro["steps_per_second"],
           "train_s": round(t2 - t0, 1), "tex_train_s": round(t1 - t0, 1), "out_train_s": round(t2 - t1, 1),
           "infer_s_per_frame": round(per_frame, 3), "params_tex": rt["parameters"], "params_out": ro["parameters"]}
    both = held.get("texture", np.zeros_like(region)) | held.get("outline", np.zeros_like(region))
    if "texture" in held:
        row["heldout_tex"] = masked_scores(o1[0], clean, held["texture"] & frame.mask)
    if "outline" in held:
        row["heldout_out"] = masked_scores(o2[0], drawing, held["outline"] & region)
    row["seen_out"] = masked_scores(o2[0], drawing, region & ~both)
    row["input_vs_drawing"] = masked_scores(frame.color, drawing, region)
    # head-down frame: the keyframe rotated by 180°, scored over the whole (rotated) mask
    rf = read_frame(rotated["keyframe"], 0)
    _, r2 = stylize_frames(tex, outl, [rf], tex_params.bf16)
    rdraw, rmask = read_prepared(rotated["prepared"])
    row["rot180_out"] = masked_scores(r2[0], rdraw, rf.mask | rmask)
    row["upright_out"] = masked_scores(o2[0], drawing, region)
    return row


def configs(quick: bool):
    from tasks.style.train_outline import PAPER_OUTLINE, TrainOutlineParams
    from tasks.style.train_texture import PAPER_TEXTURE, TrainTextureParams

    def pair(**kw):
        return TrainTextureParams(**kw), TrainOutlineParams(**{k: v for k, v in kw.items() if k != "ric"})

    if quick:
        return {"default(steps=150)": pair(steps=150), "w4(steps=150)": pair(width=4, steps=150)}
    paper_t = {**PAPER_TEXTURE, "steps": 10, "eval_every": 5}
    return {
        "default": pair(),
        "w16": pair(width=16),
        "w12": pair(width=12),
        "no_residual": pair(residual=False),
        "no_rot90": pair(rot90=False),
        "adv0.5": pair(w_adv=0.5),
        "perc_random6": pair(w_perc=6.0, perceptual="random"),
        "adv0.5+perc_random6": pair(w_adv=0.5, w_perc=6.0, perceptual="random"),
        "ric_inner(300 steps)": (TrainTextureParams(ric="inner", steps=300), TrainOutlineParams()),
        "paper_net_no_ric(300 steps)": (TrainTextureParams(**{**PAPER_OUTLINE, "steps": 300}),
                                       TrainOutlineParams(**{**PAPER_OUTLINE, "steps": 300})),
        "paper(10 steps, speed only)": (TrainTextureParams(**paper_t), TrainOutlineParams(**{**PAPER_OUTLINE, "steps": 10,
                                                                                          "eval_every": 5})),
    }


def fmt(rows: list[dict]) -> str:
    head = ("config", "steps t/o", "steps/s t/o", "train s", "infer s/f", "held tex PSNR/SSIM", "held out PSNR/SSIM",
            "rot180 PSNR/SSIM", "upright PSNR/SSIM")

    def ps(d):
        return f"{d['psnr']:.2f}/{d['ssim']:.3f}" if d else "-"

    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        lines.append("| " + " | ".join([
            r["config"], f"{r['tex_steps']}/{r['out_steps']}", f"{r['tex_steps_per_s']}/{r['out_steps_per_s']}",
            f"{r['train_s']}", f"{r['infer_s_per_frame']}", ps(r.get("heldout_tex")), ps(r.get("heldout_out")),
            ps(r.get("rot180_out")), ps(r.get("upright_out"))]) + " |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--seeds", default="3", help="comma-separated synth_bipeds seeds")
    ap.add_argument("--only", default="", help="comma-separated config names")
    ap.add_argument("--json", default="bench/results/style.json")
    a = ap.parse_args()
    rows = []
    cfgs = configs(a.quick)
    if a.only:
        cfgs = {k: v for k, v in cfgs.items() if k in a.only.split(",")}
    with tempfile.TemporaryDirectory() as tmp:
        for seed in [int(s) for s in a.seeds.split(",")]:
            root = Path(tmp) / f"seed{seed}"
            pair = write_standin(seed, root)
            rotated = write_standin(seed, root, rotate=2)
            for name, (tp, op) in cfgs.items():
                row = run_config(name, tp, op, pair, rotated, root / "runs")
                row["seed"] = seed
                rows.append(row)
                print(json.dumps(row), flush=True)
    print(fmt(rows))
    out = Path(a.json)
    out.parent.mkdir(parents=True, exist_ok=True)
    write_file(out, json.dumps(rows, indent=1) + "\n")


if __name__ == "__main__":
    main()
