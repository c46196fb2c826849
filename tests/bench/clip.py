"""Clip benchmark (issue 18): what a user waits for when they add a motion to a trained character.

    .venv/bin/python -m tests.bench.clip               # char1: cold build, 3 new motions, old-vs-new stylize
    .venv/bin/python -m tests.bench.clip --repeats 1   # one new motion

Runs the real CLI (`spinup make JOB -j 2 --report`) on a job of char1 with 2-s clips at 12 frames/s
and the front and orbit cameras, in a store of its own (bench/store-clip, kept between runs so the
character is built once). Each "new motion" is a bundled motion seen from a camera turned by a few
thousandths of a degree (a fresh turn per run and repeat): the same work as a new motion, with
fresh frames, so render, stylize and encode run (retarget too, the first time a motion is seen)
while everything trained for char1 stays cached. The first motion's clips are then stylised again with the
settings this replaced (`bf16 = true`, no crop) and with fp32 on full frames, in the same run.
Writes bench/results/clip.json and prints a table.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SPINUP = str(REPO / ".venv" / "bin" / "spinup")
CLIP_STAGES = ("retarget", "render", "stylize", "encode")
MOTIONS = ("wave_hello", "jumping_jacks", "zombie", "jumping", "dab")


def job_text(motion: str, azimuth: float, extra: str = "") -> str:
    """A job TOML of char1 playing 2 s of `motion` at 12 frames/s, front and orbit, turned by `azimuth` degrees."""
    ex = REPO / "examples"
    return (f'preset = "default"\n[params.retarget]\nfps = 12.0\nend_s = 2.0\n{extra}\n'
            f'[[characters]]\nname = "char1"\ndrawing = "{ex}/characters/char1/texture.png"\n'
            f'mask = "{ex}/characters/char1/mask.png"\njoints = "{ex}/characters/char1/char_cfg.yaml"\n'
            f'[[motions]]\nname = "{motion}"\nbvh = "{ex}/motions/{motion}.bvh"\n'
            f'[[cameras]]\nname = "front"\nazimuth = {azimuth!r}\n'
            f'[[cameras]]\nname = "orbit"\norbit = true\nazimuth = {azimuth!r}\n')


def make(store: Path, job: Path, report: Path) -> tuple[float, dict]:
    """Run `spinup make` on the job; return (wall seconds, the run report)."""
    t = time.perf_counter()
    subprocess.run([SPINUP, "--store", str(store), "make", str(job), "-j", "2", "--report", str(report)],
                   check=True, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.perf_counter() - t
    return wall, json.loads(report.read_text())


def ran(report: dict, task: str) -> list[float]:
    """Seconds of every `task` the run executed (cache hits excluded)."""
    return [r["seconds"] for r in report["tasks"] if r["task"] == task and r["status"] == "ran"]


def frames_of(report: dict) -> int:
    """Frames per clip: the stylised PNGs of the front clip's stylize output (both clips have the same count)."""
    files = next(o["files"] for nid, o in report["outputs"].items() if nid.endswith("/front:stylize"))
    return sum(f.endswith("_stylized.png") for f in files)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=REPO / "bench" / "store-clip")
    ap.add_argument("--repeats", type=int, default=3, help="new motions to time, count")
    args = ap.parse_args(argv)
    work = REPO / "bench" / "results" / "clip-work"
    work.mkdir(parents=True, exist_ok=True)
    job = work / "character.toml"
    job.write_text(job_text("dab", 0.0))
    wall, rows = make(args.store, job, work / "character.json")
    result: dict = {"character": {"wall_s": round(wall, 2), "tasks_ran": sum(r["status"] == "ran" for r in rows["tasks"]),
                                  "train_s": round(sum(ran(rows, "train_texture") + ran(rows, "train_outline")), 2)}}
    clips = []
    for k in range(args.repeats):
        motion = MOTIONS[k % len(MOTIONS)]
        job = work / f"motion{k}.toml"
        for _ in range(5):  # a turn some earlier run used is cached: take another
            azimuth = round(0.05 + 0.001 * (time.time_ns() // 1000 % 1000), 3)  # < 1.05°: new pixels, same work
            job.write_text(job_text(motion, azimuth))
            wall, rows = make(args.store, job, work / f"motion{k}.json")
            if len(ran(rows, "stylize")) == 2:
                break
        else:
            raise SystemExit(f"bench: the clips of {job.name} stayed cached; expected a fresh camera turn")
        n = frames_of(rows)
        row = {"motion": motion, "frames_per_clip": n, "wall_s": round(wall, 2),
               **{f"{t}_s": round(sum(ran(rows, t)), 2) for t in CLIP_STAGES}}
        if k == 0:  # the old settings run ~7x slower here: once is enough for the ratio
            old = work / f"motion{k}_old.toml"
            old.write_text(job_text(motion, azimuth, "[params.stylize]\nbf16 = true\ncrop = false\n"))
            _, old_rows = make(args.store, old, work / f"motion{k}_old.json")
            row["stylize_old_s"] = round(sum(ran(old_rows, "stylize")), 2)
            nocrop = work / f"motion{k}_nocrop.toml"
            nocrop.write_text(job_text(motion, azimuth, "[params.stylize]\ncrop = false\n"))
            _, nc_rows = make(args.store, nocrop, work / f"motion{k}_nocrop.json")
            row["stylize_nocrop_s"] = round(sum(ran(nc_rows, "stylize")), 2)
        clips.append(row)
        print(json.dumps(row), flush=True)
    n2 = 2 * clips[0]["frames_per_clip"]  # two clips (front, orbit) per motion
    med = {k: statistics.median(c[k] for c in clips if k in c) for k in clips[0] if k.endswith("_s")}
    result["new_motion"] = {"clips": clips, "median": med,
                            "per_frame_task_s": {t: round(med[f"{t}_s"] / n2, 3) for t in CLIP_STAGES},
                            "stylize_old_per_frame_s": round(med["stylize_old_s"] / n2, 3),
                            "stylize_nocrop_per_frame_s": round(med["stylize_nocrop_s"] / n2, 3),
                            "wall_per_frame_s": round(med["wall_s"] / n2, 3)}
    out = REPO / "bench" / "results" / "clip.json"
    out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"character (cold or cached): {result['character']}")
    print("| stage, per frame (640², -j 2) | task seconds |\n|---|---|")
    for t in CLIP_STAGES:
        print(f"| {t} | {result['new_motion']['per_frame_task_s'][t]} |")
    print(f"| stylize with the old settings (bf16, full frame) | {result['new_motion']['stylize_old_per_frame_s']} |")
    print(f"| stylize, fp32, full frame | {result['new_motion']['stylize_nocrop_per_frame_s']} |")
    print(f"new motion, 2 clips of {clips[0]['frames_per_clip']} frames: {round(med['wall_s'], 2)} s wall "
          f"({result['new_motion']['wall_per_frame_s']} s per frame); goal <= 20 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
