"""Temporal-stability benchmark (issue 14): flicker of O with and without the surface blend.

    .venv/bin/python -m tests.bench.temporal                       # table over the regression clips
    .venv/bin/python -m tests.bench.temporal --strip docs/img/temporal_strip.jpg

Builds (or finds cached) the regression job (workflows/regress.toml, 256 px, 8 frames per clip) in the
regression store, exports it, and re-runs both trained nets on every clip's frames: O raw (each frame
alone) against O stabilised (tasks.style.temporal with stylize's defaults). Per clip it scores the
change of the same surface point between consecutive frames (matched in 3D through the rest pose),
for all matched pixels and for the interior (farther than 3 px from G_edge in both frames), as a
ratio to the flat render F's own change, and the interior change in 8-bit levels.
Writes bench/results/temporal.json and prints a table; `--strip` draws F | raw O | stabilised O.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from store.outfiles import write_file

REPO = Path(__file__).resolve().parents[2]
JOB = REPO / "workflows" / "regress.toml"


def matched_change(frames: list, seqs: list, side: float, interior_band: int | None, tol: float = 0.5) -> list[float]:
    """Mean |change| per sequence of each surface point seen in consecutive frames (3-D rest-pose match)."""
    from tasks.evaluation.style_scores import surface_matches
    from tasks.style.temporal import lendable

    res: list[list[float]] = [[] for _ in seqs]
    for t in range(1, len(frames)):
        a, b = frames[t - 1], frames[t]
        ok, j = surface_matches(a, b, side, tol)
        if not ok.any():
            continue
        if interior_band is not None:
            inside_b = lendable(b.mask, b.edge, interior_band)[b.mask]
            inside_a = lendable(a.mask, a.edge, interior_band)[a.mask]
            ok[ok] = inside_b[ok] & inside_a[j[ok]]
        for k, s in enumerate(seqs):
            res[k].append(float(np.abs(s[t][b.mask][ok].astype(float) - s[t - 1][a.mask][j[ok]].astype(float)).mean()))
    return [float(np.mean(r)) for r in res]


def clip_scores(clip: Path, char: Path) -> tuple[dict, list]:
    """Score raw vs stabilised O on one exported clip; returns (scores, [F, raw, stabilised] frame lists on
    white)."""
    from tasks.common.frames import read_frame, read_index, rest_points
    from tasks.style.style_training import load_weights
    from tasks.style.stylize import StylizeParams, stylize_frames
    from tasks.style.temporal import stabilise

    p = StylizeParams()
    idx = read_index(clip / "render")
    side = float(idx.get("drawing_side", idx["size"]))
    frames = [read_frame(clip / "render", i) for i in range(int(idx["count"]))]
    tex = load_weights(char / "train_texture", "texture")
    outl = load_weights(char / "train_outline", "outline")
    raw = stylize_frames(tex, outl, frames, crop=p.alpha_grow)[1]
    memory, stab, t0 = None, [], time.perf_counter()
    for f, o in zip(frames, raw):
        s, memory = stabilise(o, rest_points(f) * side, f.mask, f.edge, memory, p.temporal, p.temporal_tol,
                              p.temporal_band)
        stab.append(s)
    secs = (time.perf_counter() - t0) / len(frames)
    flat = [f.color for f in frames]
    white = [[np.where(f.mask[..., None], x, np.uint8(255)) for f, x in zip(frames, seq)] for seq in (flat, raw, stab)]
    f_all, r_all, s_all = matched_change(frames, [flat, raw, stab], side, None)
    f_in, r_in, s_in = matched_change(frames, [flat, raw, stab], side, 3)
    return ({"all_raw": r_all / f_all, "all_stabilised": s_all / f_all, "interior_raw": r_in / f_in,
             "interior_stabilised": s_in / f_in, "interior_levels_F": f_in, "interior_levels_raw": r_in,
             "interior_levels_stabilised": s_in, "blend_s_per_frame": secs}, white)


def strip(path: Path, picks: list[tuple[str, list, int]]) -> None:
    """Write rows F | raw O | stabilised O for (name, sequences, frame) picks, two frames each."""
    import cv2

    rows = []
    for _, seqs, i in picks:
        rows.append(np.hstack([np.hstack([seq[j] for seq in seqs]) for j in (i, i + 1)]))
    img = np.vstack(rows)
    img = cv2.resize(img, None, fx=1.5, fy=1.5, interpolation=cv2.INTER_AREA)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_file(path, cv2.imencode(".jpg", cv2.cvtColor(img, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--strip", type=Path, help="also write the F | raw O | stabilised O strip here (JPEG)")
    args = ap.parse_args(argv)
    from tests.regress.harness import build, default_store

    store = default_store()
    build(JOB, store, quiet=True)
    rows, picks = {}, []
    with tempfile.TemporaryDirectory(prefix="spinup-temporal-") as tmp:
        subprocess.run([str(REPO / ".venv" / "bin" / "spinup"), "export", str(JOB), tmp, "--store", str(store)],
                       check=True, capture_output=True)
        for render in sorted(Path(tmp).glob("*/*/*/render")):
            clip = render.parent
            name = str(clip.relative_to(tmp))
            rows[name], seqs = clip_scores(clip, clip.parents[1])
            if name.endswith(("jumping_jacks/front", "dab/orbit")) and name.startswith(("char1", "char2")):
                picks.append((name, seqs, 3 if "front" in name else 2))
            r = rows[name]
            print(f"| {name} | {r['all_raw']:.2f} -> {r['all_stabilised']:.2f} | {r['interior_raw']:.2f} -> "
                  f"{r['interior_stabilised']:.2f} | {r['interior_levels_F']:.2f} | {r['interior_levels_raw']:.2f} -> "
                  f"{r['interior_levels_stabilised']:.2f} |", flush=True)
    med = {k: float(np.median([r[k] for r in rows.values()])) for k in next(iter(rows.values()))}
    print("median:", json.dumps({k: round(v, 3) for k, v in med.items()}))
    out = REPO / "bench" / "results" / "temporal.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    write_file(out, json.dumps({"clips": rows, "median": med}, indent=2) + "\n")
    if args.strip:
        strip(args.strip, picks)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
