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
import os
import re
import stat
import tomllib
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from spinup.errors import JobError, shown
from spinup.task import Params, get_task, register_catalog
from spinup.workflow import Workflow

# pydantic checks this with Rust's regex, where "$" is the end of the text (Python's "$" also
# matches before a trailing newline: every Python-side name check uses fullmatch instead).
NAME = r"^[A-Za-z0-9][A-Za-z0-9_.-]*$"
# Bounds checked before a job file is parsed: tomllib recurses once per nested array or inline
# table (100,000 levels: RecursionError) and holds a huge file's whole tree in memory.
MAX_JOB_BYTES = 1 << 20  # SPINUP_MAX_JOB_BYTES: a job of 1000 characters is about 100 kB
MAX_JOB_DEPTH = 32
# Bounds on each input file, checked from `stat` before anything reads, hashes or copies it.
# SPINUP_MAX_INPUT_BYTES overrides them all; a BVH also honours SPINUP_MAX_BVH_BYTES (as its parser does).
MAX_INPUT_BYTES = {"drawing": 256 << 20, "mask": 256 << 20, "bvh": 64 << 20, "joints": 1 << 20,
                   "mapping": 1 << 20, "retarget": 1 << 20, "shape": 2 << 30}
_TOML_SKIP = re.compile(r'"""(?:[^\\]|\\.)*?"""|\'\'\'.*?\'\'\'|"(?:[^"\\\n]|\\.)*"|\'[^\'\n]*\'|#[^\n]*', re.S)
RESERVED = {"motions"}
_KIND_TEXT = {"image": "a PNG or JPEG image", "bvh": "a BVH motion (a text file starting with HIERARCHY)"}


def _limit(name: str, default: int) -> int:
    try:
        return max(1, int(os.environ.get(name) or default))
    except ValueError:
        return default


def what_is(mode: int) -> str:
    """Name the kind of file `mode` describes ("a directory", "a named pipe (FIFO)", ...)."""
    for test, noun in ((stat.S_ISDIR, "a directory"), (stat.S_ISFIFO, "a named pipe (FIFO)"),
                       (stat.S_ISCHR, "a character device"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return noun
    return "not a regular file"


def input_cap(field: str) -> int:
    """Return the size bound, in bytes, of an input file of `field` (a drawing, a bvh, ...)."""
    default = MAX_INPUT_BYTES.get(field, 64 << 20)
    if field == "bvh":
        default = _limit("SPINUP_MAX_BVH_BYTES", default)
    return _limit("SPINUP_MAX_INPUT_BYTES", default)


def check_source(full: Path, field: str) -> str | None:
    """Return None when `full` is a regular file within `field`'s size bound, else what is wrong: checked
    from `stat` alone, before the file is opened (a FIFO would block), hashed or copied into the store."""
    try:
        st = os.stat(full)
    except FileNotFoundError:
        return "file not found"
    except OSError as e:
        return f"cannot be read ({e.strerror})"
    if not stat.S_ISREG(st.st_mode):
        return f"is {what_is(st.st_mode)}, not a file"
    cap = input_cap(field)
    if st.st_size > cap:
        return (f"is {st.st_size / 1e6:.1f} MB, over the limit of {cap / 1e6:.1f} MB for a {field} file "
                "(SPINUP_MAX_INPUT_BYTES raises it)")
    return None


def _nesting(text: str) -> int:
    """Return how deep arrays and inline tables nest in TOML `text` (strings and comments skipped)."""
    depth = deepest = 0
    for m in re.finditer(r"[\[\]{}]", _TOML_SKIP.sub("", text)):
        depth += 1 if m.group() in "[{" else -1
        deepest = max(deepest, depth)
    return deepest


def read_toml(path: Path, what: str = "a TOML job file") -> dict[str, Any]:
    """Parse the TOML file at `path` once its kind, size and nesting are within bounds (JobError otherwise)."""
    problem = check_source(path, "job")
    cap = _limit("SPINUP_MAX_JOB_BYTES", MAX_JOB_BYTES)
    if problem == "file not found":
        raise JobError(f"{shown(str(path))}: job file not found")
    if problem is None and path.stat().st_size > cap:
        problem = f"is {path.stat().st_size / 1e6:.1f} MB, over the limit of {cap / 1e6:.1f} MB (SPINUP_MAX_JOB_BYTES)"
    if problem is not None:
        raise JobError(f"{shown(str(path))}: {problem}; expected {what}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise JobError(f"{shown(str(path))}: not a text file; expected {what}") from None
    except OSError as e:
        raise JobError(f"{shown(str(path))}: cannot be read ({e.strerror}); expected {what}") from None
    if (deep := _nesting(text)) > MAX_JOB_DEPTH:
        raise JobError(f"{shown(str(path))}: arrays or tables nested {deep} deep, over the limit of {MAX_JOB_DEPTH}; "
                       f"expected {what}")
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise JobError(f"{shown(str(path))}: malformed TOML: {shown(str(e))}") from None
    except RecursionError:  # a nesting the scan above did not see: still one line, never a traceback
        raise JobError(f"{shown(str(path))}: nested too deep; expected {what}") from None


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
    azimuth: float = Field(0.0, ge=-360.0, le=360.0, description="rotation about the up axis from the front view, degrees")
    elevation: float = Field(0.0, ge=-89.0, le=89.0, description="angle above the horizon, degrees")
    orbit: bool = Field(False, description="turn a full circle of azimuth over the clip (turntable)")


class Job(_Strict):
    workflow: str = Field("workflows.drawing_spinup", description="module whose build(job) wires the tasks")
    preset: str = Field("default", description="named parameter set from the workflow's presets")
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
        try:
            return get_task(task).params(**merged)
        except ValidationError as e:  # a value the workflow derived from the job (a camera's azimuth, say)
            raise _fail(self.path, e, f"params.{task}.") from None


def workflow(job: Job) -> Workflow:
    """Import the job's workflow, register its task catalog once per process and return its `Workflow`."""
    return _workflow(job.workflow)


def presets(job: Job) -> dict[str, Any]:
    """Return the named parameter sets the job's workflow offers (at least "default")."""
    return _workflow(job.workflow).all_presets()


def workflow_source(name: str) -> str | None:
    """Return the module to import for workflow `name`, or None when it is not a workflow: a job file is
    data and never chooses code. A workflow is a module of the project's `workflows` package, an entry
    point of group "spinup.workflows" (by name or module), or a module the operator lists in
    $SPINUP_WORKFLOWS (comma-separated: tests, a workflow under development)."""
    from importlib.metadata import entry_points

    if not isinstance(name, str) or re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*(\.[A-Za-z_][A-Za-z0-9_]*)*", name) is None:
        return None
    if name.startswith("workflows.") and not name.split(".")[-1].startswith("_"):
        return name
    for ep in entry_points(group="spinup.workflows"):
        if name in (ep.name, ep.value):
            return ep.value
    listed = {m.strip() for m in os.environ.get("SPINUP_WORKFLOWS", "").split(",")}
    return name if name in listed else None


@functools.cache
def _workflow(name: str) -> Workflow:
    """Import workflow `name`, check it offers a `WORKFLOW` and register its catalog, once per process."""
    import importlib

    source = workflow_source(name)
    if source is None:
        raise JobError(f"key 'workflow': {shown(name)!r} is not a workflow; expected a module of the workflows "
                       "package (such as workflows.drawing_spinup), an entry point of group spinup.workflows, or a "
                       "module listed in $SPINUP_WORKFLOWS")
    module = importlib.import_module(source)
    wf = getattr(module, "WORKFLOW", None)
    if not isinstance(wf, Workflow):
        raise JobError(f"key 'workflow': module {shown(source)!r} has no WORKFLOW; expected "
                       "WORKFLOW = spinup.workflow.Workflow(build, tasks=..., presets=...) at module level")
    register_catalog(dict(wf.tasks))
    return wf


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
    seen_s = "" if e["type"] == "missing" or isinstance(seen, dict) else f" (saw {shown(seen)})"
    # lower-case the first letter only: the rest may quote a pattern ("[A-Za-z0-9]"), which must stay as it is
    msg = "unknown key" if e["type"] == "extra_forbidden" else e["msg"][:1].lower() + e["msg"][1:]
    return JobError(f"{shown(str(path))}: key {shown(key)!r}: {shown(msg, 300)}{seen_s}")


def load_job(path: Path | str) -> Job:
    """Parse and validate a job file; errors name the file, the key and what was expected."""
    path = Path(path)
    raw = read_toml(path)
    try:
        job = Job.model_validate({**raw, "path": path.absolute()})
    except ValidationError as e:
        raise _fail(path, e) from None
    return _check(job, path)


def _check(job: Job, path: Path) -> Job:
    try:
        workflow(job)
    except JobError as e:
        raise JobError(f"{shown(str(path))}: {e}") from None
    except ImportError as e:
        raise JobError(f"{shown(str(path))}: key 'workflow': cannot import {shown(job.workflow)!r} ({shown(str(e))})") from None
    if job.preset not in presets(job):
        raise JobError(f"{shown(str(path))}: key 'preset': unknown preset {shown(job.preset)!r}; expected one of {', '.join(presets(job))}")
    base = path.absolute().parent
    kinds = workflow(job).input_kinds
    resolved: dict[str, Any] = {}
    for group in ("characters", "motions", "cameras"):
        items = getattr(job, group)
        names = [i.name for i in items]
        dup = next((n for n in names if names.count(n) > 1), None)
        if dup:
            raise JobError(f"{shown(str(path))}: key {group!r}: name {dup!r} appears twice; expected unique names")
        fixed = []
        for i, item in enumerate(items):
            if group == "characters" and item.name in RESERVED:
                raise JobError(f"{shown(str(path))}: key 'characters[{i}].name': {item.name!r} is reserved; choose another name")
            updates = {}
            for field in ("drawing", "mask", "joints", "bvh", "mapping", "retarget", "shape"):
                p = getattr(item, field, None)
                if p is None:
                    continue
                full = (base / p).resolve()
                if (problem := check_source(full, field)) is not None:
                    raise JobError(f"{shown(str(path))}: key '{group}[{i}].{field}': {shown(str(full))} {problem}"
                                   if problem != "file not found" else
                                   f"{shown(str(path))}: key '{group}[{i}].{field}': file not found: {shown(str(full))}")
                if field in kinds and (seen := sniff(full, kinds[field])) is not None:
                    raise JobError(f"{shown(str(path))}: key '{group}[{i}].{field}': {shown(str(full))} is {seen}; "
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
                raise JobError(f"{shown(str(path))}: key {shown(where + '.' + task)!r}: unknown task {shown(task)!r}") from None
            if not isinstance(fields, dict):
                raise JobError(f"{shown(str(path))}: key {shown(where + '.' + task)!r}: expected a table of parameters")
            try:
                model(**{**_preset(job, task), **job.params.get(task, {}), **fields})
            except ValidationError as e:
                raise _fail(path, e, f"{where}.{task}.") from None


def _preset(job: Job, task: str) -> dict[str, Any]:
    return presets(job)[job.preset].get(task, {})
