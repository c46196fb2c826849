"""Edit every module under tasks/ and workflows/ cosmetically and show that the regression job re-runs nothing.

    .venv/bin/python -m tests.regress.cosmetic [--store DIR]
    .venv/bin/python -m tests.regress.cosmetic --helper tasks/common/raster.py:tint   # what one body edit re-runs

In a scratch copy of the tree, each module gets a comment line, a reworded module docstring, extra
blank lines and a function docstring reworded; then the harness builds the regression job from
the copy into the given store (default: the test store, which should be warm for this code).
Code fingerprints (spinup/fingerprint.py) see none of it, so every task must come from the cache.
Exit 1 when any task ran. With `--helper PATH:FUNCTION` the copy instead gets one statement added to
that function's body (a real code change), and the job's nodes whose code version changes are counted.
"""

from __future__ import annotations

import argparse
import ast
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def edit(src: str) -> str:
    """Return `src` with a comment, a reworded module docstring, blank lines and a reworded function docstring."""
    tree = ast.parse(src)
    lines = src.splitlines(keepends=True)
    doc = ast.get_docstring(tree, clean=False)
    body = tree.body
    if doc is not None and body and isinstance(body[0], ast.Expr):
        end = body[0].end_lineno
        lines.insert(end, '"""Cosmetic edit: this string stands where the module docstring was."""\n')
        del lines[body[0].lineno - 1:end]
    fn = next((n for n in ast.walk(ast.parse("".join(lines))) if isinstance(n, ast.FunctionDef)
               and ast.get_docstring(n) is not None), None)
    if fn is not None:
        lines = "".join(lines).splitlines(keepends=True)
        d = fn.body[0]
        indent = " " * d.col_offset
        lines[d.lineno - 1:d.end_lineno] = [f'{indent}"""Reworded: {fn.name} does what it did."""\n']
    return "# cosmetic edit: a comment line\n\n" + "".join(lines).replace("\n\n\n", "\n\n\n\n", 1)


def edit_body(src: str, name: str) -> str:
    """Return `src` with a no-op statement added at the top of top-level function `name`'s body."""
    fn = next(n for n in ast.parse(src).body if isinstance(n, ast.FunctionDef) and n.name == name)
    first = fn.body[1] if ast.get_docstring(fn) is not None and len(fn.body) > 1 else fn.body[0]
    lines = src.splitlines(keepends=True)
    lines.insert(first.lineno - 1, " " * first.col_offset + "_edited = None\n")
    return "".join(lines)


def code_versions(tree: Path) -> dict[str, str]:
    """Return {node id: its task's code version} of the regression job, as the code in `tree` has them."""
    code = ("import json; from spinup import runs; from spinup.task import code_version, get_task; "
            "ld = runs.load('workflows/regress.toml'); "
            "print(json.dumps({n.id: code_version(get_task(n.task)) for n in ld.nodes}))")
    p = subprocess.run([sys.executable, "-c", code], cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)},
                       capture_output=True, text=True, check=True)
    return json.loads(p.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m tests.regress.cosmetic", description=__doc__.split("\n")[0])
    ap.add_argument("--store", type=Path, default=None, help="the store to build into (default: the test store)")
    ap.add_argument("--helper", default=None, metavar="PATH:FUNCTION", help="edit this function's body instead")
    args = ap.parse_args(argv)
    from tests.regress.harness import default_store, scratch_tree

    store = (args.store or default_store()).absolute()
    with tempfile.TemporaryDirectory(prefix="spinup-cosmetic-") as tmp:
        tree = scratch_tree(Path(tmp) / "tree")
        if args.helper:
            path, _, name = args.helper.partition(":")
            (tree / path).write_text(edit_body((tree / path).read_text(), name))
            old, new = code_versions(ROOT), code_versions(tree)
            nodes = [n for n in new if new[n] != old.get(n)]
            tasks = sorted({n.split(":")[1] for n in nodes})
            print(f"{args.helper} edited: {len(nodes)} of the regression job's {len(new)} nodes re-key "
                  f"({len(tasks)} tasks: {', '.join(tasks) or 'none'}); their dependents re-run only where an "
                  "output's bytes change")
            return 0
        edited = 0
        for pkg in ("tasks", "workflows"):
            for f in sorted((tree / pkg).rglob("*.py")):
                new = edit(f.read_text())
                ast.parse(new)  # still Python
                f.write_text(new)
                edited += 1
        report = Path(tmp) / "report.json"
        cmd = [sys.executable, "-m", "tests.regress.harness", "--store", str(store), "--report", str(report),
               "--baseline", str(ROOT / "tests" / "regress" / "baseline.json")]
        p = subprocess.run(cmd, cwd=tree, env={**os.environ, "PYTHONPATH": str(tree)}, capture_output=True, text=True)
        doc = json.loads(report.read_text())
    ran = doc["ran_nodes"]
    print(f"edited {edited} modules under tasks/ and workflows/; regression job: {len(ran)} of "
          f"{sum(doc['counts'].values())} tasks ran{': ' + ', '.join(ran) if ran else ''}")
    print(next((ln for ln in p.stdout.splitlines() if ln.startswith("regress:")), p.stdout[-400:]))
    return 1 if ran or p.returncode else 0


if __name__ == "__main__":
    sys.exit(main())
