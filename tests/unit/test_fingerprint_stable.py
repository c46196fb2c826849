"""A task's code version is a pure function of the source files: the same in every process.

Every catalogued task (every workflow's catalog) is fingerprinted in fresh processes that differ in
PYTHONHASHSEED, in how the tree is found (run from its root, as `python -m spinup` is, where the
current directory comes first on sys.path; or as a script elsewhere with the tree on PYTHONPATH, as
the console script finds the editable install), in task order, in what is imported first, and in the
state of the parsed-units cache (cold and written, warm, warm after every mtime changed, stale
entries, none at all). Each process must print the same versions and units.

The tree is a copy, so the venv's editable install (which maps to whichever checkout installed it)
never mixes another checkout's modules in; each process checks it runs the copy.
"""

from __future__ import annotations

import ast
import json
import os
import random
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

PROBE = r'''
import importlib, json, os, random, sys
from pathlib import Path
tree = Path(os.environ["FP_TREE"]).resolve()
for m in filter(None, os.environ.get("FP_PRE", "").split(",")):
    importlib.import_module(m)
import spinup, tasks
from spinup.task import code_units, code_version, get_task, register_catalog
assert all(Path(m.__file__).resolve().is_relative_to(tree) for m in (spinup, tasks)), (spinup.__file__, tasks.__file__)
names = set()
for wf in sorted(p.stem for p in (tree / "workflows").glob("*.py") if p.stem != "__init__"):
    wfo = getattr(importlib.import_module(f"workflows.{wf}"), "WORKFLOW", None)
    catalog = dict(wfo.tasks) if wfo is not None else {}
    register_catalog(catalog)
    names |= set(catalog)
names = sorted(names)
order = os.environ["FP_ORDER"]
if order == "reversed":
    names.reverse()
elif order.startswith("shuffled"):
    random.Random(order).shuffle(names)
junk = [[None] * (i % 7) for i in range(int(os.environ.get("FP_JUNK", "0")))]  # another heap layout
out = {}
for n in names:
    t = get_task(n)
    out[n] = [code_version(t), code_units(t)]
print(json.dumps(out, sort_keys=True))
'''

PRE = "tasks.style.stylize,tasks.style.encode,tasks.common.frames,tasks.motion.retarget,workflows.regress"


def _copy_tree(dest: Path) -> Path:
    for name in ("spinup", "tasks", "workflows"):
        shutil.copytree(ROOT / name, dest / name, ignore=shutil.ignore_patterns("__pycache__", "*.pt"))
    return dest


def _run(tree: Path, *, seed: int, order: str, via: str, cache: str, pre: str = "", junk: int = 0,
         ) -> subprocess.Popen:
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PYTHON", "SPINUP"))}
    env.update(PYTHONHASHSEED=str(seed), FP_TREE=str(tree), FP_ORDER=order, FP_PRE=pre, FP_JUNK=str(junk))
    if cache == "read-only":
        env["PYTHONDONTWRITEBYTECODE"] = "1"
    elif cache == "none":  # no entries where this process looks, and none written
        env.update(PYTHONDONTWRITEBYTECODE="1", PYTHONPYCACHEPREFIX=str(tree.parent / "no-pycache"))
    if via == "root":  # `python -c` in the tree's root: "" (the current directory) first on sys.path
        args, cwd = [sys.executable, "-c", PROBE], tree
    else:  # a script elsewhere, the tree found on PYTHONPATH
        script = tree.parent / "probe.py"
        script.write_text(PROBE)
        args, cwd = [sys.executable, str(script)], tree.parent
        env["PYTHONPATH"] = str(tree)
    return subprocess.Popen(args, cwd=cwd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _versions(p: subprocess.Popen) -> dict[str, list]:
    out, err = p.communicate(timeout=120)
    assert p.returncode == 0, err[-3000:]
    return json.loads(out.strip().splitlines()[-1])


def _diff(a: dict[str, list], b: dict[str, list]) -> list[str]:
    return [f"{n}: {a.get(n, [None])[0]} != {b.get(n, [None])[0]}" for n in sorted(set(a) | set(b)) if a.get(n) != b.get(n)]


def test_every_task_has_one_code_version_whatever_the_process(tmp_path):
    tree = _copy_tree(tmp_path / "tree")
    runs: dict[str, dict[str, list]] = {}
    # cold: parses everything and writes the units cache (beside the bytecode, in the copy)
    runs["seed 0, from the root, forward, cold cache"] = _versions(
        _run(tree, seed=0, order="forward", via="root", cache="write"))
    units = sorted(tree.rglob("*.spinup-units.json"))
    assert units, "the cold run wrote no parsed units"
    first = {
        "seed 1, on PYTHONPATH, reversed, warm cache": _run(tree, seed=1, order="reversed", via="path", cache="write"),
        "seed 2, from the root, shuffled, stages imported first, warm cache": _run(
            tree, seed=2, order="shuffled-a", via="root", cache="read-only", pre=PRE),
        "seed 3, on PYTHONPATH, shuffled, no cache, another heap": _run(
            tree, seed=3, order="shuffled-b", via="path", cache="none", junk=20000, pre="tasks.motion.tree_retarget"),
    }
    runs.update({k: _versions(p) for k, p in first.items()})
    # stale: every source file gets a new mtime, and half the entries hold another module's units
    for f in tree.rglob("*.py"):
        os.utime(f)
    rng = random.Random(0)
    shuffled = units[:]
    rng.shuffle(shuffled)
    texts = {f: f.read_bytes() for f in shuffled}
    for a, b in zip(shuffled[::2], shuffled[1::2]):
        a.write_bytes(texts[b])
    runs["seed 4, on PYTHONPATH, shuffled, stale cache"] = _versions(
        _run(tree, seed=4, order="shuffled-c", via="path", cache="write", pre="workflows.regress"))
    (base_name, base), *rest = runs.items()
    assert len(base) > 40 and all(v.startswith(("ast:", "v:")) for v, _ in base.values())
    for name, got in rest:
        assert not _diff(base, got), f"{name} vs {base_name}:\n" + "\n".join(_diff(base, got)[:20])


def test_names_in_string_annotations_do_not_depend_on_where_the_allocator_puts_nodes(monkeypatch):
    """Each string annotation is parsed into a little tree of its own, freed after it is scanned, and
    the next one's nodes may take the freed addresses (ids). Here the second annotation's name is the
    very node the first annotation's chain held, as a reused address would make it: a scan that still
    held the first tree's ids would drop `Config` (or count a bare `np`), by memory layout alone."""
    from spinup import code_parse

    real, held = ast.parse, {}

    def parse(source, *args, mode="exec", **kw):
        tree = real(source, *args, mode=mode, **kw)
        if mode == "eval" and isinstance(tree.body, ast.Attribute):
            held["node"] = tree.body.value  # `np` of "np.ndarray"
        elif mode == "eval" and isinstance(tree.body, ast.Name) and "node" in held:
            node = held.pop("node")
            node.id, tree.body = tree.body.id, node
        return tree

    with monkeypatch.context() as m:  # ast.parse is everyone's: put it back before pytest needs it
        m.setattr(ast, "parse", parse)
        mc = code_parse.parse_module("pkg.annotated", Path("annotated.py"),
                                     "def f(a: 'np.ndarray', b: 'Config'):\n    return a\n")
    assert set(mc.defs["f"].refs) == {"np.ndarray", "Config", "a"}
