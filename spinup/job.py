"""Job files: the TOML users edit — characters, motions, cameras, a preset, parameter overrides.

    preset = "tiny"
    [[characters]]
    name = "char1"
    drawing = "char1/texture.png"     # paths are relative to the job file
    mask = "char1/mask.png"           # optional
    joints = "char1/char_cfg.yaml"    # optional (AnimatedDrawings format)
    [characters.params.prepare]       # optional, this character only
    margin = 0.1
    [[motions]]
    name = "dab"
    bvh = "motions/dab.bvh"
    [[cameras]]
    name = "front"
    [params.prepare]                  # every character
    resolution = 512
    [options]                         # the workflow's own settings (documented in its module)
    contour = "ffc"
"""

from __future__ import annotations

import functools
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from spinup.errors import JobError
from spinup.task import Params, get_task, register_catalog

NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
RESERVED = {"motions"}
# What each input file must be, checked from its first bytes before anything is copied into the
# store (a job naming /etc/passwd as a drawing is refused here, and its bytes are never echoed).
# A workflow whose inputs are something else sets INPUT_KINDS in its module ({} checks nothing).
INPUT_KINDS = {"drawing": "image", "mask": "image", "bvh": "bvh"}
_KIND_TEXT = {"image": "a PNG or JPEG image", "bvh": "a BVH motion (a text file starting with HIERARCHY)"}


def sniff(path: Path, kind: str) -> str | None:
    """Return None when `path` looks like `kind` from its first bytes, else what it looks like instead
    (a type, never the file's contents)."""
    try:
        with open(path, "rb") as f:
            head = f.read(64)
    except OSError as e:
        return f"unreadable ({e.strerror})"
    if kind == "image" and (head.startswith(b"\x89PNG\r\n\x1a\n") or head.startswith(b"\xff\xd8\xff")):
        return None
    if kind == "bvh" and head.lstrip(b"\xef\xbb\xbf \t\r\n").upper().startswith(b"HIERARCHY"):
        return None
    if not head:
        return "an empty file"
    try:
        head.decode("utf-8")
        return "a text file"
    except UnicodeDecodeError:
        return "binary data of another kind"


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Character(_Strict):
    name: str = Field(pattern=NAME, description="target name of the character")
    drawing: Path = Field(description="the drawing: PNG or JPEG, a scan or photo")
    mask: Path | None = Field(None, description="foreground mask, 0/255 PNG of the drawing's size")
    joints: Path | None = Field(None, description="2D joints in AnimatedDrawings char_cfg.yaml format")
    retarget: Path | None = Field(None, description="AnimatedDrawings retarget config (e.g. four_legs.yaml) "
                                  "for a non-biped joint tree")
    shape: Path | None = Field(None, description="a coarse shape made elsewhere (PLY/OBJ mesh or sdf.npz) for "
                               "[params.coarse_shape] backend = \"external\"")
    params: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per-task overrides")


class Motion(_Strict):
    name: str = Field(pattern=NAME, description="target name of the motion")
    bvh: Path = Field(description="the motion, a BVH file")
    mapping: Path | None = Field(None, description="bone mapping file (TOML/JSON/YAML: target bone = source joint)")
    retarget: Path | None = Field(None, description="AnimatedDrawings retarget config overriding the character's")
    params: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per-task overrides")


class Camera(_Strict):
    name: str = Field(pattern=NAME, description="target name of the camera")
    azimuth: float = Field(0.0, description="rotation about the up axis from the front view, degrees")
    elevation: float = Field(0.0, ge=-89.0, le=89.0, description="angle above the horizon, degrees")
    orbit: bool = Field(False, description="turn a full circle of azimuth over the clip (turntable)")


class Job(_Strict):
    workflow: str = Field("workflows.drawing_spinup", description="module whose build(job) wires the tasks")
    preset: str = Field("default", description="named parameter set from the workflow's PRESETS")
    characters: list[Character] = Field(default_factory=list)
    motions: list[Motion] = Field(default_factory=list)
    cameras: list[Camera] = Field(default_factory=lambda: [Camera(name="front")])
    params: dict[str, dict[str, Any]] = Field(default_factory=dict, description="per-task overrides")
    options: dict[str, Any] = Field(default_factory=dict, description="settings of the chosen workflow (see its docstring)")
    path: Path = Field(Path("job.toml"), exclude=True, description="the job file itself")

    def options_as(self, model: type[BaseModel]) -> Any:
        """Validate the [options] table against a workflow's model; errors name file and key."""
        try:
            return model.model_validate(self.options)
        except ValidationError as e:
            raise _fail(self.path, e, "options.") from None

    def resolve(self, p: str | Path) -> Path:
        """Return `p` relative to the job file's folder, as an absolute path."""
        return (self.path.parent / p).resolve()

    def params_for(self, task: str, *overrides: dict[str, dict[str, Any]]) -> Params:
        """Return `task`'s params: defaults <- preset <- job [params] <- each of `overrides`."""
        merged: dict[str, Any] = {}
        for layer in (presets(self).get(self.preset, {}), self.params, *overrides):
            merged.update(layer.get(task, {}))
        return get_task(task).params(**merged)


def workflow_module(job: Job):  # -> module
    """Import the job's workflow and register its task catalog: a module with `build(job) -> Graph`,
    `TASKS` (task name -> defining module) and optionally `PRESETS` (preset -> task -> fields)."""
    return _workflow(job.workflow)[0]


def presets(job: Job) -> dict[str, dict[str, dict[str, Any]]]:
    """Return the named parameter sets the job's workflow offers (at least "default")."""
    return _workflow(job.workflow)[1]


@functools.cache
def _workflow(name: str) -> tuple[Any, dict[str, dict[str, dict[str, Any]]]]:
    """Import workflow `name` and register its catalog once per process; return (module, presets)."""
    import importlib

    module = importlib.import_module(name)
    register_catalog(getattr(module, "TASKS", {}))
    return module, {"default": {}, **getattr(module, "PRESETS", {})}


def _loc(loc: tuple[Any, ...]) -> str:
    out = ""
    for part in loc:
        out += f"[{part}]" if isinstance(part, int) else (f".{part}" if out else str(part))
    return out


def _fail(path: Path, err: ValidationError, prefix: str = "") -> JobError:
    errs = err.errors()
    e = next((x for x in errs if x["type"] == "extra_forbidden"), errs[0])  # a typo explains "missing"
    key = prefix + _loc(e["loc"])
    seen = e.get("input")
    seen_s = "" if e["type"] == "missing" or isinstance(seen, dict) else f" (saw {seen!r})"
    msg = "unknown key" if e["type"] == "extra_forbidden" else e["msg"].lower()
    return JobError(f"{path}: key {key!r}: {msg}{seen_s}")


def load_job(path: Path | str) -> Job:
    """Parse and validate a job file; errors name the file, the key and what was expected."""
    path = Path(path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise JobError(f"{path}: job file not found") from None
    except UnicodeDecodeError:
        raise JobError(f"{path}: not a text file; expected a TOML job file") from None
    except tomllib.TOMLDecodeError as e:
        raise JobError(f"{path}: malformed TOML: {e}") from None
    try:
        job = Job.model_validate({**raw, "path": path.absolute()})
    except ValidationError as e:
        raise _fail(path, e) from None
    return _check(job, path)


def _check(job: Job, path: Path) -> Job:
    try:
        workflow_module(job)
    except ImportError as e:
        raise JobError(f"{path}: key 'workflow': cannot import {job.workflow!r} ({e})") from None
    if job.preset not in presets(job):
        raise JobError(f"{path}: key 'preset': unknown preset {job.preset!r}; expected one of {', '.join(presets(job))}")
    base = path.absolute().parent
    kinds = getattr(workflow_module(job), "INPUT_KINDS", INPUT_KINDS)
    resolved: dict[str, Any] = {}
    for group in ("characters", "motions", "cameras"):
        items = getattr(job, group)
        names = [i.name for i in items]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise JobError(f"{path}: key {group!r}: name {dup!r} appears twice; expected unique names")
        fixed = []
        for i, item in enumerate(items):
            if group == "characters" and item.name in RESERVED:
                raise JobError(f"{path}: key 'characters[{i}].name': {item.name!r} is reserved; choose another name")
            updates = {}
            for field in ("drawing", "mask", "joints", "bvh", "mapping", "retarget", "shape"):
                p = getattr(item, field, None)
                if p is None:
                    continue
                full = (base / p).resolve()
                if not full.is_file():
                    raise JobError(f"{path}: key '{group}[{i}].{field}': file not found: {full}")
                if field in kinds and (seen := sniff(full, kinds[field])) is not None:
                    raise JobError(f"{path}: key '{group}[{i}].{field}': {full} is {seen}; "
                                   f"expected {_KIND_TEXT[kinds[field]]}")
                updates[field] = full
            fixed.append(item.model_copy(update=updates))
        resolved[group] = fixed
    job = job.model_copy(update=resolved)
    _check_params(job, path)
    return job


def _check_params(job: Job, path: Path) -> None:
    layers = [("params", job.params)]
    layers += [(f"characters[{i}].params", c.params) for i, c in enumerate(job.characters)]
    layers += [(f"motions[{i}].params", m.params) for i, m in enumerate(job.motions)]
    for where, layer in layers:
        for task, fields in layer.items():
            try:
                model = get_task(task).params
            except Exception:
                raise JobError(f"{path}: key '{where}.{task}': unknown task {task!r}") from None
            if not isinstance(fields, dict):
                raise JobError(f"{path}: key '{where}.{task}': expected a table of parameters")
            try:
                model(**{**_preset(job, task), **job.params.get(task, {}), **fields})
            except ValidationError as e:
                raise _fail(path, e, f"{where}.{task}.") from None


def _preset(job: Job, task: str) -> dict[str, Any]:
    return presets(job)[job.preset].get(task, {})
