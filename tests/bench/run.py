"""spinup benchmarks: no-op `spinup make` latency and artifact-store throughput.

Run from the repository root::

    .venv/bin/python -m tests.bench.run            # full (~2-4 min): 120 characters, 1 GiB artifact
    .venv/bin/python -m tests.bench.run --quick    # smoke (<1 min): 24 characters, 128 MiB artifact

Prints a results table and writes JSON to ``bench/results/bench.json`` (``bench-quick.json`` with
--quick, so a smoke run never overwrites the full numbers). The machine is small and noisy: every
measurement is repeated, medians are reported, and comparisons are ratios taken within one run
(repeats of different measurements are interleaved round-robin).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from store.outfiles import write_file

REPO = Path(__file__).resolve().parents[2]
VENV_PY = REPO / ".venv" / "bin" / "python"
PY = str(VENV_PY) if VENV_PY.exists() else sys.executable
SPINUP = str(REPO / ".venv" / "bin" / "spinup") if (REPO / ".venv" / "bin" / "spinup").exists() else shutil.which("spinup")
EXAMPLES = REPO / "examples"
FIXTURES = REPO / "tests" / "fixtures"
HEAVY = ("torch", "bpy", "cv2", "numpy", "igl", "pymeshlab", "skimage", "scipy")
PROJECT_PKGS = {"spinup", "store", "workflows", "tasks", "enginewf"}
MiB = 1 << 20
GiB = 1 << 30

NOOP_GOAL_S = 0.5


# ------------------------------------------------------------------------------------------ helpers
def med(xs: list[float]) -> float:
    return statistics.median(xs)


def timed_run(cmd: list[str], env: dict[str, str] | None = None, cwd: Path | None = None) -> tuple[float, subprocess.CompletedProcess]:
    t0 = time.perf_counter()
    cp = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True)
    return time.perf_counter() - t0, cp


def parse_summary(stdout: str) -> dict:
    """Pull the per-status totals and the engine's own wall time out of `spinup make`'s summary."""
    lines = stdout.splitlines()
    head = next((ln for ln in reversed(lines) if ln.startswith("task") and ln.rstrip().endswith("task s")), None)
    total = next((ln for ln in reversed(lines) if ln.startswith("total")), None)
    wall = next((ln for ln in reversed(lines) if ln.startswith("wall time")), None)
    out: dict = {}
    if head and total:
        cols = head.replace("task s", "").split()[1:]
        vals = total.split()[1:]
        out["counts"] = {c.lower(): int(v) for c, v in zip(cols, vals[:-1])}
        out["task_seconds"] = float(vals[-1])
    if wall:
        out["engine_wall_s"] = float(wall.split()[2].rstrip("s"))
    return out


def tail(text: str, n: int = 6) -> str:
    return "\n".join(text.strip().splitlines()[-n:])


# ------------------------------------------------------------------------------- 1. no-op make
def write_job(root: Path, n_chars: int, workflow: str | None) -> Path:
    """Generate a job of `n_chars` characters (cycled byte-identical copies of char1..4) x 5 motions."""
    chars_dir = root / "chars"
    srcs = [EXAMPLES / "characters" / f"char{i}" for i in range(1, 5)]
    lines = []
    if workflow:
        lines.append(f'workflow = "{workflow}"')
    lines += ['preset = "tiny"', ""]
    for i in range(n_chars):
        d = chars_dir / f"c{i:03d}"
        if not d.exists():
            d.mkdir(parents=True)
            for f in ("texture.png", "mask.png", "char_cfg.yaml"):
                shutil.copyfile(srcs[i % 4] / f, d / f)
        # enginewf reads the drawing as text, so give it the (text) joints file as its "drawing".
        drawing = "char_cfg.yaml" if workflow == "enginewf" else "texture.png"
        lines += ["[[characters]]", f'name = "c{i:03d}"', f'drawing = "chars/c{i:03d}/{drawing}"',
                  f'mask = "chars/c{i:03d}/mask.png"', f'joints = "chars/c{i:03d}/char_cfg.yaml"', ""]
    for bvh in sorted((EXAMPLES / "motions").glob("*.bvh"))[:5]:
        lines += ["[[motions]]", f'name = "{bvh.stem}"', f'bvh = "{bvh}"', ""]
    lines += ["[[cameras]]", 'name = "front"', ""]
    job = root / (f"job-{workflow}.toml" if workflow else "job.toml")
    job.write_text("\n".join(lines))
    return job


PHASES_SCRIPT = r"""
import time; t0 = time.perf_counter()
import contextlib, io, json, sys
from spinup.cli import main
t1 = time.perf_counter()
buf = io.StringIO()
with contextlib.redirect_stdout(buf):
    rc = main(sys.argv[1:])
t2 = time.perf_counter()
heavy = sorted(m for m in HEAVY if m in sys.modules)
print("@@" + json.dumps({"rc": rc, "import_s": t1 - t0, "main_s": t2 - t1, "heavy": heavy,
                         "n_modules": len(sys.modules), "summary": buf.getvalue()}))
""".replace("HEAVY", repr(HEAVY))

PROFILE_SCRIPT = r"""
import cProfile, contextlib, io, pstats, sys
from spinup.cli import main
pr = cProfile.Profile()
with contextlib.redirect_stdout(io.StringIO()):
    pr.enable(); main(sys.argv[1:]); pr.disable()
s = io.StringIO()
pstats.Stats(pr, stream=s).sort_stats("cumulative").print_stats(25)
print(s.getvalue())
"""

REAL_IMPORT_SCRIPT = r"""
import sys
import spinup.runs, workflows.drawing_spinup
from spinup.task import get_task
for t in ("prepare", "read_motion"):
    get_task(t)
print(sorted(m for m in HEAVY if m in sys.modules))
""".replace("HEAVY", repr(HEAVY))


def parse_importtime(stderr: str) -> list[tuple[str, int, int, int]]:
    """Return (name, depth, self_us, cumulative_us) per `-X importtime` line."""
    rows = []
    for ln in stderr.splitlines():
        if not ln.startswith("import time:") or "imported package" in ln:
            continue
        parts = ln[len("import time:"):].split("|")
        if len(parts) != 3:
            continue
        name_field = parts[2][1:]
        depth = (len(name_field) - len(name_field.lstrip(" "))) // 2
        rows.append((name_field.strip(), depth, int(parts[0]), int(parts[1])))
    return rows


def bench_noop(n_chars: int, repeats: int) -> dict:
    res: dict = {"characters": n_chars, "motions": 5, "cameras": 1, "preset": "tiny"}
    root = Path(tempfile.mkdtemp(prefix="spinup-bench-noop-"))
    store = root / "spinup-store"  # not "store": a ./store dir would shadow the `store` package for python -c
    try:
        env = dict(os.environ)
        env.pop("SPINUP_STORE", None)

        # Populate with the real workflow; fall back to the engine-test workflow if a stage is broken.
        job = write_job(root, n_chars, None)
        t, cp = timed_run([SPINUP, "--store", str(store), "make", str(job), "-j", "2"], env=env, cwd=root)
        res["real_workflow"] = {"populate_rc": cp.returncode, "populate_s": round(t, 3),
                                "error": tail(cp.stderr or cp.stdout, 3) if cp.returncode else None}
        if cp.returncode == 0:
            res["workflow"] = "workflows.drawing_spinup"
        else:
            res["workflow"] = "enginewf (tests/fixtures/enginewf.py; real workflow failed to populate)"
            env["PYTHONPATH"] = os.pathsep.join(p for p in (str(FIXTURES), env.get("PYTHONPATH")) if p)
            env["SPINUP_WORKFLOWS"] = "enginewf"  # a job file names no code: the operator allows the test workflow
            shutil.rmtree(store, ignore_errors=True)
            job = write_job(root, n_chars, "enginewf")
            t, cp = timed_run([SPINUP, "--store", str(store), "make", str(job), "-j", "2"], env=env, cwd=root)
            if cp.returncode != 0:
                raise RuntimeError(f"populating with enginewf failed too (rc {cp.returncode}):\n{tail(cp.stderr + cp.stdout, 12)}")
        pop = parse_summary(cp.stdout)
        counts = pop.get("counts", {})
        res["populate"] = {"s": round(t, 3), "jobs": 2, "counts": counts, "nodes": sum(counts.values())}
        res["dedupe_note"] = (f"character copies are byte-identical (4 distinct of {n_chars}): content-addressed keys "
                              f"dedupe the work, only {counts.get('ran', '?')} of {sum(counts.values())} nodes really ran")

        make = [SPINUP, "--store", str(store), "make", str(job), "--quiet-cached"]
        # First no-op: may still hash inputs the stat cache refused to trust (files < 2 s old when recorded).
        t_first, cp = timed_run(make, env=env, cwd=root)
        res["first_noop_s"] = round(t_first, 4)

        noop, pyc, engine_wall, all_cached = [], [], [], True
        for _ in range(repeats):  # interleave the floor with the measurement
            t, cp = timed_run(make, env=env, cwd=root)
            s = parse_summary(cp.stdout)
            c = s.get("counts", {})
            all_cached &= cp.returncode == 0 and set(c) == {"cached"} and c["cached"] == res["populate"]["nodes"]
            noop.append(t)
            engine_wall.append(s.get("engine_wall_s", float("nan")))
            t, _ = timed_run([PY, "-c", "pass"])
            pyc.append(t)
        res["noop"] = {"runs": len(noop), "min_s": round(min(noop), 4), "median_s": round(med(noop), 4),
                       "max_s": round(max(noop), 4), "all_s": [round(x, 4) for x in noop],
                       "engine_reported_wall_median_s": round(med(engine_wall), 4),
                       "all_cached": all_cached, "goal_s": NOOP_GOAL_S, "meets_goal": med(noop) <= NOOP_GOAL_S}
        res["python_c_pass"] = {"runs": len(pyc), "min_s": round(min(pyc), 4), "median_s": round(med(pyc), 4)}

        # Phases inside the process (import spinup.cli, then main) and the heavy-module check.
        argv = ["--store", str(store), "make", str(job), "--quiet-cached"]
        phases = []
        for _ in range(3):
            _, cp = timed_run([PY, "-c", PHASES_SCRIPT, *argv], env=env, cwd=root)
            line = next((ln for ln in cp.stdout.splitlines() if ln.startswith("@@")), None)
            if line is None:
                raise RuntimeError(f"phase probe failed: {tail(cp.stderr, 8)}")
            phases.append(json.loads(line[2:]))
        res["phases"] = {"import_spinup_cli_median_s": round(med([p["import_s"] for p in phases]), 4),
                         "main_median_s": round(med([p["main_s"] for p in phases]), 4),
                         "modules_loaded": phases[-1]["n_modules"]}
        res["heavy_modules_after_noop"] = sorted({m for p in phases for m in p["heavy"]})
        _, cp = timed_run([PY, "-c", REAL_IMPORT_SCRIPT], env=env, cwd=REPO)
        res["heavy_modules_real_workflow_import"] = (json.loads(cp.stdout.strip().splitlines()[-1].replace("'", '"'))
                                                     if cp.returncode == 0 else f"failed: {tail(cp.stderr, 1)}")

        # Which imports dominate: -X importtime over the whole no-op make (lazy imports included).
        runs = []
        for _ in range(3):
            _, cp = timed_run([PY, "-X", "importtime", "-c", "import sys; from spinup.cli import main; main(sys.argv[1:])", *argv],
                              env=env, cwd=root)
            runs.append(parse_importtime(cp.stderr))
        pkg_self: dict[str, list[int]] = {}
        top_cum: dict[str, list[int]] = {}
        for rows in runs:
            per_pkg: dict[str, int] = {}
            for name, depth, self_us, cum in rows:
                if depth == 0:
                    top_cum.setdefault(name, []).append(cum)
                root_pkg = name.split(".")[0]
                per_pkg[root_pkg] = per_pkg.get(root_pkg, 0) + self_us
            for k, v in per_pkg.items():
                pkg_self.setdefault(k, []).append(v)
        total_us = med([sum(c for _, d, _, c in rows if d == 0) for rows in runs])
        res["importtime"] = {
            "total_top_level_ms": round(total_us / 1000, 1),
            "top5_top_level": [(n, round(med(v) / 1000, 1)) for n, v in sorted(top_cum.items(), key=lambda kv: -med(kv[1]))[:5]],
            # Summed self time of every module of a root package (lazy submodule imports included).
            "top5_packages_self_sum": [(n, round(med(v) / 1000, 1))
                                       for n, v in sorted(pkg_self.items(), key=lambda kv: -med(kv[1]))[:5]],
        }

        # Where the in-process time of one no-op goes (cProfile, cumulative), for engine follow-up.
        _, cp = timed_run([PY, "-c", PROFILE_SCRIPT, *argv], env=env, cwd=root)
        prof = bench_dir() / ("noop-profile.txt")
        write_file(prof, cp.stdout + cp.stderr)
        res["profile_file"] = str(prof.relative_to(REPO))
    finally:
        shutil.rmtree(root, ignore_errors=True)
    return res


# ------------------------------------------------------------------------------ 2. store throughput
def write_random(path: Path, size: int) -> None:
    with open(path, "wb") as f:
        left = size
        while left:
            n = min(64 * MiB, left)
            f.write(os.urandom(n))
            left -= n
        f.flush()
        os.fsync(f.fileno())


def bench_store(size: int, repeats: int) -> dict:
    import xxhash

    from store import Store
    from store.objects import hash_file

    root = Path(tempfile.mkdtemp(prefix="spinup-bench-store-"))
    res: dict = {"file_bytes": size, "repeats": repeats, "tmp_dir": str(root)}
    try:
        big = root / "big.bin"
        t0 = time.perf_counter()
        write_random(big, size)
        res["generate_s"] = round(time.perf_counter() - t0, 2)
        tree = root / "tree"
        tree.mkdir()
        os.link(big, tree / "big.bin")  # the same inode: no second GiB on disk
        small = root / "small"
        small.mkdir()
        for i in range(100):
            for d in (tree, small):
                (d / f"small{i:03d}.bin").write_bytes(os.urandom(4096))

        buf_n = min(256 * MiB, size)
        with open(big, "rb") as f:
            buf = f.read(buf_n)
        hash_file(big)  # warm the page cache

        t = {k: [] for k in "abcde"}
        t["b0"] = []
        t["c2"] = []
        t["d_small"] = []
        digest = None
        for r in range(repeats):
            for _ in range(3):
                t0 = time.perf_counter()
                xxhash.xxh3_128_hexdigest(buf)
                t["a"].append(time.perf_counter() - t0)

            t0 = time.perf_counter()
            d_b, _ = hash_file(big)
            t["b"].append(time.perf_counter() - t0)

            t0 = time.perf_counter()
            with open(big, "rb", buffering=0) as f:
                rbuf = bytearray(8 * MiB)
                while f.readinto(rbuf):
                    pass
            t["b0"].append(time.perf_counter() - t0)

            s = Store(root / f"store-c{r}").init()
            t0 = time.perf_counter()
            d_c, n = s.objects.put_file(big)
            t["c"].append(time.perf_counter() - t0)
            assert d_c == d_b and n == size and s.objects.is_intact(d_c, size)
            # Again, with the object already stored (what a worker does for every source input it stages).
            t0 = time.perf_counter()
            s.objects.put_file(big)
            t["c2"].append(time.perf_counter() - t0)
            shutil.rmtree(s.root)

            s = Store(root / f"store-d{r}").init()
            t0 = time.perf_counter()
            _, entries = s.objects.put_tree(tree)
            t["d"].append(time.perf_counter() - t0)
            assert len(entries) == 101 and entries["big.bin"]["digest"] == d_b
            shutil.rmtree(s.root)

            s = Store(root / f"store-ds{r}").init()
            t0 = time.perf_counter()
            s.objects.put_tree(small)
            t["d_small"].append(time.perf_counter() - t0)
            shutil.rmtree(s.root)

            dst = root / f"copy{r}.bin"
            t0 = time.perf_counter()
            shutil.copyfile(big, dst)
            fd = os.open(dst, os.O_RDONLY)
            os.fsync(fd)
            os.close(fd)
            t["e"].append(time.perf_counter() - t0)
            dst.unlink()
            digest = d_b
        del buf

        tree_bytes = size + 100 * 4096
        nbytes = {"a": buf_n, "b0": size, "b": size, "c": size, "c2": size, "d": tree_bytes, "e": size}
        rate = {k: nbytes[k] / med(t[k]) / 1e9 for k in nbytes}
        labels = {"a": f"xxh3_128 in-memory ({buf_n // MiB} MiB bytes)",
                  "b0": "read-only 8 MiB readinto loop (floor for b)",
                  "b": "hash_file (warm page cache)",
                  "c": "ObjectStore.put_file (copy+hash+fsync+rename)",
                  "c2": "put_file again, object already in store",
                  "d": "ObjectStore.put_tree (file + 100 x 4 KiB)",
                  "e": "shutil.copyfile + fsync (floor for c)"}
        res["digest"] = digest
        res["rows"] = {k: {"label": labels[k], "bytes": nbytes[k], "median_s": round(med(t[k]), 4),
                           "min_s": round(min(t[k]), 4), "GBps": round(rate[k], 3),
                           "vs_a": round(rate[k] / rate["a"], 3), "vs_e": round(rate[k] / rate["e"], 3)}
                       for k in nbytes}
        per_file_ms = med(t["d_small"]) / 100 * 1000
        res["small_files"] = {"put_tree_100x4KiB_median_s": round(med(t["d_small"]), 4), "ms_per_file": round(per_file_ms, 2)}
        # What a serial copy-then-hash design predicts for put_file: 1 / (1/b + 1/e).
        res["serial_model_GBps"] = round(1 / (1 / rate["b"] + 1 / rate["e"]), 3)
    finally:
        shutil.rmtree(root, ignore_errors=True)
    res["cleaned_up"] = not root.exists()
    return res


# ------------------------------------------------------------------------------------------- main
def bench_contour(repeats: int) -> dict:
    """Time the shipped contour model on one 512² drawing (char1, prepared), after one warm-up."""
    sys.path.insert(0, str(REPO))
    import torch

    from tasks.common.raster import read_mask, read_rgba
    from tasks.image.contour_mask import load_model, predict
    from tasks.image.prepare import prepare_arrays
    from workflows.drawing_spinup import SHIPPED_WEIGHTS

    rgb, _ = read_rgba(EXAMPLES / "characters" / "char1" / "texture.png", "drawing")
    mask = read_mask(EXAMPLES / "characters" / "char1" / "mask.png", "mask")
    prep = prepare_arrays(rgb, mask, None, 512, 0.05)
    t0 = time.perf_counter()
    model = load_model(SHIPPED_WEIGHTS)
    load_s = time.perf_counter() - t0
    predict(model, prep.drawing, prep.mask)
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        predict(model, prep.drawing, prep.mask)
        times.append(time.perf_counter() - t)
    return {"median_s": round(med(times), 4), "min_s": round(min(times), 4), "load_s": round(load_s, 3),
            "threads": torch.get_num_threads(), "repeats": repeats, "goal_s": 0.5,
            "load_average": round(os.getloadavg()[0], 2)}


def bench_dir() -> Path:
    d = REPO / "bench" / "results"
    d.mkdir(parents=True, exist_ok=True)
    return d


def table(res: dict) -> str:
    out = []
    n = res.get("noop")
    if n:
        nb = res["noop_bench"]
        out.append(f"1. no-op make: {nb['characters']} characters x {nb['motions']} motions x 1 camera, "
                   f"workflow = {nb['workflow']}")
        rw = nb["real_workflow"]
        if rw["populate_rc"]:
            out.append(f"   real workflow (workflows.drawing_spinup) populate FAILED rc={rw['populate_rc']} "
                       f"in {rw['populate_s']:.2f}s: {rw['error']}")
        p = nb["populate"]
        out.append(f"   populate (make -j 2): {p['s']:.2f}s, {p['nodes']} nodes {p['counts']}")
        out.append(f"   {nb['dedupe_note']}")
        out.append(f"   {'measure':<52}{'min s':>9}{'median s':>10}")
        out.append(f"   {'-' * 71}")
        out.append(f"   {'spinup make --quiet-cached (no-op, subprocess, x' + str(n['runs']) + ')':<52}"
                   f"{n['min_s']:>9.3f}{n['median_s']:>10.3f}   goal <= {n['goal_s']}s: "
                   f"{'MET' if n['meets_goal'] else 'MISSED'}; all cached: {n['all_cached']}")
        pc = nb["python_c_pass"]
        out.append(f"   {'python -c pass (same interpreter, x' + str(pc['runs']) + ')':<52}{pc['min_s']:>9.3f}{pc['median_s']:>10.3f}")
        out.append(f"   {'first no-op after populate (stat cache warm-up)':<52}{'':>9}{nb['first_noop_s']:>10.3f}")
        ph = nb["phases"]
        out.append(f"   {'in-process: import spinup.cli':<52}{'':>9}{ph['import_spinup_cli_median_s']:>10.3f}")
        out.append(f"   {'in-process: main([make ...])':<52}{'':>9}{ph['main_median_s']:>10.3f}"
                   f"   (engine's own 'wall time': {n['engine_reported_wall_median_s']:.3f}s; {ph['modules_loaded']} modules)")
        it = nb["importtime"]
        out.append(f"   importtime (whole no-op, median of 3), top-level total {it['total_top_level_ms']} ms:")
        out.append("     top-level imports (cumulative): " + ", ".join(f"{m} {ms} ms" for m, ms in it["top5_top_level"]))
        out.append("     by package (summed self time): " + ", ".join(f"{m} {ms} ms" for m, ms in it["top5_packages_self_sum"]))
        out.append(f"   heavy modules after no-op make: {nb['heavy_modules_after_noop']} (goal: [])")
        out.append(f"   heavy modules after importing workflows.drawing_spinup + its existing tasks: "
                   f"{nb['heavy_modules_real_workflow_import']}")
    s = res.get("store")
    if s:
        out.append("")
        out.append(f"2. store throughput: {s['file_bytes'] / GiB:g} GiB random file, {s['repeats']} interleaved repeats, medians")
        out.append(f"   {'measure':<51}{'median s':>9}{'GB/s':>8}{'vs (a)':>8}{'vs (e)':>8}")
        out.append(f"   {'-' * 83}")
        for k, r in s["rows"].items():
            out.append(f"   {'(' + k + ')':<4} {r['label']:<46}{r['median_s']:>9.3f}{r['GBps']:>8.2f}{r['vs_a']:>8.2f}{r['vs_e']:>8.2f}")
        out.append(f"   put_tree of the 100 small files alone: {s['small_files']['put_tree_100x4KiB_median_s']:.3f}s "
                   f"({s['small_files']['ms_per_file']} ms/file); serial copy-then-hash model for (c): "
                   f"{s['serial_model_GBps']} GB/s; temp files removed: {s['cleaned_up']}")
    c = res.get("contour")
    if c:
        out.append("")
        out.append(f"3. contour inference (shipped FFC-ResNet, 512² char1, {c['threads']} threads, x{c['repeats']} after warm-up)")
        out.append(f"   median {c['median_s']:.3f}s, min {c['min_s']:.3f}s (goal <= {c['goal_s']}s); model load {c['load_s']:.3f}s; "
                   f"load average at start {c['load_average']}")
    return "\n".join(out)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.bench.run", description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="smoke version: 24 characters, 128 MiB artifact")
    ap.add_argument("--json", type=Path, default=None, help="where to write results (default bench/results/bench[-quick].json)")
    ap.add_argument("--only", choices=["noop", "store", "contour"], default=None, help="run one benchmark")
    args = ap.parse_args(argv)

    n_chars, noop_reps = (24, 7) if args.quick else (120, 11)
    size, store_reps = (128 * MiB, 3) if args.quick else (1 * GiB, 5)
    res: dict = {"meta": {"time": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "quick": args.quick, "python": PY,
                          "python_version": platform.python_version(), "cpus": os.cpu_count(),
                          "host": platform.node(), "machine": platform.machine()}}
    t0 = time.perf_counter()
    if args.only in (None, "noop"):
        print(f"[bench] no-op make over {n_chars} characters x 5 motions ...", flush=True)
        nb = bench_noop(n_chars, noop_reps)
        res["noop_bench"] = nb
        res["noop"] = nb["noop"]
    if args.only in (None, "store"):
        print(f"[bench] store throughput on {size / GiB:g} GiB ...", flush=True)
        res["store"] = bench_store(size, store_reps)
    if args.only in (None, "contour"):
        print("[bench] contour inference ...", flush=True)
        res["contour"] = bench_contour(5 if args.quick else 9)
    res["meta"]["bench_wall_s"] = round(time.perf_counter() - t0, 1)

    dest = args.json or bench_dir() / ("bench-quick.json" if args.quick else "bench.json")
    dest.parent.mkdir(parents=True, exist_ok=True)
    write_file(dest, json.dumps(res, indent=1))
    print()
    print(table(res))
    print(f"\nbench wall {res['meta']['bench_wall_s']}s; results: {dest}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
