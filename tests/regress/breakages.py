"""Break the pipeline on purpose, five ways, and show that the regression checks catch each one.

    .venv/bin/python -m tests.regress.breakages [NAME ...] [--store DIR]

Each breakage is something a user would see; each runs the harness against tests/regress/baseline.json
(with its measured tolerances and floors) into the given store, writes its report to
`out/regress/breakages/<name>/report.json`, and must fail on the checks named below:

  contour_noise   noise of 0.5 x each tensor's std in the contour detector's weights (char1)
  swapped_forearm a user mapping that swaps LeftForeArm and RightForeArm on the dab motion (char1/dab)
  colour_shift    +40 red, -40 blue on the mesh's vertex colours (a scratch copy of the tree; char1)
  texture_tenth   U_texture trained for a tenth of its steps (every drawing; at rest U_outline makes up
                  for it on three drawings, so garlic's texture score is the check that sees it)
  outline_tenth   U_outline trained for a tenth of its steps (every drawing)
  untrained_nets  both style nets trained for one step: the absolute floors catch it (every drawing)

Exit 1 when any breakage is not caught by its named checks (`untrained_nets`: by their floors).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
OUT = ROOT / "out" / "regress" / "breakages"

# breakage -> the checks that must fail (metric ids of the baseline)
CAUGHT_BY = {
    "contour_noise": ["contour_mask/char1/band_ink", "contour_mask/char1/contour_fraction"],
    "swapped_forearm": ["retarget/char1/dab/side_mismatches"],
    "colour_shift": ["colorize/char1/unstylized_psnr"],
    "texture_tenth": ["train_texture/garlic/texture_psnr"],
    "outline_tenth": ["stylize/char1/rest_psnr", "stylize/char1/rest_ssim", "stylize/garlic/rest_ssim"],
    "untrained_nets": [f"stylize/{c}/rest_psnr" for c in ("char1", "char2", "char3", "garlic")],
}
COLOUR_SHIFT = "    colors = np.clip(colors + np.array([40.0, 0.0, -40.0]), 0.0, 255.0)  # breakage: colour shift\n"


def _noisy_weights(dest: Path) -> Path:
    """Write the shipped contour weights plus seeded noise of 0.5 x each float tensor's std to `dest`."""
    import torch

    doc = torch.load(ROOT / "tasks" / "weights" / "contour_ffc.pt", map_location="cpu", weights_only=True)
    gen = torch.Generator().manual_seed(0)
    for k, v in doc["state_dict"].items():
        if v.is_floating_point() and v.numel() > 1:
            doc["state_dict"][k] = v + 0.5 * v.float().std() * torch.randn(v.shape, generator=gen).to(v.dtype)
    torch.save(doc, dest)
    return dest


def _job_with_swap(scratch: Path) -> Path:
    """A copy of workflows/regress.toml whose dab motion carries a forearm-swapping mapping file."""
    (scratch / "swap.toml").write_text('LeftForeArm = "RightForeArm"\nRightForeArm = "LeftForeArm"\n')
    text = (ROOT / "workflows" / "regress.toml").read_text().replace("../examples/", f"{ROOT}/examples/")
    text = text.replace(f'bvh = "{ROOT}/examples/motions/dab.bvh"',
                        f'bvh = "{ROOT}/examples/motions/dab.bvh"\nmapping = "{scratch}/swap.toml"')
    assert "swap.toml" in text, "the regression job's dab motion was not found"
    (scratch / "regress.toml").write_text(text)
    return scratch / "regress.toml"


def _tree_with_colour_shift(scratch: Path) -> Path:
    """A copy of the tree (code and examples) whose colorize shifts every vertex colour."""
    from tests.regress.harness import scratch_tree

    tree = scratch_tree(scratch / "tree")
    src = tree / "tasks" / "shape" / "colorize.py"
    lines = src.read_text().splitlines(keepends=True)
    at = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith('write_ply(ctx.out / "mesh.ply"'))
    src.write_text("".join(lines[:at] + [COLOUR_SHIFT] + lines[at:]))
    return tree


def run_one(name: str, store: Path, scratch: Path) -> tuple[bool, list[str]]:
    """Run one breakage through the harness; return (caught by every named check, the failure lines)."""
    folder = OUT / name
    folder.mkdir(parents=True, exist_ok=True)
    cwd, args = ROOT, []
    if name == "contour_noise":
        args = [f"--option=contour_weights={_noisy_weights(scratch / 'contour_noisy.pt')}", "char1"]
    elif name == "swapped_forearm":
        args = ["--job", str(_job_with_swap(scratch)), "char1/dab"]
    elif name == "colour_shift":
        cwd, args = _tree_with_colour_shift(scratch), ["--baseline", str(ROOT / "tests/regress/baseline.json"), "char1"]
    elif name == "texture_tenth":
        steps = _steps("train_texture") // 10
        args = ["--param", f"train_texture.steps={steps}"]
    elif name == "outline_tenth":
        args = ["--param", f"train_outline.steps={_steps('train_outline') // 10}"]
    elif name == "untrained_nets":
        args = ["--param", "train_texture.steps=1", "--param", "train_outline.steps=1"]
    report = folder / "report.json"
    cmd = [sys.executable, "-m", "tests.regress.harness", "--store", str(store), "--report", str(report), *args]
    env = {**os.environ, "PYTHONPATH": str(cwd)}
    p = subprocess.run(cmd, cwd=cwd, env=env, capture_output=True, text=True)
    from store.outfiles import write_file

    write_file(folder / "log.txt", p.stdout + p.stderr)
    doc = json.loads(report.read_text())
    verdicts = ("FLOOR",) if name == "untrained_nets" else ("WORSE", "FLOOR", "missing")
    failed = {c["id"] for c in doc["checks"] if c["verdict"] in verdicts}
    lines = [ln for ln in p.stdout.splitlines() if ln.startswith(("REGRESSION", "regress:"))]
    return set(CAUGHT_BY[name]) <= failed, lines


def _steps(task: str) -> int:
    import tomllib

    return int(tomllib.loads((ROOT / "workflows" / "regress.toml").read_text())["params"][task]["steps"])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regress.breakages", description=__doc__.split("\n")[0])
    ap.add_argument("names", nargs="*", metavar="NAME", help=f"which breakages: {', '.join(CAUGHT_BY)} (default: all)")
    ap.add_argument("--store", type=Path, default=None, help="the store to build into (default: the test store)")
    args = ap.parse_args(argv)
    unknown = [n for n in args.names if n not in CAUGHT_BY]
    if unknown:
        ap.error(f"unknown breakage {unknown[0]!r}; expected one of {', '.join(CAUGHT_BY)}")
    from tests.regress.harness import default_store

    store = (args.store or default_store()).absolute()
    ok = True
    with tempfile.TemporaryDirectory(prefix="spinup-break-") as tmp:
        for name in args.names or list(CAUGHT_BY):
            caught, lines = run_one(name, store, Path(tmp))
            ok &= caught
            print(f"== {name}: {'caught' if caught else 'NOT CAUGHT'} (must fail: {', '.join(CAUGHT_BY[name])})")
            print("\n".join(lines), flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
