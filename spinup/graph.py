"""The task DAG a workflow builds: source files, task nodes, and named targets over them."""

from __future__ import annotations

import difflib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

from spinup.errors import UsageError, WorkflowError
from spinup.task import CATALOG, REGISTRY, Params, get_task


@dataclass(frozen=True)
class Source:
    """A user file a task reads; `role` names where it came from (e.g. "characters[0].drawing")."""

    path: Path
    role: str


@dataclass(eq=False)
class Node:
    """One task invocation: which task, for which target, with which params and inputs."""

    task: str
    target: str
    params: Params
    inputs: dict[str, Source | Node | list[Node] | None]  # a list arrives as <name>/0, <name>/1, ...

    @property
    def id(self) -> str:
        return f"{self.target}:{self.task}"

    def upstream(self) -> list[Node]:
        out: list[Node] = []
        for v in self.inputs.values():
            out.extend(v if isinstance(v, list) else [v] if isinstance(v, Node) else [])
        return out


@dataclass
class Graph:
    """Nodes by id plus targets: a target name -> the nodes it asks for (their upstream comes along)."""

    nodes: dict[str, Node] = field(default_factory=dict)
    targets: dict[str, list[Node]] = field(default_factory=dict)

    def add(self, task: str, target: str, params: Params, **inputs: Source | Node | list[Node] | None) -> Node:
        """Add a node (once per target and task) and return it; the input names must be the task's own."""
        check_inputs(task, inputs)
        node = Node(task, target, params, inputs)
        if node.id in self.nodes:
            raise WorkflowError(f"task {task} added twice for target {target}")
        self.nodes[node.id] = node
        return node

    def target(self, name: str, nodes: Iterable[Node]) -> None:
        """Name a target that asks for `nodes`."""
        self.targets.setdefault(name, []).extend(nodes)

    def select(self, names: Iterable[str] = (), until: str | None = None) -> list[Node]:
        """Return the nodes the targets need in dependency order; `until` ends each chain at that task."""
        names = list(names) or list(self.targets)
        unknown = [n for n in names if n not in self.targets]
        if unknown:
            raise UsageError(f"unknown target {unknown[0]!r}; expected CHAR, CHAR/MOTION or CHAR/MOTION/CAMERA "
                             f"from the job (e.g. {', '.join(list(self.targets)[:4])})")
        if until is not None and until not in {n.task for n in self.nodes.values()}:
            raise UsageError(f"--until {until!r} is not a task of this workflow; expected one of "
                             f"{', '.join(sorted({n.task for n in self.nodes.values()}))}")
        order: list[Node] = []
        seen: set[str] = set()

        def visit(n: Node) -> None:
            if n.id in seen:
                return
            seen.add(n.id)
            for u in n.upstream():
                visit(u)
            order.append(n)

        for name in names:
            wanted = self.targets[name]
            if until is not None:
                closure = _closure(wanted)
                wanted = [n for n in closure if n.task == until]
            for n in wanted:
                visit(n)
        return order


def check_inputs(task: str, inputs: Mapping[str, object]) -> None:
    """Fail when `inputs` names an input `task` does not declare, or leaves out one it requires."""
    if task not in REGISTRY and task not in CATALOG:
        near = difflib.get_close_matches(task, sorted({*REGISTRY, *CATALOG}), n=3)
        raise WorkflowError(f"Graph.add: unknown task {task!r}; expected a catalogued task"
                            + (f" such as {', '.join(near)}" if near else ""))
    tdef = get_task(task)
    unknown = sorted(set(inputs) - set(tdef.all_inputs))
    missing = [n for n in tdef.inputs if n not in inputs]
    if unknown or missing:
        given = ", ".join(sorted(inputs)) or "none"
        expected = ", ".join([*tdef.inputs, *(f"{n} (optional)" for n in tdef.optional)]) or "none"
        raise WorkflowError(f"Graph.add({task!r}): inputs given: {given}; expected: {expected}")


def _closure(nodes: Iterable[Node]) -> list[Node]:
    out: dict[str, Node] = {}
    stack = list(nodes)
    while stack:
        n = stack.pop()
        if n.id not in out:
            out[n.id] = n
            stack.extend(n.upstream())
    return list(out.values())
