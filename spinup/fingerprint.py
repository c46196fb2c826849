"""Fingerprint the code a task can run: digests of the definitions it reaches, not of whole files.

Units (spinup/code_parse.py) are a module's top-level definitions and statements, digested without
docstrings, comments or layout. The walk starts at the task function and follows the names reached
code uses (``write_png``, ``raster.write_png``, a decorator, a default value, a base class, an
annotation) through imports, top-level and function-local alike, into the hashed packages only. A
module that reached code imports is *loaded*: its top-level statements count, and so does every
definition whose statement runs project code on import (a registering decorator, say). Where
names cannot be followed (``globals()``, ``eval``, ``getattr`` on a project module with a computed
name, ``import *``, a computed import, a module passed as a value, an unknown attribute) the whole
module counts, and the fingerprint lists why in ``fallbacks``.

A unit's digest names what its names resolve to by name and content, never by module, so moving a
function to another module leaves every key alone. See docs/engine.md, "Code fingerprints".
"""

from __future__ import annotations

from dataclasses import dataclass, field

from spinup.code_cache import load_code
from spinup.code_parse import Bind, ModuleCode, Unit, digest
from spinup.errors import SpinupError


@dataclass
class Fingerprint:
    """A task's code version, the digest of each unit it reaches, the modules it loads, and the fallbacks."""

    version: str
    units: dict[str, str]  # "tasks/common/raster.py:write_png" -> digest (16 hex)
    modules: frozenset[str]
    fallbacks: tuple[str, ...] = ()


@dataclass
class _Walk:
    """Follow a task's code from its function through the hashed packages."""

    root: str
    packages: tuple[str, ...]
    loaded: dict[str, ModuleCode] = field(default_factory=dict)
    reached: dict[int, tuple[ModuleCode, Unit]] = field(default_factory=dict)
    todo: list[tuple[ModuleCode, Unit]] = field(default_factory=list)
    whole_done: set[str] = field(default_factory=set)
    fallbacks: list[str] = field(default_factory=list)

    def hashed(self, modname: str) -> bool:
        """True for the task's own module and modules of the hashed packages."""
        return modname == self.root or any(modname == p or modname.startswith(p + ".") for p in self.packages)

    def load(self, modname: str) -> ModuleCode | None:
        """Count module `modname` as imported: its top-level statements and registered definitions run."""
        if modname in self.loaded or not self.hashed(modname):
            return self.loaded.get(modname)
        mc = load_code(modname)
        if mc is None:
            return None
        self.loaded[modname] = mc
        for u in mc.stmts:
            self.reach(mc, u)
        for u in mc.defs.values():
            if self.registers(mc, u):
                self.reach(mc, u)
        for bs in mc.binds.values():
            for b in bs:
                self.load_bind(b)
        for star in mc.stars:
            self.whole(star, f"star-imported by {mc.rel}")
        return mc

    def is_project_name(self, mc: ModuleCode, name: str) -> bool:
        """True when `name` in `mc` is the project's: defined there, or imported from a hashed module."""
        return name in mc.defs or name in mc.consts or any(self.hashed(b.module) for b in mc.binds.get(name, ()))

    def registers(self, mc: ModuleCode, u: Unit, depth: int = 0) -> bool:
        """True when defining `u` runs project code, which may record it somewhere (a registry): a project
        decorator or metaclass, a project call in a default value or a base, a project base class's
        __init_subclass__."""
        if any(self.is_project_name(mc, d) for d in u.runs):
            return True
        for base in sorted(u.bases) if depth < 16 else ():  # sorted: peeking loads modules, and it stops at a hit
            hit = self.peek(mc, base)
            if hit is not None and (hit[1].hooks or self.registers(hit[0], hit[1], depth + 1)):
                return True
        return False

    def peek(self, mc: ModuleCode, chain: str, depth: int = 0) -> tuple[ModuleCode, Unit] | None:
        """Find the project definition `chain` names in `mc` without counting it as reached."""
        head, _, rest = chain.partition(".")
        if not rest and head in mc.defs:
            return mc, mc.defs[head]
        for b in mc.binds.get(head, ()) if depth < 16 else ():
            target = self.load(b.module) if self.hashed(b.module) else None
            name = ".".join(x for x in (b.attr, rest) if x)
            if target is not None and name:
                hit = self.peek(target, name, depth + 1)
                if hit is not None:
                    return hit
        sub = self.load(f"{mc.name}.{head}") if rest and head not in mc.binds and depth < 16 else None
        return self.peek(sub, rest, depth + 1) if sub is not None else None

    def load_bind(self, b: Bind) -> None:
        """Load what an import statement runs: its module, and a submodule it names."""
        mc = self.load(b.module)
        if mc is not None and b.attr and not (b.attr in mc.defs or b.attr in mc.binds or b.attr in mc.consts):
            self.load(f"{b.module}.{b.attr}")  # `from package import submodule`

    def reach(self, mc: ModuleCode, u: Unit) -> None:
        """Count `u` (once) and queue it, so the names it uses are followed."""
        if id(u) not in self.reached:
            self.reached[id(u)] = (mc, u)
            self.todo.append((mc, u))

    def whole(self, modname: str, why: str) -> None:
        """Count every definition of `modname` (where names cannot be followed)."""
        mc = self.load(modname)
        if mc is None or modname in self.whole_done:
            return
        self.whole_done.add(modname)
        self.fallbacks.append(f"{mc.rel}: whole module ({why})")
        for u in mc.defs.values():
            self.reach(mc, u)
        for name, binds in sorted(mc.binds.items()):  # what it imported is reachable through it too
            for kind, target in (t for b in binds for t in self.resolve_bind(b)):
                if kind == "mod":
                    self.whole(target, f"imported as {name} by {mc.rel}, counted whole")

    def run(self, function: str) -> dict[int, list[str]]:
        """Walk from `function` of the root module; return {unit id: its resolved bindings}."""
        mc = self.load(self.root)
        if mc is None:
            raise SpinupError(f"cannot fingerprint {self.root}: no Python source found")
        if function in mc.defs:
            self.reach(mc, mc.defs[function])
        else:
            self.whole(self.root, f"task function {function} is not a top-level definition")
        bindings = {}
        while self.todo:
            mc, u = self.todo.pop()
            bindings[id(u)] = self.visit(mc, u)
        return bindings

    def visit(self, mc: ModuleCode, u: Unit) -> list[str]:
        """Follow what a reached unit imports and uses; return its "name=label" bindings."""
        for bs in u.binds.values():
            for b in bs:
                self.load_bind(b)
        for star in u.stars:
            self.whole(star, f"star-imported in {mc.rel}:{u.name}")
        for what, detail in u.dynamic:
            self.dynamic(mc, u, what, detail)
        out: list[str] = []
        for ref in sorted(u.refs):
            targets = self.resolve_chain(mc, u, ref)
            out.extend(f"{ref}={self.label(t)}" for t in targets)
            for kind, what in targets:
                if kind == "mod":  # a module handed around as a value: any of its names may be used
                    self.whole(what, f"used as a value in {mc.rel}:{u.name}")
        return sorted(set(out))

    def dynamic(self, mc: ModuleCode, u: Unit, what: str, detail: str) -> None:
        """Count whole the module a dynamic lookup may reach into."""
        if what == "self":
            self.whole(mc.name, f"{detail} in {u.name}")
        elif what == "import":
            if self.hashed(detail):
                self.whole(detail, f"imported by name in {mc.rel}:{u.name}")
        else:
            for kind, target in self.resolve_chain(mc, u, detail):
                if kind == "mod":
                    self.whole(target, f"attributes looked up by a computed name in {mc.rel}:{u.name}")

    def resolve_chain(self, mc: ModuleCode, u: Unit, ref: str) -> list[tuple[str, str]]:
        """Resolve "a.b.c" as used in `u`: the head by name, then attributes while they are modules."""
        head, *rest = ref.split(".")
        targets = self.resolve_name(mc, u, head)
        for part in rest:
            mods = [t for t in targets if t[0] == "mod"]
            if not mods:
                break
            targets = [r for _, m in mods for r in self.resolve_attr(m, part)]
        return targets

    def resolve_name(self, mc: ModuleCode, u: Unit, name: str) -> list[tuple[str, str]]:
        """Every target `name` may mean in `u`: its own imports, then the module's definitions, imports, constants."""
        out = [t for b in u.binds.get(name, ()) for t in self.resolve_bind(b)]
        if name in mc.defs:
            self.reach(mc, mc.defs[name])
            out.append(("def", f"{mc.name}:{name}"))
        out.extend(t for b in mc.binds.get(name, ()) for t in self.resolve_bind(b))
        if name in mc.consts:
            out.append(("const", f"{mc.name}:{name}"))
        return out

    def resolve_bind(self, b: Bind) -> list[tuple[str, str]]:
        """Resolve what one import binds: a third-party name, a project module, or a name inside one."""
        if not self.hashed(b.module):
            return [("ext", b.module + (f":{b.attr}" if b.attr else ""))]
        if self.load(b.module) is None:
            return [("ext", b.module + (f":{b.attr}" if b.attr else ""))]  # a hashed name with no source
        return [("mod", b.module)] if b.attr is None else self.resolve_attr(b.module, b.attr)

    def resolve_attr(self, modname: str, attr: str, depth: int = 0) -> list[tuple[str, str]]:
        """Resolve `modname`.`attr`: a definition, a constant, a re-export, a submodule, else the whole module."""
        mc = self.load(modname)
        if mc is None:
            return [("ext", f"{modname}:{attr}")]
        out: list[tuple[str, str]] = []
        if attr in mc.defs:
            self.reach(mc, mc.defs[attr])
            out.append(("def", f"{modname}:{attr}"))
        if attr in mc.consts:
            out.append(("const", f"{modname}:{attr}"))
        for b in mc.binds.get(attr, ()) if depth < 32 else ():
            out.extend(self.resolve_bind(b) if b.attr is None else
                       (self.resolve_attr(b.module, b.attr, depth + 1) if self.hashed(b.module) else
                        self.resolve_bind(b)))
        if not out and self.load(f"{modname}.{attr}") is not None:
            out.append(("mod", f"{modname}.{attr}"))
        if not out:
            self.whole(modname, f"no top-level name {attr} (used as {modname}.{attr})")
            out.append(("unknown", f"{modname}:{attr}"))
        return out

    def label(self, target: tuple[str, str]) -> str:
        """Name a resolved target by what it is, not where it lives (a module by its dotted name)."""
        kind, what = target
        if kind in ("def", "const"):
            mod, name = what.split(":")
            mc = self.loaded[mod]
            units = [mc.defs[name]] if kind == "def" else mc.consts[name]
            return f"{kind}:{name}:" + ",".join(sorted(x.local[:16] for x in units))
        return f"{kind}:{what}"


def fingerprint(module: str, function: str, packages: tuple[str, ...]) -> Fingerprint:
    """Fingerprint the code that `function` of `module` can run, following imports into `packages`."""
    walk = _Walk(module, packages)
    bindings = walk.run(function)
    digests: list[str] = []
    units: dict[str, str] = {}
    for key, (mc, u) in walk.reached.items():
        d = digest(u.local, *bindings[key])
        digests.append(d)
        name = f"{mc.rel}:{u.name}"
        n = 2
        while name in units:
            name, n = f"{mc.rel}:{u.name}#{n}", n + 1
        units[name] = d[:16]
    version = "ast:" + digest(*sorted(set(digests)))  # identical units (a `from __future__` line) count once
    return Fingerprint(version, dict(sorted(units.items())), frozenset(walk.loaded), tuple(walk.fallbacks))
