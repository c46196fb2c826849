"""Find a module's source without importing it, and keep its parsed units (spinup/code_parse.py).

Parsing is most of a fingerprint's cost, so each module's units are kept in memory for the process
and on disk beside its bytecode (``__pycache__/<module>.<python>.spinup-units.json``, where Python
would put the .pyc, written unless bytecode writing is off). An entry is used only when its key
matches: the module's name and bytes, the Python version and the source of code_parse.py itself,
so an edit of a module or of the parser re-parses.
"""

from __future__ import annotations

import importlib.util
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import Any

import xxhash

from spinup import code_parse
from spinup.code_parse import Bind, ModuleCode, Unit, parse_module

_PARSED: dict[str, tuple[str, ModuleCode]] = {}  # "module\0path" -> (cache key, parsed)
# Entries are trusted only from this parser and this reader: the source of code_parse.py and of this file.
_PARSER = xxhash.xxh3_128_hexdigest(Path(code_parse.__file__).read_bytes() + Path(__file__).read_bytes()
                                    + sys.implementation.cache_tag.encode())


def module_file(modname: str) -> Path | None:
    """Return the source file of module `modname` without importing it (None if it is no module).

    Found from the top-level package's search locations as the import system would find it (a package
    directory before a module file), never from ``sys.modules``: what is already imported must not
    change the answer."""
    top, *rest = modname.split(".")
    try:
        spec = importlib.util.find_spec(top)  # the imported package's spec once it is imported
    except (ImportError, ValueError):
        return None
    if spec is None:
        return None
    if not rest:
        path = Path(spec.origin) if spec.origin else None
    else:
        path = None
        for root in spec.submodule_search_locations or ():
            base = Path(root).joinpath(*rest)
            path = next((c for c in (base / "__init__.py", base.with_name(base.name + ".py")) if c.is_file()), None)
            if path is not None:
                break
    return path if path is not None and path.suffix == ".py" and path.is_file() else None


def load_code(modname: str) -> ModuleCode | None:
    """Return the parsed module (parsed again only when its bytes changed), or None if it has no source."""
    path = module_file(modname)
    if path is None:
        return None
    data = path.read_bytes()
    key = xxhash.xxh3_128_hexdigest(b"\0".join([_PARSER.encode(), modname.encode(), path.name.encode(), data]))
    hit = _PARSED.get(f"{modname}\0{path}")
    if hit is None or hit[0] != key:
        mc = _read(path, key)
        if mc is None:
            mc = parse_module(modname, path, data.decode("utf-8"))
            _write(path, key, mc)
        hit = _PARSED[f"{modname}\0{path}"] = key, mc
    return hit[1]


def cache_path(path: Path) -> Path:
    """Where the parsed units of source file `path` are kept (beside its .pyc)."""
    return Path(importlib.util.cache_from_source(str(path))).with_suffix(".spinup-units.json")


def _read(path: Path, key: str) -> ModuleCode | None:
    try:
        doc = json.loads(cache_path(path).read_bytes())
        return _module(doc["module"]) if doc.get("key") == key else None
    except (OSError, ValueError, KeyError, TypeError, NotImplementedError):
        return None  # absent, unreadable, for other bytes or another parser: parse again


def _write(path: Path, key: str, mc: ModuleCode) -> None:
    if sys.dont_write_bytecode:
        return
    try:
        dest = cache_path(path)
        dest.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=dest.parent, prefix=".units-")
        with os.fdopen(fd, "w") as f:
            json.dump({"key": key, "module": _module_doc(mc)}, f, separators=(",", ":"))
        os.replace(tmp, dest)
    except (OSError, NotImplementedError):
        pass  # a read-only tree: the in-memory cache still serves this process


def _unit_doc(u: Unit) -> list[Any]:
    return [u.name, u.kind, u.local, sorted(u.refs), {k: [[b.module, b.attr] for b in v] for k, v in u.binds.items()},
            [list(d) for d in u.dynamic], list(u.stars), sorted(u.runs), sorted(u.bases), u.hooks]


def _unit(doc: list[Any]) -> Unit:
    name, kind, local, refs, binds, dynamic, stars, runs, bases, hooks = doc
    return Unit(name, kind, local, frozenset(refs), {k: [Bind(m, a) for m, a in v] for k, v in binds.items()},
                tuple(tuple(d) for d in dynamic), tuple(stars), frozenset(runs), frozenset(bases), hooks)


def _module_doc(mc: ModuleCode) -> dict[str, Any]:
    index = {id(u): i for i, u in enumerate(mc.stmts)}
    return {"name": mc.name, "rel": mc.rel, "defs": [_unit_doc(u) for u in mc.defs.values()],
            "stmts": [_unit_doc(u) for u in mc.stmts], "consts": {k: [index[id(u)] for u in v] for k, v in mc.consts.items()},
            "binds": {k: [[b.module, b.attr] for b in v] for k, v in mc.binds.items()}, "stars": list(mc.stars)}


def _module(doc: dict[str, Any]) -> ModuleCode:
    stmts = [_unit(u) for u in doc["stmts"]]
    defs = {u.name: u for u in map(_unit, doc["defs"])}
    return ModuleCode(doc["name"], doc["rel"], defs, stmts, {k: [stmts[i] for i in v] for k, v in doc["consts"].items()},
                      {k: [Bind(m, a) for m, a in v] for k, v in doc["binds"].items()}, tuple(doc["stars"]))
