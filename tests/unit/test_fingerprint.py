"""Code fingerprints (spinup/fingerprint.py) over a copy of tests/fixtures/fpkg: what re-keys a task, what does not."""

from __future__ import annotations

import shutil
import sys
import time
from pathlib import Path

import pytest

from spinup.fingerprint import fingerprint

FIXTURE = Path(__file__).resolve().parents[1] / "fixtures" / "fpkg"
TASKS = {name: "fpkg.tasks_a" for name in (
    "fp_local_import", "fp_module_alias", "fp_decorated", "fp_defaults", "fp_class_base", "fp_params_const",
    "fp_reexport", "fp_registry", "fp_getattr", "fp_plain")} | {"fp_star": "fpkg.tasks_star"}
IN_TASKS_A = {t for t, m in TASKS.items() if m == "fpkg.tasks_a"}


def forget() -> None:
    for m in [m for m in sys.modules if m == "fpkg" or m.startswith("fpkg.")]:
        del sys.modules[m]


@pytest.fixture
def pkg(tmp_path, monkeypatch) -> Path:
    """A copy of fpkg first on sys.path (nothing of it imported), to edit."""
    shutil.copytree(FIXTURE, tmp_path / "fpkg", ignore=shutil.ignore_patterns("__pycache__"))
    forget()
    monkeypatch.syspath_prepend(str(tmp_path))
    yield tmp_path / "fpkg"
    forget()


def versions() -> dict[str, str]:
    return {t: fingerprint(m, t, ("fpkg",)).version for t, m in TASKS.items()}


def edit(pkg: Path, rel: str, old: str, new: str) -> None:
    path = pkg / rel
    text = path.read_text()
    assert old in text, (rel, old)
    path.write_text(text.replace(old, new, 1))


def test_each_task_reaches_its_pattern_and_nothing_unused(pkg):
    fps = {t: fingerprint(m, t, ("fpkg",)) for t, m in TASKS.items()}
    expect = {"fp_local_import": ["helpers.py:local_helper", "helpers.py:chain_a", "deep.py:chain_b"],
              "fp_module_alias": ["raster.py:write", "raster2.py:f"],
              "fp_decorated": ["tasks_a.py:decorated", "helpers.py:logged"],
              "fp_defaults": ["helpers.py:doubler", "helpers.py:SCALE", "tasks_a.py:with_const_default"],
              "fp_class_base": ["tasks_a.py:Sub", "helpers.py:Base", "helpers.py:_base_factor"],
              "fp_params_const": ["tasks_a.py:TrainParams", "helpers.py:TRAIN_DEFAULTS"],
              "fp_reexport": ["common/impl.py:reexported", "common/impl.py:_private"],
              "fp_registry": ["registry.py:BACKENDS", "registry.py:backend_a", "registry.py:backend_b"],
              "fp_getattr": ["dynmod.py:one", "dynmod.py:two"],
              "fp_star": ["starsrc.py:star_a", "starsrc.py:star_b"]}
    for t, names in expect.items():
        missing = [n for n in names if f"fpkg/{n}" not in fps[t].units]
        assert not missing, (t, missing)
    never = {"fpkg/raster.py:untouched", "fpkg/raster2.py:g", "fpkg/deep.py:never_called",
             "fpkg/helpers.py:unused_helper", "fpkg/common/impl.py:unused_impl"}
    for t, fp in fps.items():
        assert not never & set(fp.units), t
    assert not any(k.startswith("fpkg/deep.py") for k in fps["fp_class_base"].units)
    assert "fpkg/tasks_a.py:fp_plain" not in fps["fp_decorated"].units  # a sibling task is not reached


@pytest.mark.parametrize("rel, old, new", [
    ("helpers.py", "def chain_a(x: int) -> int:\n", "def chain_a(x: int) -> int:  # a comment\n"),
    ("helpers.py", '"""Reached only through local_helper; reaches chain_b through its own local import."""',
     '"""Another docstring."""'),
    ("helpers.py", '    """Reached only as a default argument value that is not called on import."""\n', ""),  # removed
    ("deep.py", "\n\ndef never_called", "\n\n\n\n# spaced out\n\ndef never_called"),
    ("tasks_a.py", "return raster.write(1) + raster2.f(2)", "return (raster.write(1)\n            + raster2.f(2))"),
    ("tasks_a.py", "from fpkg.helpers import TRAIN_DEFAULTS, Base, SCALE, default_value, doubler, logged",
     "from fpkg.helpers import (Base, SCALE,\n    TRAIN_DEFAULTS, default_value, doubler, logged)"),
    ("registry.py", "BACKENDS: dict = {}", "BACKENDS: dict = {\n}"),
])
def test_comments_docstrings_blank_lines_and_layout_keep_every_key(pkg, rel, old, new):
    before = versions()
    edit(pkg, rel, old, new)
    assert versions() == before


def test_the_order_of_definitions_keeps_every_key(pkg):
    before = versions()
    path = pkg / "raster.py"
    head, write, untouched = path.read_text().split("\n\n\ndef ")
    path.write_text("\n\n\ndef ".join([head, untouched, write]))
    assert versions() == before


@pytest.mark.parametrize("rel, old, new, changed", [
    ("deep.py", "return x * 2", "return x * 3", {"fp_local_import"}),
    ("raster.py", "return x + 10", "return x + 11", {"fp_module_alias"}),
    ("raster2.py", "return x - 1", "return x - 2", {"fp_module_alias"}),
    ("helpers.py", "    return 2\n\n\ndef unused", "    return 5\n\n\ndef unused", {"fp_class_base"}),  # _base_factor
    ("helpers.py", "return 2 * x", "return 3 * x", {"fp_defaults"}),  # doubler: a default value
    ("helpers.py", "    return 7\n", "    return 8\n", IN_TASKS_A),  # default_value: called on import of tasks_a
    ("common/impl.py", "return x * 5", "return x * 6", {"fp_reexport"}),
    ("registry.py", "    return 2\n", "    return 3\n", {"fp_registry"}),
    ("dynmod.py", "    return 2\n", "    return 3\n", {"fp_getattr"}),  # two: only a computed name reaches it
    ("starsrc.py", "    return 2\n", "    return 3\n", {"fp_star"}),  # star_b: star-imported, never called
    ("tasks_a.py", "return x + 100", "return x + 101", IN_TASKS_A),  # decorated: registered on import
    ("helpers.py", '"lr": 0.5', '"lr": 0.25', IN_TASKS_A),  # a constant: runs whenever helpers.py loads
    ("raster.py", "    return 0\n", "    return 1\n", set()),  # untouched: nobody calls it
    ("deep.py", "    return 1\n", "    return 2\n", set()),  # never_called
    ("helpers.py", "    return -1\n", "    return -2\n", set()),  # unused_helper
])
def test_a_body_edit_re_keys_exactly_the_tasks_that_reach_it(pkg, rel, old, new, changed):
    before = versions()
    edit(pkg, rel, old, new)
    after = versions()
    assert {t for t in TASKS if after[t] != before[t]} == changed


def test_moving_a_function_to_another_module_keeps_every_key(pkg):
    before = versions()
    # chain_b: from deep.py into helpers.py, where chain_a (its caller) lives and imported it from
    deep = (pkg / "deep.py").read_text()
    chain_b = "def chain_b" + deep.split("def chain_b")[1].split("\n\n\n")[0] + "\n"
    (pkg / "deep.py").write_text(deep.replace(chain_b + "\n\n", ""))
    edit(pkg, "helpers.py", "    from fpkg.deep import chain_b\n\n", "")
    (pkg / "helpers.py").write_text((pkg / "helpers.py").read_text() + "\n\n" + chain_b)
    # reexported and _private: from common/impl.py into helpers.py, still re-exported by common/__init__.py
    impl = (pkg / "common/impl.py").read_text()
    moved = impl[impl.index("def reexported"):impl.index("def unused_impl")]
    (pkg / "common/impl.py").write_text(impl.replace(moved, ""))
    (pkg / "helpers.py").write_text((pkg / "helpers.py").read_text() + "\n\n" + moved.rstrip() + "\n")
    edit(pkg, "common/__init__.py", "from fpkg.common.impl import", "from fpkg.helpers import")
    fp = fingerprint("fpkg.tasks_a", "fp_local_import", ("fpkg",))
    assert "fpkg/helpers.py:chain_b" in fp.units and "fpkg.deep" not in fp.modules
    assert "fpkg/helpers.py:reexported" in fingerprint("fpkg.tasks_a", "fp_reexport", ("fpkg",)).units
    assert versions() == before
    # moving is not renaming: the name is part of what a definition is
    edit(pkg, "helpers.py", "def chain_b(x: int)", "def chain_c(x: int)")
    edit(pkg, "helpers.py", "return chain_b(x)", "return chain_c(x)")
    assert versions()["fp_local_import"] != before["fp_local_import"]


def test_swapped_import_aliases_re_key(pkg):
    # the same definitions reached, the same text calling them, but each name bound to the other one
    (pkg / "tasks_b.py").write_text("def fp_alias():\n    from fpkg.deep import chain_b as p, never_called as q\n"
                                    "    return p(3) - q()\n")
    before = fingerprint("fpkg.tasks_b", "fp_alias", ("fpkg",))
    edit(pkg, "tasks_b.py", "chain_b as p, never_called as q", "chain_b as q, never_called as p")
    after = fingerprint("fpkg.tasks_b", "fp_alias", ("fpkg",))
    assert set(after.units) == set(before.units) and after.version != before.version


FALLBACKS = [  # (body of a function in fpkg/tasks_b.py, what its fallback names)
    ("    return globals()['raster'].untouched()\n", "fpkg/tasks_b.py: whole module (globals()"),
    ("    return eval('1')\n", "fpkg/tasks_b.py: whole module (eval()"),
    ("    import importlib\n    return importlib.import_module('fpkg.' + which).write(1)\n",
     "fpkg/tasks_b.py: whole module (an import of a computed name"),
    ("    import importlib\n    return importlib.import_module('fpkg.raster').write(1)\n",
     "fpkg/raster.py: whole module (imported by name"),
    ("    from fpkg import raster\n    return getattr(raster, which)()\n", "fpkg/raster.py: whole module (attributes"),
    ("    from fpkg import raster\n    return vars(raster)[which]()\n", "fpkg/raster.py: whole module (attributes"),
    ("    from fpkg import raster\n    return run(raster)\n", "fpkg/raster.py: whole module (used as a value"),
    ("    from fpkg import raster\n    return raster.missing()\n", "fpkg/raster.py: whole module (no top-level name"),
]


@pytest.mark.parametrize("body, why", FALLBACKS)
def test_what_cannot_be_followed_counts_the_whole_module(pkg, body, why):
    (pkg / "tasks_b.py").write_text(f"def run(m):\n    return m.write(1)\n\n\ndef fp_dyn(which='write'):\n{body}\n\n\n"
                                    "def other():\n    return 2\n")
    globs = "globals()" in body
    if globs:  # globals() reaches what the module imported too: raster, counted whole in its turn
        edit(pkg, "tasks_b.py", "def run", "from fpkg import raster\n\n\ndef run")
    fp = fingerprint("fpkg.tasks_b", "fp_dyn", ("fpkg",))
    assert any(f.startswith(why) for f in fp.fallbacks), fp.fallbacks
    whole = why.split(":")[0]
    assert {"fpkg/raster.py:untouched", "fpkg/tasks_b.py:other"} & set(fp.units) == (
        {"fpkg/raster.py:untouched", "fpkg/tasks_b.py:other"} if globs else
        {"fpkg/raster.py:untouched"} if whole == "fpkg/raster.py" else {"fpkg/tasks_b.py:other"})


def test_star_imports_count_the_whole_module(pkg):
    fp = fingerprint("fpkg.tasks_star", "fp_star", ("fpkg",))
    assert fp.fallbacks == ("fpkg/starsrc.py: whole module (star-imported by fpkg/tasks_star.py)",)
    assert {"fpkg/starsrc.py:star_a", "fpkg/starsrc.py:star_b"} <= set(fp.units)


def test_a_project_base_class_with_init_subclass_registers_its_subclasses(pkg):
    (pkg / "hooks.py").write_text("KINDS = []\n\n\nclass Kind:\n    def __init_subclass__(cls):\n"
                                  "        KINDS.append(cls)\n")
    (pkg / "kinds.py").write_text("from fpkg.hooks import Kind\n\n\nclass Round(Kind):\n    pass\n\n\n"
                                  "class Plain:\n    pass\n")
    (pkg / "tasks_b.py").write_text("def fp_kinds():\n    import fpkg.kinds\n    from fpkg.hooks import KINDS\n"
                                    "    return len(KINDS)\n")
    units = fingerprint("fpkg.tasks_b", "fp_kinds", ("fpkg",)).units
    assert "fpkg/kinds.py:Round" in units and "fpkg/hooks.py:Kind" in units and "fpkg/kinds.py:Plain" not in units


def test_parsed_modules_are_cached_until_their_bytes_change(pkg):
    from spinup import code_cache

    t0 = time.perf_counter()
    first = versions()
    cold = time.perf_counter() - t0
    t0 = time.perf_counter()
    assert versions() == first
    assert time.perf_counter() - t0 < max(cold, 0.05)
    edit(pkg, "deep.py", "x * 2", "x * 4")  # same size, same second: the bytes decide
    assert versions()["fp_local_import"] != first["fp_local_import"]
    assert any(k.startswith("fpkg.deep\0") for k in code_cache._PARSED)


def test_explain_names_the_changed_added_removed_and_moved_definitions():
    from spinup.runs import code_change, library_change

    old = {"tasks/common/raster.py:write_png": "aa", "tasks/a.py:f": "bb", "tasks/a.py:gone": "cc",
           "tasks/a.py:mover": "dd"}
    new = {"tasks/common/raster.py:write_png": "a2", "tasks/a.py:f": "bb", "tasks/a.py:fresh": "ee",
           "tasks/b.py:mover": "dd"}
    assert code_change("ast:1", old, "ast:2", new) == (
        "code: tasks/common/raster.py:write_png changed; tasks/a.py:mover moved to tasks/b.py:mover; "
        "tasks/a.py:fresh added; tasks/a.py:gone removed")
    # the same digest under another name is no move, nor is a nameless statement (`<if>`) of another module
    assert code_change("ast:1", {"a.py:f": "1", "a.py:<if>": "2"}, "ast:2", {"b.py:g": "1", "b.py:<if>": "2"}) == (
        "code: b.py:<if> added; b.py:g added; a.py:<if> removed; a.py:f removed")
    many = {f"tasks/a.py:f{i}": "x" for i in range(9)}
    assert code_change("ast:1", {}, "ast:2", many).startswith("code changed (the stored result predates")
    assert code_change("ast:1", {k: "y" for k in many}, "ast:2", many).endswith("; and 3 more")
    assert code_change("src:1", None, "ast:2", new) == (
        "code changed (the stored result predates per-definition digests: cannot name the definition)")
    assert code_change("v:1", {}, "v:2", {}) == "code: version v:1 -> v:2"
    assert library_change({"numpy": "1.26.4", "scipy": "1"}, {"numpy": "2.0.0", "python": "3.11"}) == [
        "library numpy changed 1.26.4 -> 2.0.0", "libraries added to the key: python 3.11",
        "libraries no longer in the key: scipy"]


def test_parsed_units_are_kept_beside_the_bytecode_and_trusted_only_for_the_same_bytes(pkg, tmp_path, monkeypatch):
    from spinup import code_cache

    monkeypatch.setattr(sys, "dont_write_bytecode", False)
    monkeypatch.setattr(sys, "pycache_prefix", str(tmp_path / "pyc"))
    monkeypatch.setattr(code_cache, "_PARSED", {})
    first = versions()
    kept = code_cache.cache_path(pkg / "deep.py")
    assert kept.is_file() and kept.name == f"deep.{sys.implementation.cache_tag}.spinup-units.json"

    def no_parsing(*args):
        raise AssertionError("parsed again")

    with monkeypatch.context() as m:  # a fresh process: every module comes from its kept units
        m.setattr(code_cache, "_PARSED", {})
        m.setattr(code_cache, "parse_module", no_parsing)
        assert versions() == first
    monkeypatch.setattr(code_cache, "_PARSED", {})
    kept.write_text("{not json")  # a damaged entry is parsed again, and rewritten
    assert versions() == first and kept.read_text().startswith('{"key"')
    edit(pkg, "deep.py", "x * 2", "x * 4")
    assert versions()["fp_local_import"] != first["fp_local_import"]
    monkeypatch.setattr(code_cache, "_PARSED", {})
    assert versions()["fp_local_import"] != first["fp_local_import"]
