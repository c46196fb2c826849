"""Declare pipeline tasks: pure, typed functions with hashed parameters and declared artifacts.

A task module in ``tasks/`` looks like::

    class InpaintParams(Params):
        radius: float = Field(3.0, description="Telea neighbourhood radius, pixels")

    @task(params=InpaintParams, inputs=("prepared", "contour"), outputs=("inpainted.png",))
    def inpaint(ctx: TaskContext, params: InpaintParams, prepared: Path, contour: Path) -> None:
        ...  # read files under the input paths, write declared outputs under ctx.out

Inputs arrive as read-only paths: a source file, or the directory an upstream task produced.
The task writes only into ``ctx.out``. Heavy libraries are imported inside the function.
"""

from __future__ import annotations

import inspect
import sys
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TypeVar

from pydantic import BaseModel, ConfigDict, Field  # noqa: F401  (re-exported: tasks import Field from here)

from spinup.errors import SpinupError

if TYPE_CHECKING:
    from spinup.fingerprint import Fingerprint

T = TypeVar("T")

REGISTRY: dict[str, TaskDef] = {}
# Task name -> module that defines it, as workflows hand it over (`register_catalog`); imported on first use.
CATALOG: dict[str, str] = {}
# Project packages whose definitions count toward a task's code version when its code can reach them
# (spinup/fingerprint.py); the task's own module always counts.
_HASHED_PACKAGES = ("tasks",)


class Params(BaseModel):
    """Base of every task's parameters: frozen, no unknown keys, each field documented with its unit."""

    model_config = ConfigDict(frozen=True, extra="forbid")


@dataclass(frozen=True)
class TaskDef:
    """A registered task: its function, parameter model and declared artifacts."""

    name: str
    fn: Callable[..., None]
    params: type[Params]
    inputs: tuple[str, ...]
    optional: tuple[str, ...]
    outputs: tuple[str, ...]
    version: str | None
    module: str
    libraries: tuple[str, ...] = ()

    @property
    def all_inputs(self) -> tuple[str, ...]:
        return self.inputs + self.optional


def task(
    *,
    params: type[Params],
    inputs: tuple[str, ...] = (),
    optional: tuple[str, ...] = (),
    outputs: tuple[str, ...] = (),
    name: str | None = None,
    version: str | None = None,
    libraries: tuple[str, ...] = (),
) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """Register a function as a task.

    `version` pins the code version instead of fingerprinting the code (bump it to re-run the task);
    `libraries` names distributions (e.g. "scipy") whose installed versions join the key, beside
    KEY_LIBRARIES.
    """

    def wrap(fn: Callable[..., None]) -> Callable[..., None]:
        tname = name or fn.__name__
        sig = inspect.signature(fn)
        missing = [a for a in (*inputs, *optional) if a not in sig.parameters]
        if missing:
            raise SpinupError(f"task {tname}: declared inputs {missing} are not parameters of {fn.__name__}")
        REGISTRY[tname] = TaskDef(tname, fn, params, tuple(inputs), tuple(optional), tuple(outputs), version,
                                 fn.__module__, tuple(libraries))
        fn.task_name = tname  # type: ignore[attr-defined]
        return fn

    return wrap


def register_catalog(catalog: dict[str, str]) -> None:
    """Make the tasks of `catalog` (task name -> defining module) findable by name without importing them."""
    for name, module in catalog.items():
        if CATALOG.get(name, module) != module:
            raise SpinupError(f"task {name!r} is catalogued in both {CATALOG[name]} and {module}; expected one module")
        CATALOG[name] = module


def get_task(name: str) -> TaskDef:
    """Return the task called `name`, importing its catalogued module on first use."""
    if name not in REGISTRY and name in CATALOG:
        import importlib

        importlib.import_module(CATALOG[name])
    if name not in REGISTRY:
        raise SpinupError(f"unknown task {name!r}; known: {', '.join(sorted(REGISTRY)) or 'none'}")
    return REGISTRY[name]


_VERSION_CACHE: dict[str, Fingerprint] = {}  # task name -> the fingerprint of its code, once per process
_LIB_CACHE: dict[str, str] = {}
# Distributions that compute results in most tasks: their versions join every key, with Python's minor version.
KEY_LIBRARIES = ("torch", "numpy", "bpy", "libigl", "pymeshlab", "opencv-contrib-python-headless", "scikit-image")


def library_versions(tdef: TaskDef) -> dict[str, str]:
    """Return {"python": minor version, distribution: installed version} for KEY_LIBRARIES and the task's own."""
    from importlib import metadata

    out = {"python": f"{sys.version_info[0]}.{sys.version_info[1]}"}
    for lib in (*KEY_LIBRARIES, *tdef.libraries):
        if lib not in _LIB_CACHE:
            try:
                _LIB_CACHE[lib] = metadata.version(lib)
            except metadata.PackageNotFoundError:
                _LIB_CACHE[lib] = "absent"
        out[lib] = _LIB_CACHE[lib]
    return out


def task_fingerprint(tdef: TaskDef) -> Fingerprint:
    """Return the fingerprint of the code the task can run (cached per process)."""
    if tdef.name not in _VERSION_CACHE:
        from spinup.fingerprint import fingerprint

        _VERSION_CACHE[tdef.name] = fingerprint(tdef.module, tdef.fn.__name__, _HASHED_PACKAGES)
    return _VERSION_CACHE[tdef.name]


def code_version(tdef: TaskDef) -> str:
    """Return the task's code version: its pinned `version`, or the fingerprint of the code it can run."""
    if tdef.version is not None:
        return f"v:{tdef.version}"
    return task_fingerprint(tdef).version


def code_units(tdef: TaskDef) -> dict[str, str]:
    """Return {"path.py:definition": digest} of what the code version covers ({} when `version` pins it)."""
    return {} if tdef.version is not None else task_fingerprint(tdef).units


@dataclass
class TaskContext:
    """What a running task may touch: its output directory and the progress reporter."""

    out: Path
    task: str = ""
    target: str = ""
    emit: Callable[[dict[str, Any]], None] | None = None
    _last: float = field(default=0.0, repr=False)

    def report(self, done: float, total: float | None, label: str = "") -> None:
        """Report progress `done` of `total` units (throttled to ~10 events/s)."""
        now = time.monotonic()
        if self.emit is None or (now - self._last < 0.1 and done != total):
            return
        self._last = now
        self.emit({"event": "progress", "task": self.task, "target": self.target, "done": done, "total": total, "label": label})

    def warn(self, message: str) -> None:
        """Tell the user something about this task's input (one line in the task log and on the console)."""
        print(f"warning: {message}", flush=True)
        if self.emit is not None:
            self.emit({"event": "warning", "task": self.task, "target": self.target, "message": message})

    def progress(self, items: Iterable[T], total: int | None = None, label: str = "") -> Iterator[T]:
        """Yield `items`, reporting progress as each one is consumed."""
        if total is None and hasattr(items, "__len__"):
            total = len(items)  # type: ignore[arg-type]
        for i, item in enumerate(items):
            self.report(i, total, label)
            yield item
        self.report(total or 0, total, label)
