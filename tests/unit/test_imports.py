"""Importing spinup's packages (and every task module) must not load heavy libraries."""

from __future__ import annotations

import subprocess
import sys

HEAVY = ("torch", "bpy", "igl", "pymeshlab", "cv2", "skimage", "scipy", "numpy", "PIL", "distributed", "rich")


def test_packages_import_light():
    code = (
        "import sys, pkgutil, importlib\n"
        "import spinup, spinup.cli, spinup.runs, spinup.scheduler, spinup.worker, spinup.executors, spinup.console\n"
        "import store, store.maintenance, workflows, workflows.drawing_spinup, tasks\n"
        "for m in pkgutil.iter_modules(tasks.__path__): importlib.import_module('tasks.' + m.name)\n"
        f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    assert out == "", f"heavy libraries loaded at import time: {out}"
