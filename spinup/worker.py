"""Run one task invocation inside an executor's worker and publish its outputs to the store.

``execute(spec)`` is the only function executors call. It never raises: it returns a result dict
(status "ran", "cached" or "failed"), so results cross process and network boundaries unchanged.
"""

from __future__ import annotations

import contextlib
import importlib
import os
import shutil
import socket
import sys
import threading
import time
import traceback
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from spinup.errors import CorruptObjectError, InputError, SpinupError, StaleInputError, TaskError, shown
from spinup.task import TaskContext, get_task
from store import Store

# One task at a time per process: stdout/stderr are redirected at the file-descriptor level
# (to catch output of C libraries such as Blender's), which is process-wide.
_FD_LOCK = threading.Lock()


@contextlib.contextmanager
def _capture(log_path: Path):
    """Send this process's stdout and stderr (fd 1 and 2) to `log_path` for the block."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = os.dup(1), os.dup(2)
    with open(log_path, "ab", buffering=0) as log:
        os.dup2(log.fileno(), 1)
        os.dup2(log.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            os.close(saved[0])
            os.close(saved[1])


def _stage_inputs(store: Store, spec: dict[str, Any], in_dir: Path) -> dict[str, Path | None]:
    """Ingest source files and lay out upstream trees; return the paths the task function gets."""
    paths: dict[str, Path | None] = {}
    for name, inp in spec["inputs"].items():
        if inp is None:
            paths[name] = None
        elif inp["kind"] == "file":
            digest = inp["digest"]
            # The user's file must still hash to the digest in the key: a stale stat-cache row (or an
            # edit during the build) is re-hashed and re-planned by the scheduler, never served.
            from store.objects import hash_file

            if hash_file(Path(inp["path"]))[0] != digest:
                raise StaleInputError(f"{inp['role']}: {inp['path']} no longer matches the digest its key was made with")
            # Every object handed to a task is re-hashed first (as materialize does for trees): an
            # ingested drawing that rotted in place is quarantined and ingested again from the user's file.
            if not store.objects.is_intact(digest, os.stat(inp["path"]).st_size) or not store.objects.verify(digest):
                store.objects.quarantine(digest)
                digest, _ = store.objects.put_file(Path(inp["path"]))
            if digest != inp["digest"]:
                raise StaleInputError(f"{inp['role']}: {inp['path']} changed while it was being copied")
            dest = in_dir / f"{name}{Path(inp['path']).suffix.lower()}"
            dest.parent.mkdir(parents=True, exist_ok=True)
            os.link(store.objects.path(digest), dest)
            paths[name] = dest
        else:
            dest = in_dir / name
            dest.mkdir(parents=True)
            trees = inp["entries"] if inp["kind"] == "trees" else [inp["entries"]]
            for i, entries in enumerate(trees):
                store.objects.materialize(entries, dest / str(i) if inp["kind"] == "trees" else dest)
            paths[name] = dest
    return paths


def _user_paths(msg: str, inputs: dict[str, Any], paths: dict[str, Path | None]) -> str:
    """Name the user's own files in a task's error, not the store paths the task was given."""
    for name, inp in inputs.items():
        if inp is None or inp["kind"] != "file":
            continue
        msg = msg.replace(str(paths[name]), inp["path"])
        if msg.startswith(f"{name}:"):
            rest = msg[len(name):]
            msg = inp["role"] + ("" if inp["path"] in rest else f" ({inp['path']})") + rest
    return msg


def _versions() -> dict[str, str]:
    return {"python": sys.version.split()[0]}


def execute(spec: dict[str, Any], emit: Callable[[dict[str, Any]], None] | None = None) -> dict[str, Any]:
    """Compute one task key unless another process already has; return the result dict."""
    store = Store(spec["store"])
    key = spec["key"]
    log_path = store.actions.log_path(key)
    with store.actions.lock(key):
        hit = store.actions.get(key)
        if hit is not None:
            return {"status": "cached", "key": key, "outputs": hit["outputs"], "seconds": hit["seconds"],
                    "log": str(log_path)}
        work = store.objects.tmp / f"run-{key[:12]}-{uuid.uuid4().hex[:8]}"
        out = work / "out"
        out.mkdir(parents=True)
        t0 = time.perf_counter()
        try:
            with _FD_LOCK:
                log_path.unlink(missing_ok=True)
                with _capture(log_path):
                    print(f"# {spec['task']} {spec['target']} key={key} pid={os.getpid()}", flush=True)
                    _run(store, spec, work, out, emit)
            seconds = time.perf_counter() - t0
            return _publish(store, spec, out, seconds, log_path)
        except Exception as e:  # noqa: BLE001 - every failure becomes a result, never a crash
            with open(log_path, "a") as f:
                traceback.print_exc(file=f)
            user = isinstance(e, SpinupError) and not isinstance(e, TaskError)
            msg = shown(str(e).splitlines()[0], 1000) if str(e) else type(e).__name__  # bounded, whatever it echoes
            # retry: an input was stale or corrupt (now quarantined); the scheduler re-plans the task once
            return {"status": "failed", "key": key, "error": msg, "error_type": type(e).__name__,
                    "user_error": user, "log": str(log_path), "seconds": time.perf_counter() - t0,
                    "retry": isinstance(e, (StaleInputError, CorruptObjectError))}
        finally:
            shutil.rmtree(work, ignore_errors=True)


def _run(store: Store, spec: dict[str, Any], work: Path, out: Path, emit) -> None:
    os.environ.update(spec.get("runtime", {}))  # settings that change no result (device, threads)
    importlib.import_module(spec["module"])
    tdef = get_task(spec["task"])
    params = tdef.params.model_validate(spec["params"])
    paths = _stage_inputs(store, spec, work / "in")
    ctx = TaskContext(out=out, task=spec["task"], target=spec["target"], emit=emit)
    try:
        tdef.fn(ctx, params, **paths)
    except InputError as e:
        raise InputError(_user_paths(str(e), spec["inputs"], paths)) from e
    missing = [o for o in tdef.outputs if not (out / o).is_file()]
    if missing:
        raise TaskError(f"task {spec['task']} did not write its declared output {missing[0]}")


def _publish(store: Store, spec: dict[str, Any], out: Path, seconds: float, log_path: Path) -> dict[str, Any]:
    manifest, entries = store.objects.put_tree(out)
    outputs = {"manifest": manifest, "manifest_size": store.objects.path(manifest).stat().st_size,
               "entries": entries}
    entry = {
        "key": spec["key"], "task": spec["task"], "target": spec["target"], "params": spec["params"],
        "code_version": spec["code_version"], "code_units": spec.get("code_units", {}), "libs": spec["libs"],
        "inputs": spec["input_digests"],
        "outputs": outputs, "seconds": round(seconds, 4), "log": str(log_path.relative_to(store.root)),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "host": socket.gethostname(), "runtime": _versions(),
    }
    store.actions.put(spec["key"], entry)  # last: the entry only exists once its objects do
    return {"status": "ran", "key": spec["key"], "outputs": outputs, "seconds": seconds, "log": str(log_path)}
