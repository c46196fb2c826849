"""The fingerprint's safety net: it reaches nothing the old whole-module closure did not, and misses nothing a task runs.

A missed dependency serves stale results, far worse than an extra re-run, so three checks:
  - for every catalogued task, the modules the fingerprint loads lie inside the old import closure
    (the text of every `tasks` module a task's module imported, transitively), and no task needs a
    whole-module fallback today (a new one is a deliberate, reviewed change of this test);
  - for every catalogued task, each project name a reached definition imports and uses is itself in
    the fingerprint (a second, plain reading of the same code);
  - every fixture task (tests/fixtures/fpkg: the import and call patterns the pipeline uses) is run
    under a profiler, and every definition that ran must be in its fingerprint.
"""

from __future__ import annotations

import ast
import importlib
import inspect
import re
import sys
from pathlib import Path

import pytest

from spinup.code_cache import module_file
from spinup.fingerprint import fingerprint
from spinup.task import TaskContext, get_task, register_catalog, task_fingerprint

ROOT = Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "tests" / "fixtures"
_IMPORT_RE = re.compile(r"^\s*(?:from\s+(\.+\w*|tasks(?:\.\w+)*)\s+import\s+([\w, ()]+)|import\s+(tasks\.\w+))", re.M)


def old_closure(modname: str) -> set[str]:
    """The modules the old code version hashed: `modname` and every `tasks` module it imports, transitively."""
    seen, todo = set(), [modname]
    while todo:
        m = todo.pop()
        if m in seen or (m != modname and not m.startswith("tasks")):
            continue
        path = module_file(m)
        if path is None:
            continue
        seen.add(m)
        for rel, names, plain in _IMPORT_RE.findall(path.read_text(encoding="utf-8")):
            if plain:
                todo.append(plain)
                continue
            dots = len(rel) - len(rel.lstrip("."))
            root = (f"{m.rsplit('.', dots)[0]}.{rel.lstrip('.')}".rstrip(".") if dots else rel)
            todo += [root] + [f"{root}.{n}" for n in re.split(r"[,\s()]+", names) if n and n != "as"]
    return seen


def catalogued() -> list[str]:
    """Every task any workflow hands the engine (they all share tasks.STAGES today)."""
    names: dict[str, str] = {}
    for f in sorted((ROOT / "workflows").glob("*.py")):
        wf = getattr(importlib.import_module(f"workflows.{f.stem}"), "WORKFLOW", None)
        names |= dict(wf.tasks) if wf is not None else {}
    register_catalog(names)
    return sorted(names)


def test_every_catalogued_task_stays_inside_its_old_closure():
    for name in catalogued():
        tdef = get_task(name)
        fp = task_fingerprint(tdef)
        assert fp.modules <= old_closure(tdef.module), (name, fp.modules - old_closure(tdef.module))
        assert fp.fallbacks == (), (name, fp.fallbacks)
        assert f"{tdef.module.replace('.', '/')}.py:{tdef.fn.__name__}" in fp.units, name


def _from_imports(node: ast.AST, pkg: str) -> dict[str, tuple[str, str]]:
    """{bound name: (module, name)} of every `from tasks... import name` inside `node`."""
    out = {}
    for n in ast.walk(node):
        if isinstance(n, ast.ImportFrom) and (n.module or n.level):
            mod = n.module if n.level == 0 else ".".join(x for x in (pkg.rsplit(".", n.level - 1)[0], n.module) if x)
            out |= {a.asname or a.name: (mod, a.name) for a in n.names if mod.startswith("tasks")}
    return out


def _covered(fp, module: str, name: str, depth: int = 0) -> bool:
    """True when `module`.`name` counts in `fp`: a definition in its units, a submodule it loads, a constant of a
    module it loads, or a name `module` imports from where it counts."""
    if f"{_rel(module)}:{name}" in fp.units or f"{module}.{name}" in fp.modules:
        return True
    tree = ast.parse(module_file(module).read_text(encoding="utf-8"))
    for node in tree.body:
        targets = node.targets if isinstance(node, ast.Assign) else [getattr(node, "target", None)]
        if module in fp.modules and any(isinstance(t, ast.Name) and t.id == name for t in targets):
            return True
    again = _from_imports(ast.Module([n for n in tree.body if isinstance(n, ast.ImportFrom)], []), _pkg(module))
    return depth < 8 and name in again and _covered(fp, *again[name], depth + 1)


def test_every_project_name_reached_code_imports_and_uses_is_fingerprinted():
    for task in catalogued():
        fp = task_fingerprint(get_task(task))
        for mod in fp.modules:
            tree = ast.parse(module_file(mod).read_text(encoding="utf-8"))
            top = _from_imports(ast.Module([n for n in tree.body if isinstance(n, ast.ImportFrom)], []), _pkg(mod))
            for node in tree.body:
                if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) or f"{_rel(mod)}:{node.name}" not in fp.units:
                    continue
                used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
                imported = top | _from_imports(node, _pkg(mod))
                for alias in sorted(used & set(imported)):
                    assert _covered(fp, *imported[alias]), (task, f"{_rel(mod)}:{node.name}", alias, imported[alias])


def _pkg(mod: str) -> str:
    return mod if module_file(mod).name == "__init__.py" else mod.rpartition(".")[0]


def _rel(mod: str) -> str:
    path = module_file(mod)
    return mod.replace(".", "/") + ("/__init__.py" if path is not None and path.name == "__init__.py" else ".py")


FIXTURE_TASKS = {"fpkg.tasks_a": ("fp_local_import", "fp_module_alias", "fp_decorated", "fp_defaults",
                                  "fp_class_base", "fp_params_const", "fp_reexport", "fp_registry", "fp_getattr",
                                  "fp_plain"),
                 "fpkg.tasks_star": ("fp_star",)}


def _ran(call) -> tuple[set[str], set[str]]:
    """Run `call()` under a profiler; return ("fpkg/x.py:top-level name" of each definition that ran, modules run)."""
    defs, mods = set(), set()

    def profile(frame, event, arg):
        code = frame.f_code
        if event == "call" and code.co_filename.startswith(str(FIXTURES / "fpkg")):
            rel = Path(code.co_filename).relative_to(FIXTURES).as_posix()
            if code.co_flags & inspect.CO_OPTIMIZED:  # a function (or comprehension) ran
                defs.add(f"{rel}:{code.co_qualname.split('.')[0]}")
            elif code.co_qualname == "<module>":
                mods.add(rel)  # else a class body, run on import: counted with its class, when reached

    sys.setprofile(profile)
    try:
        call()
    finally:
        sys.setprofile(None)
    return defs, mods


@pytest.mark.parametrize("module, name", [(m, t) for m, ts in FIXTURE_TASKS.items() for t in ts])
def test_every_definition_a_fixture_task_runs_is_in_its_fingerprint(module, name, tmp_path, monkeypatch):
    import spinup.task as st

    monkeypatch.setattr(st, "REGISTRY", dict(st.REGISTRY))
    for m in [m for m in sys.modules if m == "fpkg" or m.startswith("fpkg.")]:
        monkeypatch.delitem(sys.modules, m)  # imports happen under the profiler, and are undone after

    def call():
        fn = getattr(importlib.import_module(module), name)
        fn(TaskContext(out=tmp_path), st.REGISTRY[name].params())

    defs, mods = _ran(call)
    fp = fingerprint(module, name, ("fpkg",))
    assert defs and not defs - set(fp.units), defs - set(fp.units)
    loaded = {_rel(m) for m in fp.modules}
    assert not {m for m in mods if not m.endswith("__init__.py")} - loaded, mods - loaded
