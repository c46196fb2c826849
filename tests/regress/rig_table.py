"""Measure part-aware skinning against plain bone heat (issue 28): the table in docs/rig-retarget-render.md.

    PYTHONPATH=. .venv/bin/python -m tests.regress.rig_table [--store DIR] [--json FILE] [--strip PNG]

Builds, at the regression job's settings (workflows/regress.toml: 256-pixel prepare and shape),
prepare -> colorize of char1-char4, garlic and the synthetic bulb, blob and thick figures
(tasks/synth/stick_bodies.py, written to a temporary folder) into the test store; then, in this
process, rigs each mesh twice with Blender's bone heat, `parts = false` (before) and the default
(after), retargets dab and jumping_jacks at the job's 8 frames/s for 1 s (tasks.motion.retarget_solve)
and scores both rigs (tasks.evaluation.rig_metrics): core limb weight, own-chain share, the largest
edge stretch and its 99.9th percentile, flipped faces (most in any frame) and the head's roll
relative to the neck in the first frame. `--strip` renders the before/after strip of
garlic × jumping_jacks and char1 × dab (over the whole motions).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
JOB = ROOT / "workflows" / "regress.toml"
REAL = ("char1", "char2", "char3", "char4", "garlic")
SYNTH = ("bulb", "blob", "thick")
MOTIONS = ("dab", "jumping_jacks")
STRIP = (("garlic", "jumping_jacks"), ("char1", "dab"))


def job_text(tmp: Path) -> str:
    """The regression job's settings with every measured character and the two motions, as TOML."""
    from tasks.synth.stick_bodies import write_body

    doc = tomllib.loads(JOB.read_text())
    lines = [f'workflow = "{doc["workflow"]}"', f'preset = "{doc["preset"]}"']
    for task in ("prepare", "coarse_shape"):
        lines += [f"[params.{task}]", *(f"{k} = {json.dumps(v)}" for k, v in doc["params"][task].items())]
    ex = ROOT / "examples"
    for c in REAL[:4]:
        d = ex / "characters" / c
        lines += ["[[characters]]", f'name = "{c}"', f'drawing = "{d / "texture.png"}"', f'mask = "{d / "mask.png"}"',
                  f'joints = "{d / "char_cfg.yaml"}"']
    lines += ["[[characters]]", 'name = "garlic"', f'drawing = "{ex / "drawings" / "garlic.png"}"']
    for kind in SYNTH:
        d = write_body(tmp / kind, kind)
        lines += ["[[characters]]", f'name = "{kind}"', f'drawing = "{d / "texture.png"}"',
                  f'mask = "{d / "mask.png"}"', f'joints = "{d / "char_cfg.yaml"}"']
    for m in MOTIONS:
        lines += ["[[motions]]", f'name = "{m}"', f'bvh = "{ex / "motions" / (m + ".bvh")}"']
    return "\n".join(lines) + "\n"


def build_meshes(job: Path, store_root: Path, dest: Path) -> list[str]:
    """Make prepare -> colorize of every character; copy prepare/ and colorize/ to dest/<char>/; return the names."""
    from spinup import runs
    from spinup.console import Console
    from spinup.executors import LocalExecutor
    from store import Store

    loaded = runs.load(job, [], until="colorize")
    store = Store(store_root)
    executor = LocalExecutor(2)
    try:
        done = runs.make(loaded, store, executor, Console(stream=sys.stderr, quiet_cached=True), keep_going=True)
    finally:
        executor.close()
    names = []
    for nid, o in done.items():
        target, _, task = nid.rpartition(":")
        if task not in ("prepare", "colorize") or "/" in target or o.outputs is None:
            continue
        for rel, m in o.outputs["entries"].items():
            p = dest / target / task / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_bytes(store.objects.read_bytes(m["digest"]))
        names.append(target)
    return [n for n in (*REAL, *SYNTH) if n in names]


def clip(rig: dict, stem: str, end_s: float | None = 1.0):
    """World rotations (F, B, 4) and hips (F, 3) of `stem` retargeted at the regression job's 8 frames/s, 1 s
    (end_s None: the whole motion)."""
    from tasks.motion.bvh import parse_bvh
    from tasks.motion.read_motion import motion_arrays
    from tasks.motion.retarget_solve import retarget

    bvh = parse_bvh((ROOT / "examples" / "motions" / f"{stem}.bvh").read_bytes())
    r = retarget(motion_arrays(bvh, 0, bvh.num_frames), rig, fps=8.0, end_s=end_s)
    order = [list(r.bones).index(b["name"]) for b in rig["bones"]]
    return r.rotations[:, order], r.hips


def posed(verts, rig: dict, weights, world, hips):
    """(F, V, 3) posed vertices and (F, V, 3, 3) blended rotations by tasks.motion.skinning."""
    import numpy as np

    from tasks.motion.skinning import Skin, bone_transforms

    sk = Skin(verts, weights["index"], weights["weight"])
    out, rots = [], []
    for f in range(world.shape[0]):
        tr = bone_transforms(rig["bones"], world[f], hips[f])
        out.append(sk.pose(tr))
        rots.append(np.einsum("vk,vkij->vij", sk.weight, tr[sk.index][:, :, :, :3]))
    return np.stack(out), np.stack(rots)


def measure(art: Path, name: str, parts: bool) -> dict:
    """Rig art/<name> (bone heat, part-aware or not) and score the rig and both clips."""
    import numpy as np

    from spinup.task import TaskContext
    from tasks.common.mesh_io import read_ply
    from tasks.common.raster import read_prepared
    from tasks.evaluation.rig_metrics import head_roll_deg, pose_scores, rig_scores
    from tasks.motion.rig import RigParams, rig

    out = art / name / ("rig-parts" if parts else "rig-plain")
    out.mkdir(parents=True, exist_ok=True)
    fn = getattr(rig, "fn", rig)
    fn(TaskContext(out=out), RigParams(parts=parts), art / name / "prepare", art / name / "colorize")
    verts, faces, _ = read_ply(art / name / "colorize" / "mesh.ply", "mesh.ply")
    _, mask = read_prepared(art / name / "prepare")
    doc = json.loads((out / "rig.json").read_text())
    with np.load(out / "weights.npz") as z:
        w = {k: z[k] for k in z.files}
    row = {k: v for k, v in rig_scores(verts, doc["bones"], w["index"], w["weight"], mask > 0).items()}
    e = np.unique(np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), 1), axis=0)
    rest_len = np.linalg.norm(verts[e[:, 0]] - verts[e[:, 1]], axis=1)
    for m in MOTIONS:
        world, hips = clip(doc, m)
        p, rots = posed(verts, doc, w, world, hips)
        s = pose_scores(verts, p, faces, rots)
        ln = np.linalg.norm(p[:, e[:, 0]] - p[:, e[:, 1]], axis=2) / np.maximum(rest_len, 1e-9)
        s["stretch_p999"] = float(np.quantile(ln.max(0)[rest_len > 1e-6], 0.999))
        s["head_roll_first_deg"] = float(abs(head_roll_deg(world[:1], [b["name"] for b in doc["bones"]])[0]))
        row[m] = s
    return row


def table(rows: dict) -> str:
    """Markdown table: before -> after per character."""
    head = ("| character | core limb weight | own-chain share | max edge stretch dab / jj | stretch p99.9 dab / jj "
            "| flipped faces dab / jj | head roll, first frame dab / jj |\n|---|---|---|---|---|---|---|")
    out = [head]
    for name, r in rows.items():
        a, b = r["plain"], r["parts"]

        def pair(f, key, m=None, a=a, b=b):
            va = a[m][key] if m else a[key]
            vb = b[m][key] if m else b[key]
            return f"{f(va)} → **{f(vb)}**"

        out.append(f"| {name} | {pair(lambda v: f'{v:.3f}', 'core_limb_weight')} | "
                   f"{pair(lambda v: f'{v:.3f}', 'own_chain_share')} | "
                   + " | ".join(" / ".join(pair(f, key, m) for m in MOTIONS) for f, key in (
                       (lambda v: f"{v:.1f}", "max_edge_stretch"), (lambda v: f"{v:.2f}", "stretch_p999"),
                       (lambda v: f"{v:d}", "flipped_faces"), (lambda v: f"{v:.1f}°", "head_roll_first_deg")))
                   + " |")
    return "\n".join(out)


def strip(art: Path, path: Path, frames: int = 4) -> Path:
    """Before/after strip: per (character, motion) of STRIP a row of plain bone heat and a row part-aware,
    `frames` frames evenly over the whole motion."""
    import cv2
    import numpy as np

    from tasks.common.mesh_io import read_ply
    from tasks.common.mesh_raster import shade

    rows = []
    for name, m in STRIP:
        verts, faces, colors = read_ply(art / name / "colorize" / "mesh.ply", "mesh.ply")
        side = 256
        pad = side // 4
        for variant in ("rig-plain", "rig-parts"):
            doc = json.loads((art / name / variant / "rig.json").read_text())
            with np.load(art / name / variant / "weights.npz") as z:
                w = {k: z[k] for k in z.files}
            world, hips = clip(doc, m, None)
            p, _ = posed(verts, doc, w, world, hips)
            pick = np.linspace(0, len(p) - 1, frames).round().astype(int)
            tiles = []
            for f in pick:
                v = p[f] + [pad, pad, 0]
                img = shade(v, faces, side + 2 * pad, 0.0, colors.astype(float), centre_x=(side + 2 * pad) / 2)
                tiles.append(img)
            row = np.hstack(tiles)
            label = f"{name} x {m}: {'bone heat' if variant == 'rig-plain' else 'part-aware'}"
            cv2.putText(row, label, (6, 18), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
            rows.append(row)
    path.parent.mkdir(parents=True, exist_ok=True)
    cv2.imwrite(str(path), cv2.cvtColor(np.vstack(rows), cv2.COLOR_RGB2BGR))
    return path


def main(argv: list[str] | None = None) -> int:
    from tests.regress.harness import default_store

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=None, help="test store (default: $SPINUP_TEST_STORE or "
                    "~/.cache/spinup/test-store)")
    ap.add_argument("--json", type=Path, default=None, help="also write the measurements as JSON")
    ap.add_argument("--strip", type=Path, default=None, help="write the before/after strip (PNG/JPEG)")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="rig-table-") as tmp:
        tmp = Path(tmp)
        job = tmp / "rig_table.toml"
        job.write_text(job_text(tmp))
        art = tmp / "art"
        names = build_meshes(job, args.store or default_store(), art)
        rows = {n: {"plain": measure(art, n, False), "parts": measure(art, n, True)} for n in names}
        print(table(rows))
        if args.json:
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(rows, indent=2) + "\n")
        if args.strip:
            print("strip:", strip(art, args.strip))
    return 0


if __name__ == "__main__":
    os.environ.setdefault("SPINUP_THREADS", "1")
    sys.exit(main())
