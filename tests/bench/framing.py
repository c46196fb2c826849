"""Framing and limb weights of non-standard shapes (issue 17): is any clip cut at the canvas border,
and does each limb's skin stay on that limb?

    .venv/bin/python -m tests.bench.framing            # ~15 min on 2 cores: 84 clips, twice

Builds, through the real CLI in a store of its own (bench/store-framing), a small-image job (128²
drawings, the whole of every bundled motion at 4 frames/s) of char1-4, garlic, the pig and the
six-armed bug × dab, jumping, jumping_jacks, wave_hello, zombie, cartwheel × front and orbit, up to
`render`, once with `[params.render] framing = "fixed"` (the old canvas) and once with the default
`"fit"`. Counts the clips and frames whose character touches the canvas border, and the framing
each clip got. Then, on the pig's and the bug's rigs, the share of each limb's skin weight that
lies on the limb's own vertices (a vertex belongs to the limb whose bone is nearest at rest).
Writes bench/results/framing.json and docs/img/framing_strip.jpg, and prints the tables.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

from store.outfiles import write_file

REPO = Path(__file__).resolve().parents[2]
SPINUP = str(REPO / ".venv" / "bin" / "spinup")
CHARS = ("char1", "char2", "char3", "char4", "garlic", "pig", "bug")
MOTIONS = ("dab", "jumping", "jumping_jacks", "wave_hello", "zombie", "cartwheel")
SMALL = {"prepare": {"resolution": 128}, "coarse_shape": {"resolution": 128}, "cut": {"max_faces": 20000},
         "colorize": {"turntable_views": 4, "turntable_size": 128}, "retarget": {"fps": 4.0}}


def job_text(framing: str) -> str:
    """The job TOML: every character × motion × {front, orbit}, small images, render `framing`."""
    ex = REPO / "examples"
    params = {**SMALL, "render": {"framing": framing}}
    out = ['preset = "default"']
    for task, fields in params.items():
        out.append(f"[params.{task}]")
        out += [f"{k} = {json.dumps(v)}" for k, v in fields.items()]
    for c in CHARS:
        out.append(f'[[characters]]\nname = "{c}"')
        if c == "garlic":
            out.append(f'drawing = "{ex}/drawings/garlic.png"')
            continue
        d = ex / "characters" / c
        out.append(f'drawing = "{d}/texture.png"\nmask = "{d}/mask.png"\njoints = "{d}/char_cfg.yaml"')
        cfg = {"pig": "four_legs.yaml", "bug": "six_arms.yaml"}.get(c)
        if cfg:
            out.append(f'retarget = "{d}/{cfg}"')
    out += [f'[[motions]]\nname = "{m}"\nbvh = "{ex}/motions/{m}.bvh"' for m in MOTIONS]
    out.append('[[cameras]]\nname = "front"\n[[cameras]]\nname = "orbit"\norbit = true')
    return "\n".join(out) + "\n"


def touches_border(mask) -> bool:
    """Whether an (S, S) bool character mask reaches the canvas border (the character is cut)."""
    return bool(mask[0].any() or mask[-1].any() or mask[:, 0].any() or mask[:, -1].any())


def border_counts(render: Path) -> tuple[int, int, int, str]:
    """(frames touching the border, frames, canvas side, framing) of one render output."""
    import cv2

    doc = json.loads((render / "frames.json").read_text())
    touch = sum(touches_border(cv2.imread(str(render / f"{i:04d}_color.png"), cv2.IMREAD_UNCHANGED)[..., 3] > 0)
                for i in range(doc["count"]))
    return touch, doc["count"], doc["size"], doc["camera"].get("framing", "fixed")


def limb_purity(rig: Path, mesh: Path) -> dict[str, tuple[float, float]]:
    """{limb tip bone: (share of the limb's bones' weight on vertices whose nearest rest bone is the
    limb's, share on vertices nearest another limb's bones)}; the rest lies on the body."""
    import numpy as np

    from tasks.common.mesh_io import read_ply
    from tasks.motion.rig_format import load_rig
    from tasks.motion.tree_retarget import limb_chains

    doc, idx, wt = load_rig(rig)
    verts = read_ply(mesh / "mesh.ply", "mesh.ply")[0]
    names = tuple(b["name"] for b in doc["bones"])
    parents = [names.index(b["parent"]) if b["parent"] else -1 for b in doc["bones"]]
    a = np.array([b["head"] for b in doc["bones"]])
    d = np.array([b["tail"] for b in doc["bones"]]) - a
    t = np.clip(np.einsum("vbk,bk->vb", verts[:, None] - a, d) / np.maximum((d * d).sum(1), 1e-9), 0, 1)
    nearest = np.linalg.norm(verts[:, None] - (a + t[..., None] * d), axis=2).argmin(1)
    chains = limb_chains(names, parents)
    limb_bones = np.concatenate(chains)
    out = {}
    for chain in chains:
        w = np.where(np.isin(idx, chain), wt, 0).sum(1)
        own = np.isin(nearest, chain)
        other = np.isin(nearest, limb_bones) & ~own
        total = max(float(w.sum()), 1e-9)
        out[names[chain[-1]]] = (round(float(w[own].sum()) / total, 4), round(float(w[other].sum()) / total, 4))
    return out


STRIP = (("pig", "zombie", "front"), ("char2", "zombie", "orbit"), ("char1", "cartwheel", "front"),
         ("bug", "cartwheel", "orbit"))


def write_strip(exp: Path, out: Path, per_row: int = 8, tile: int = 160) -> None:
    """Write a JPEG of `per_row` evenly spaced frames (over white, each canvas boxed) of the STRIP clips."""
    import cv2
    import numpy as np

    rows = []
    for c, m, cam in STRIP:
        files = sorted((exp / c / m / cam / "render").glob("*_color.png"))
        tiles = []
        for f in (files[int(i)] for i in np.linspace(0, len(files) - 1, per_row)):
            a = cv2.imread(str(f), cv2.IMREAD_UNCHANGED).astype(np.float64)
            rgb = a[..., :3] * a[..., 3:] / 255 + 255 * (1 - a[..., 3:] / 255)
            t = cv2.resize(rgb.astype(np.uint8), (tile, tile), interpolation=cv2.INTER_AREA)
            cv2.rectangle(t, (0, 0), (tile - 1, tile - 1), (0, 0, 0), 1)
            tiles.append(t)
        rows.append(np.concatenate(tiles, 1))
    write_file(out, cv2.imencode(".jpg", np.concatenate(rows, 0), [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes())


def main() -> int:
    root = REPO / "bench" / "store-framing"
    root.mkdir(parents=True, exist_ok=True)
    result: dict = {"framing": {}}
    for framing in ("fixed", "fit"):
        job = root / f"{framing}.toml"
        job.write_text(job_text(framing))
        subprocess.run([SPINUP, "--store", str(root / "store"), "make", str(job), "-j", "2", "--until", "render",
                        "--quiet-cached"], check=True, stdout=subprocess.DEVNULL)
        exp = root / f"export-{framing}"
        shutil.rmtree(exp, ignore_errors=True)
        subprocess.run([SPINUP, "--store", str(root / "store"), "export", str(job), str(exp)],
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)  # exits 1: stylize/encode not built
        rows = {str(r.parent.relative_to(exp)): border_counts(r) for r in sorted(exp.glob("*/*/*/render"))}
        if len(rows) != len(CHARS) * len(MOTIONS) * 2:
            raise SystemExit(f"framing bench: exported {len(rows)} renders of {framing}.toml, "
                             f"expected {len(CHARS) * len(MOTIONS) * 2}")
        result["framing"][framing] = rows
        cut = [k for k, v in rows.items() if v[0]]
        modes = {m: sum(v[3] == m for v in rows.values()) for m in ("fixed", "fit", "follow")}
        print(f"{framing:5s}: {len(cut)} of {len(rows)} clips cut at the border, "
              f"{sum(v[0] for v in rows.values())} of {sum(v[1] for v in rows.values())} frames; framings {modes}")
    exp = root / "export-fit"
    write_strip(exp, REPO / "docs" / "img" / "framing_strip.jpg")
    result["limbs"] = {c: limb_purity(exp / c / "rig", exp / c / "thin") for c in ("pig", "bug")}
    for c, limbs in result["limbs"].items():
        print(f"{c}: limb weight on its own / another limb's vertices "
              + ", ".join(f"{k} {a:.3f} / {b:.3f}" for k, (a, b) in limbs.items()))
    out = REPO / "bench" / "results" / "framing.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_file(out, json.dumps(result, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
