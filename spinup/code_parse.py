"""Split a Python module into units (top-level definitions and statements) and digest each one.

A unit's digest covers its kind, its name and its AST without docstrings, comments, layout, line
numbers or plain imports: an import's effect is the names it binds, which the fingerprint
(spinup/fingerprint.py) records where they are used. spinup/code_cache.py finds and caches them.
"""

from __future__ import annotations

import ast
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import xxhash

_SELF_DYNAMIC = {"globals", "eval", "exec"}
_REFLECT = {"getattr", "setattr", "hasattr", "delattr"}
_DEFS = (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)
_STMT_LISTS = {"body", "orelse", "finalbody"}


@dataclass(frozen=True)
class Bind:
    """What one import binds a name to: a module, or an attribute of one (absolute names)."""

    module: str
    attr: str | None = None


@dataclass
class Unit:
    """One top-level definition or statement, parsed once: its own digest and the names it uses."""

    name: str
    kind: str  # "def" | "stmt"
    local: str  # digest of kind, name and normalised AST
    refs: frozenset[str]  # names and dotted chains (``raster.write_png``) it uses
    binds: dict[str, list[Bind]]  # names its own imports bind (function-local imports)
    dynamic: tuple[tuple[str, str], ...]  # ("self" | "reflect" | "import", detail)
    stars: tuple[str, ...]  # modules it star-imports
    runs: frozenset[str] = frozenset()  # root names of what its definition calls on import (decorators, ...)
    bases: frozenset[str] = frozenset()  # its base classes, as written
    hooks: bool = False  # a class defining __init_subclass__: subclassing it runs its code


@dataclass
class ModuleCode:
    """A parsed module: its definitions, its other top-level statements and its top-level imports."""

    name: str
    rel: str  # display path, e.g. tasks/common/raster.py
    defs: dict[str, Unit]
    stmts: list[Unit]
    consts: dict[str, list[Unit]]  # top-level names other statements assign
    binds: dict[str, list[Bind]]
    stars: tuple[str, ...]


def digest(*parts: str) -> str:
    """Return the xxh3-128 hex digest of `parts` joined by NUL (reprs and names never contain one)."""
    return xxhash.xxh3_128_hexdigest("\0".join(parts).encode())


def dotted(node: ast.AST) -> str | None:
    """Return "a.b.c" for an attribute chain rooted at a name, else None."""
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    return ".".join([node.id, *reversed(parts)])


def _absolute(pkg: str, module: str | None, level: int) -> str:
    """Resolve a (possibly relative) import's module against the importing module's package."""
    if level == 0:
        return module or ""
    base = pkg.rsplit(".", level - 1)[0] if level > 1 else pkg
    return f"{base}.{module}" if module else base


def _import_binds(node: ast.Import | ast.ImportFrom, pkg: str) -> tuple[list[tuple[str, Bind]], list[str]]:
    """Return ([(bound name, Bind)], [star-imported modules]) of one import statement."""
    if isinstance(node, ast.Import):
        out = []
        for a in node.names:
            top = a.name.split(".")[0]
            out.append((a.asname, Bind(a.name)) if a.asname else (top, Bind(top)))
            if not a.asname and a.name != top:  # `import a.b.c` binds `a` and runs a.b.c: a name no code can use
                out.append((f"<import {a.name}>", Bind(a.name)))
        return out, []
    mod = _absolute(pkg, node.module, node.level)
    if node.names[0].name == "*":
        return [], [mod]
    return [(a.asname or a.name, Bind(mod, a.name)) for a in node.names], []


@dataclass
class _Scan:
    """What one walk over a unit collects: the names it uses, its imports, its dynamic lookups."""

    pkg: str
    refs: set[str] = field(default_factory=set)
    binds: dict[str, list[Bind]] = field(default_factory=lambda: defaultdict(list))
    stars: list[str] = field(default_factory=list)
    dynamic: list[tuple[str, str]] = field(default_factory=list)
    inner: set[int] = field(default_factory=set)  # ids of the links inside a chain already recorded

    def node(self, n: ast.AST) -> None:
        """Record what one node uses or binds (most kinds of node need nothing)."""
        handle = _HANDLERS.get(type(n))
        if handle is not None:
            handle(self, n)

    def name(self, n: ast.Name) -> None:
        if id(n) not in self.inner:
            self.refs.add(n.id)

    def imports(self, n: ast.Import | ast.ImportFrom) -> None:
        found, stars = _import_binds(n, self.pkg)
        for name, b in found:
            self.binds[name].append(b)
        self.stars.extend(stars)

    def attribute(self, n: ast.Attribute) -> None:
        if id(n) in self.inner:
            return
        chain = self.whole_chain(n)
        if chain is None:
            return
        self.refs.add(chain)
        if ".__dict__" in chain:
            self.dynamic.append(("reflect", chain.split(".__dict__")[0]))
        if chain.startswith("sys.modules"):
            self.dynamic.append(("self", "sys.modules"))

    def whole_chain(self, n: ast.AST) -> str | None:
        """Return the dotted chain `n` spells and mark its inner links, so only whole chains are refs."""
        chain = dotted(n)
        if chain is not None:
            while isinstance(n, ast.Attribute):
                n = n.value
                self.inner.add(id(n))
        return chain

    def call(self, n: ast.Call) -> None:
        fn = dotted(n.func) or ""
        lit = n.args[1].value if len(n.args) > 1 and isinstance(n.args[1], ast.Constant) else None
        if fn in _SELF_DYNAMIC or (fn == "vars" and not n.args):
            self.dynamic.append(("self", f"{fn}()"))
        elif (fn in _REFLECT or fn == "vars") and n.args and (target := dotted(n.args[0])):
            if isinstance(lit, str):  # getattr(raster, "write_png") is raster.write_png
                self.refs.add(f"{target}.{lit}")
                self.whole_chain(n.args[0])
                self.inner.add(id(n.args[0]))
            else:
                self.dynamic.append(("reflect", target))
        elif fn == "__import__" or fn.endswith("import_module"):
            arg = n.args[0] if n.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str) and not n.keywords:
                self.dynamic.append(("import", arg.value))
            else:
                self.dynamic.append(("self", "an import of a computed name"))

    def annotation(self, ann: ast.AST | None) -> None:
        """Follow names inside string annotations too (pydantic and dataclasses evaluate them).

        Each string is parsed into a tree of its own and scanned by a scan of its own, while that tree
        is alive: `inner` holds ids, and an id of a freed node is reused by later nodes, so ids of one
        string's nodes must never be looked up for another's (a name would be dropped or not by where
        the allocator put it, and the digest would differ between processes)."""
        for n in ast.walk(ann) if ann is not None else ():
            if isinstance(n, ast.Constant) and isinstance(n.value, str):
                try:
                    tree = ast.parse(n.value, mode="eval")
                except SyntaxError:
                    continue
                sub = _Scan(self.pkg)
                for node in ast.walk(tree):
                    sub.node(node)
                self.refs |= sub.refs
                self.dynamic.extend(sub.dynamic)


_HANDLERS: dict[type, Callable[[_Scan, Any], None]] = {ast.Name: _Scan.name, ast.Attribute: _Scan.attribute, ast.Call: _Scan.call,
             ast.Import: _Scan.imports, ast.ImportFrom: _Scan.imports,
             ast.arg: lambda scan, n: scan.annotation(n.annotation),
             ast.AnnAssign: lambda scan, n: scan.annotation(n.annotation),
             ast.FunctionDef: lambda scan, n: scan.annotation(n.returns),
             ast.AsyncFunctionDef: lambda scan, n: scan.annotation(n.returns)}


def _plain_import(s: ast.AST) -> bool:
    """True for an import whose effect is only the names it binds (not `__future__`, not `*`)."""
    if isinstance(s, ast.Import):
        return True
    return isinstance(s, ast.ImportFrom) and s.module != "__future__" and s.names[0].name != "*"


def _is_doc(stmt: ast.stmt) -> bool:
    return isinstance(stmt, ast.Expr) and isinstance(stmt.value, ast.Constant) and isinstance(stmt.value.value, str)


def _serial(node: object, scan: _Scan, out: list[str]) -> None:
    """Scan `node` and write its AST without positions, docstrings or plain imports (one pass)."""
    if isinstance(node, ast.AST):
        scan.node(node)
        out.append(type(node).__name__)
        for f in node._fields:
            value = getattr(node, f, None)
            if f in _STMT_LISTS and isinstance(value, list):
                value = _strip(node, f, value, scan)
            _serial(value, scan, out)
        out.append(")")
    elif isinstance(node, list):
        out.append("[")
        for x in node:
            _serial(x, scan, out)
        out.append("]")
    else:
        out.append(repr(node))  # a constant or an identifier: quoted, so never a type name or bracket


def _strip(node: ast.AST, fname: str, body: list, scan: _Scan) -> list:
    """Drop a definition's docstring and the plain imports of a statement list (scanning them first)."""
    if fname == "body" and isinstance(node, _DEFS) and body and _is_doc(body[0]):
        body = body[1:]
    kept = []
    for s in body:
        if _plain_import(s):
            scan.node(s)
        else:
            kept.append(s)
    return kept


def _unit(node: ast.stmt, name: str, kind: str, pkg: str) -> Unit:
    """Scan, normalise and digest one top-level statement."""
    scan = _Scan(pkg)
    out: list[str] = []
    _serial(node, scan, out)
    bases = frozenset(c for b in getattr(node, "bases", ()) if (c := dotted(b)))
    hooks = isinstance(node, ast.ClassDef) and any(
        isinstance(b, ast.FunctionDef) and b.name == "__init_subclass__" for b in node.body)
    runs = frozenset(_definition_calls(node)) if isinstance(node, _DEFS) else frozenset()
    return Unit(name, kind, digest(kind, name, *out), frozenset(scan.refs), dict(scan.binds),
                tuple(scan.dynamic), tuple(scan.stars), runs, bases, hooks)


def _definition_calls(node: ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef) -> set[str]:
    """Root names of what a def or class statement calls as it runs (on import): its decorators and
    metaclass, and any call in its decorators' arguments, default values, bases or a class's own body."""
    roots = {dotted(d.func if isinstance(d, ast.Call) else d) for d in node.decorator_list}
    parts: list[ast.AST] = list(node.decorator_list)
    if isinstance(node, ast.ClassDef):
        roots |= {dotted(k.value) for k in node.keywords if k.arg == "metaclass"}
        parts += [*node.bases, *node.keywords]
        for stmt in node.body:
            if isinstance(stmt, _DEFS):
                roots |= _definition_calls(stmt)
            else:
                parts.append(stmt)
    else:
        parts += [*node.args.defaults, *(d for d in node.args.kw_defaults if d is not None)]
    roots |= {dotted(n.func) for p in parts for n in ast.walk(p) if isinstance(n, ast.Call)}
    return {r.split(".")[0] for r in roots if r}


_SCOPES = (*_DEFS, ast.Lambda, ast.ListComp, ast.SetComp, ast.DictComp, ast.GeneratorExp)


def _assigned(node: ast.AST, out: list[str] | None = None) -> list[str]:
    """Names a top-level statement binds at module level (targets, nested definitions), in order."""
    out = [] if out is None else out
    for n in ast.iter_child_nodes(node):
        if isinstance(n, ast.Name) and isinstance(n.ctx, ast.Store) and n.id not in out:
            out.append(n.id)
        elif isinstance(n, _DEFS) and n.name not in out:
            out.append(n.name)
        if not isinstance(n, _SCOPES):  # names bound inside a function or comprehension stay there
            _assigned(n, out)
    return out


def _label(node: ast.stmt) -> str:
    """Name a top-level statement that binds no name: <__future__>, <import *>, <if>, <expr>, ..."""
    if isinstance(node, ast.ImportFrom):
        return "<__future__>" if node.module == "__future__" else "<import *>"
    return f"<{type(node).__name__.lower()}>"


def parse_module(name: str, path: Path, source: str) -> ModuleCode:
    """Split a module's source into units; `name` is its dotted name."""
    pkg = name if path.name == "__init__.py" else name.rpartition(".")[0]
    rel = name.replace(".", "/") + ("/__init__.py" if path.name == "__init__.py" else ".py")
    body = ast.parse(source, str(path)).body
    defs: dict[str, Unit] = {}
    stmts: list[Unit] = []
    consts: dict[str, list[Unit]] = defaultdict(list)
    binds: dict[str, list[Bind]] = defaultdict(list)
    stars: list[str] = []
    for node in body[1:] if body and _is_doc(body[0]) else body:
        for sub in ast.walk(node) if not isinstance(node, _DEFS) else ():
            if isinstance(sub, (ast.Import, ast.ImportFrom)):
                found, star = _import_binds(sub, pkg)
                for n, b in found:
                    binds[n].append(b)
                stars.extend(star)
        if isinstance(node, _DEFS):
            u = _unit(node, node.name, "def", pkg)
            if node.name in defs:
                stmts.append(u)  # a redefinition: counted whenever the module is, to be safe
            else:
                defs[node.name] = u
            continue
        if _plain_import(node):
            continue  # its bindings are recorded where they are used
        names = _assigned(node)
        u = _unit(node, ",".join(names) or _label(node), "stmt", pkg)
        stmts.append(u)
        for n in names:
            consts[n].append(u)
    return ModuleCode(name, rel, defs, stmts, dict(consts), dict(binds), tuple(stars))
