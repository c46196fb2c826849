"""The import graph of spinup/, store/, tasks/ and workflows/, read with `ast`: no cycles (function-level
imports included), no reach-ins to another module's private names, and imports only down the layers
store <- spinup <- tasks stages <- tasks.training / tasks.evaluation / tasks.figures <- workflows (docs/architecture.md)."""

from __future__ import annotations

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("store", "spinup", "tasks", "workflows")
# Cycles left on purpose, each with why; an entry whose cycle is gone fails test_known_cycles_still_exist.
KNOWN_CYCLES: set[frozenset[str]] = set()


def modules(root: Path, packages=PACKAGES) -> dict[str, Path]:
    """Map each dotted module name under `packages` to its file (a package to its __init__.py)."""
    out = {}
    for pkg in packages:
        for p in sorted((root / pkg).rglob("*.py")):
            if "node_modules" in p.parts:
                continue
            rel = p.relative_to(root).with_suffix("").parts
            out[".".join(rel[:-1] if rel[-1] == "__init__" else rel)] = p
    return out


def _owner(name: str, mods: dict[str, Path]) -> str | None:
    """The longest prefix of dotted `name` that is one of `mods`."""
    while name and name not in mods:
        name = name.rpartition(".")[0]
    return name or None


def imports(mods: dict[str, Path]) -> tuple[dict[str, dict[str, int]], list[str]]:
    """Edges {module: {imported module: line}} at any depth of the code, and `from X import _name` reach-ins."""
    edges: dict[str, dict[str, int]] = {m: {} for m in mods}
    private = []
    for m, path in mods.items():
        tree = ast.parse(path.read_text(encoding="utf-8"), str(path))
        here = m.split(".") if path.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if (t := _owner(a.name, mods)) is not None:
                        edges[m].setdefault(t, node.lineno)
            elif isinstance(node, ast.ImportFrom):
                base = ".".join(here[: len(here) - node.level + 1] + [node.module or ""]) if node.level else node.module
                base = base.rstrip(".")
                for a in node.names:
                    if f"{base}.{a.name}" in mods:  # `from package import submodule`
                        edges[m].setdefault(f"{base}.{a.name}", node.lineno)
                        continue
                    t = _owner(base, mods)
                    if t is None:
                        continue
                    edges[m].setdefault(t, node.lineno)
                    if a.name.startswith("_") and not a.name.startswith("__") and t != m:
                        private.append(f"{m}:{node.lineno}: from {base} import {a.name}")
    for m in edges:
        edges[m].pop(m, None)
    return edges, private


def cycles(edges: dict[str, dict[str, int]]) -> list[frozenset[str]]:
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    out = []
    for start in sorted(edges):
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(edges[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.add(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(frozenset(comp))
    return out


def layer(module: str) -> int:
    """0 store, 1 the engine, 2 stages, 3 training, evaluation and figures, 4 workflows: a module imports only its
    layer or below."""
    if module.split(".")[0] == "store":
        return 0
    if module.split(".")[0] == "spinup":
        return 1
    if module.startswith(("tasks.training", "tasks.evaluation", "tasks.figures")):
        return 3
    return 2 if module.split(".")[0] == "tasks" else 4


def describe(comp: frozenset[str], edges: dict[str, dict[str, int]]) -> str:
    """One line per import inside a cycle: `a -> b (line n)`."""
    return "; ".join(f"{a} -> {b} (line {edges[a][b]})" for a in sorted(comp) for b in sorted(edges[a]) if b in comp)


GRAPH = imports(modules(ROOT))


def test_no_import_cycles():
    edges, _ = GRAPH
    found = [describe(c, edges) for c in cycles(edges) if c not in KNOWN_CYCLES]
    assert not found, "import cycles:\n" + "\n".join(found)


def test_known_cycles_still_exist():
    assert KNOWN_CYCLES <= set(cycles(GRAPH[0])), "a known cycle is gone: drop it from KNOWN_CYCLES"


def test_no_imports_of_another_modules_private_names():
    assert not GRAPH[1], "imports of private names (make them public or move them):\n" + "\n".join(GRAPH[1])


def test_imports_go_down_the_layers():
    edges, _ = GRAPH
    up = [f"{a} -> {b} (line {n})" for a, bs in edges.items() for b, n in bs.items() if layer(b) > layer(a)]
    assert not up, "imports of a higher layer:\n" + "\n".join(up)


def test_the_checks_find_a_planted_cycle_a_private_import_and_a_function_level_import(tmp_path: Path):
    pkg = tmp_path / "tasks"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from tasks.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..c import _hidden\n    return _hidden\n")
    (pkg / "c.py").write_text("import tasks.a\n_hidden = 1\n")
    (pkg / "d.py").write_text("from . import a\nimport workflows\n")
    edges, private = imports(modules(tmp_path, ("tasks",)))
    assert cycles(edges) == [frozenset({"tasks.a", "tasks.sub.b", "tasks.c"})]
    assert [p.split(": ", 1)[1] for p in private] == ["from tasks.c import _hidden"]
    assert edges["tasks.d"] == {"tasks.a": 1}  # `workflows` is not under tmp_path: not a project module here
