"""The house rules of imports: light packages, one-way layers, one Blender boundary, a complete catalog."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
HEAVY = ("torch", "bpy", "igl", "pymeshlab", "cv2", "skimage", "scipy", "numpy", "PIL", "distributed", "rich", "trimesh", "numba",
         "starlette", "uvicorn", "yaml")


def modules(package: str) -> dict[str, Path]:
    """Return {dotted module name: file} for every module of a top-level package."""
    out = {}
    for f in sorted((ROOT / package).rglob("*.py")):
        parts = f.relative_to(ROOT).with_suffix("").parts
        out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = f
    return out


def imported(path: Path) -> set[str]:
    """Return every module an import statement in `path` names (at any depth, lazy imports included)."""
    names = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
            names |= {f"{node.module}.{a.name}" for a in node.names}
    return names


def offenders(package: str, forbidden: tuple[str, ...], skip: tuple[str, ...] = ()) -> list[str]:
    return [f"{m} imports {n}" for m, f in modules(package).items() if not m.startswith(skip)
            for n in sorted(imported(f)) if n == forbidden or n.split(".")[0] in forbidden or n.startswith(forbidden)]


def test_packages_import_light():
    mods = [m for pkg in ("spinup", "store", "tasks", "workflows") for m in modules(pkg)]
    code = ("import importlib, sys\n"
            f"for m in {mods!r}: importlib.import_module(m)\n"
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "", f"heavy libraries loaded at import time: {out.strip()}"


@pytest.mark.parametrize("package, forbidden", [("spinup", ("tasks", "workflows")), ("store", ("tasks", "workflows", "spinup"))])
def test_the_engine_knows_no_stage(package, forbidden):
    assert offenders(package, forbidden) == []


def test_stages_never_import_evaluation_figures_or_workflows():
    assert offenders("tasks", ("tasks.evaluation", "tasks.figures", "workflows"),
                     skip=("tasks.evaluation", "tasks.figures")) == []


def test_only_the_blender_package_imports_bpy():
    assert offenders("tasks", ("bpy",), skip=("tasks.blender",)) == []
    assert offenders("spinup", ("bpy",)) == [] and offenders("workflows", ("bpy",)) == []


def test_the_catalog_names_every_task_and_its_module():
    from tasks import STAGES

    defined = {}
    for m, f in modules("tasks").items():
        for node in ast.walk(ast.parse(f.read_text(encoding="utf-8"))):
            if isinstance(node, ast.FunctionDef) and any(
                    isinstance(d, ast.Call) and getattr(d.func, "id", "") == "task" for d in node.decorator_list):
                defined[node.name] = m
    assert defined == STAGES
