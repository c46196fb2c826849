"""Clip benchmark (issue 18): what a user waits for when they add a motion to a trained character.

    .venv/bin/python -m tests.bench.clip               # char1: cold build, 3 new motions, raster vs Blender render
    .venv/bin/python -m tests.bench.clip --repeats 1   # one new motion

Runs the real CLI (`spinup make JOB -j 2 --report`) on a job of char1 with 2-s clips at 12 frames/s
and the front and orbit cameras, in a store of its own (bench/store-clip, kept between runs so the
character is built once). Each "new motion" is a bundled motion seen from a camera turned by a few
thousandths of a degree (a fresh turn per run and repeat): the same work as a new motion, with
fresh frames, so render, stylize and encode run (retarget too, the first time a motion is seen)
while everything trained for char1 stays cached. The first motion's clips are then made again with
`engine = "blender"` (the renderer before the CPU z-buffer), in the same run, for the ratio.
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

from store.outfiles import write_file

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


def render_engines(store: Path, job: Path, work: Path, motion: str, azimuth: float) -> dict[str, float]:
    """Seconds of the render task for both clips of `job` with each engine, one fresh process per render
    (imports included, as a task pays them), the two engines interleaved on an otherwise idle machine."""
    out = work / "export"
    subprocess.run([SPINUP, "--store", str(store), "export", str(job), str(out)], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    char = out / "char1"
    total = {"raster": 0.0, "blender": 0.0}
    for orbit in (False, True):
        for engine in total:
            code = (f"import time, tempfile; from pathlib import Path; t = time.perf_counter()\n"
                    f"from spinup.task import TaskContext\nfrom tasks.render.render import render, RenderParams\n"
                    f"c = Path({str(char)!r})\nwith tempfile.TemporaryDirectory(dir={str(work)!r}) as d:\n"
                    f"    render(TaskContext(out=Path(d)), RenderParams(engine={engine!r}, orbit={orbit}, "
                    f"azimuth={azimuth}), c / 'colorize', c / 'rig', c / {motion!r} / 'retarget')\n"
                    f"    print(time.perf_counter() - t)")
            p = subprocess.run([sys.executable, "-c", code], cwd=REPO, check=True, capture_output=True, text=True)
            total[engine] += float(p.stdout.strip().splitlines()[-1])
    return {f"render_{e}_alone_s": round(s, 2) for e, s in total.items()}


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
        if k == 0:
            row.update(render_engines(args.store, job, work, motion, azimuth))
        clips.append(row)
        print(json.dumps(row), flush=True)
    n2 = 2 * clips[0]["frames_per_clip"]  # two clips (front, orbit) per motion
    med = {k: statistics.median(c[k] for c in clips if k in c) for k in clips[0] if k.endswith("_s")}
    result["new_motion"] = {"clips": clips, "median": med,
                            "per_frame_task_s": {t: round(med[f"{t}_s"] / n2, 3) for t in CLIP_STAGES},
                            "render_alone_per_frame_s": {e: round(med[f"render_{e}_alone_s"] / n2, 3)
                                                         for e in ("raster", "blender")},
                            "wall_per_frame_s": round(med["wall_s"] / n2, 3)}
    out = REPO / "bench" / "results" / "clip.json"
    write_file(out, json.dumps(result, indent=2) + "\n")
    print(f"character (cold or cached): {result['character']}")
    print("| stage, per frame (640², -j 2) | task seconds |\n|---|---|")
    for t in CLIP_STAGES:
        print(f"| {t} | {result['new_motion']['per_frame_task_s'][t]} |")
    alone = result["new_motion"]["render_alone_per_frame_s"]
    print(f"| render alone (one process at a time): raster {alone['raster']}, blender {alone['blender']} |")
    print(f"new motion, 2 clips of {clips[0]['frames_per_clip']} frames: {round(med['wall_s'], 2)} s wall "
          f"({result['new_motion']['wall_per_frame_s']} s per frame); goal <= 20 s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
