"""Resolve a task DAG against the store: compute keys, serve cache hits, submit the rest.

A node's key needs its inputs' digests, and an upstream node's digest is its output manifest, so
keys are computed in dependency order as results arrive. Because keys hash *contents*, a task
whose re-run produced identical bytes leaves its dependents' keys, and so their cache hits, intact
(early cut-off).
"""

from __future__ import annotations

import concurrent.futures as cf
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from spinup.graph import Node, Source
from spinup.keys import task_key
from spinup.task import code_units, code_version, get_task, library_versions
from store import Store

Event = dict[str, Any]


@dataclass
class Outcome:
    """What happened to one node in a run."""

    node: Node
    status: str  # ran | cached | failed | skipped | pending (dry run / upstream not built)
    key: str | None = None
    seconds: float = 0.0
    outputs: dict[str, Any] | None = None
    log: str | None = None
    error: str | None = None
    user_error: bool = False
    params: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, str | None] = field(default_factory=dict)


class Planner:
    """Compute node keys from params, code and input digests; look them up in the action cache."""

    def __init__(self, store: Store):
        self.store = store

    def key_of(self, node: Node, done: dict[str, Outcome]) -> tuple[str | None, dict[str, Any], dict[str, Any]]:
        """Return (key, input digests, params) of `node`; key is None while an upstream is unbuilt."""
        digests: dict[str, Any] = {}
        for name, inp in node.inputs.items():
            if isinstance(inp, list):
                ups = [done.get(u.id) for u in inp]
                manifests = [u.outputs["manifest"] for u in ups if u is not None and u.outputs is not None]
                if len(manifests) != len(ups):
                    return None, digests, {}
                digests[name] = manifests
            elif inp is None:
                digests[name] = None
            elif isinstance(inp, Source):
                digests[name] = self.store.stats.digest(inp.path)[0]
            else:
                up = done.get(inp.id)
                if up is None or up.outputs is None:
                    return None, digests, {}
                digests[name] = up.outputs["manifest"]
        tdef = get_task(node.task)
        params = node.params.model_dump(mode="json")
        return task_key(node.task, code_version(tdef), params, digests, library_versions(tdef)), digests, params

    def spec(self, node: Node, key: str, digests: dict[str, Any], params: dict[str, Any],
             done: dict[str, Outcome]) -> dict[str, Any]:
        """Return the self-contained description a worker needs to run `node`."""
        tdef = get_task(node.task)
        inputs: dict[str, Any] = {}
        for name, inp in node.inputs.items():
            if inp is None:
                inputs[name] = None
            elif isinstance(inp, Source):
                inputs[name] = {"kind": "file", "path": str(inp.path), "digest": digests[name], "role": inp.role}
            elif isinstance(inp, list):
                inputs[name] = {"kind": "trees", "entries": [done[u.id].outputs["entries"] for u in inp]}  # type: ignore[index]
            else:
                inputs[name] = {"kind": "tree", "entries": done[inp.id].outputs["entries"]}  # type: ignore[index]
        return {"store": str(self.store.root), "key": key, "task": node.task, "module": tdef.module,
                "target": node.target, "params": params, "inputs": inputs, "input_digests": digests,
                "code_version": code_version(tdef), "code_units": code_units(tdef), "libs": library_versions(tdef)}

    def probe(self, nodes: list[Node]) -> dict[str, Outcome]:
        """Return each node's state without running anything: cached, or pending with its key if known."""
        done: dict[str, Outcome] = {}
        for node in nodes:
            key, digests, params = self.key_of(node, done)
            hit = self.store.actions.get(key) if key else None
            if hit is not None:
                done[node.id] = Outcome(node, "cached", key, hit["seconds"], hit["outputs"], hit.get("log"),
                                        params=params, inputs=digests)
            else:
                done[node.id] = Outcome(node, "pending", key, params=params, inputs=digests)
        self.store.stats.flush()
        return done


class Scheduler:
    """Run a selection of nodes on an executor, `jobs` at a time, reporting every event."""

    def __init__(self, store: Store, executor, on_event: Callable[[Event], None], *, keep_going: bool = False):
        self.store = store
        self.planner = Planner(store)
        self.executor = executor
        self.on_event = on_event
        self.keep_going = keep_going

    def run(self, nodes: list[Node]) -> dict[str, Outcome]:
        """Build `nodes` (in dependency order); return every node's outcome."""
        done: dict[str, Outcome] = {}
        self._submitted: dict[str, Outcome] = {}
        self._retried: set[str] = set()
        waiting = list(nodes)
        running: dict[cf.Future, tuple[Node, float]] = {}
        stop = False
        try:
            while waiting or running:
                waiting = self._dispatch(waiting, done, running, stop)
                if not running:
                    break
                finished, _ = cf.wait(list(running), timeout=0.1, return_when=cf.FIRST_COMPLETED)
                for ev in self.executor.events():
                    self.on_event(ev)
                for fut in finished:
                    node, _t0 = running.pop(fut)
                    again = self._retry(node, fut, done)
                    if again:
                        waiting = again + waiting
                        continue
                    out = self._collect(node, fut, done)
                    stop = stop or (out.status == "failed" and not self.keep_going)
        finally:
            self.store.stats.flush()
        for node in waiting:
            self._finish(done, Outcome(node, "skipped"))
        return done

    def _dispatch(self, waiting: list[Node], done: dict[str, Outcome], running: dict, stop: bool) -> list[Node]:
        """Resolve every node whose inputs are settled: a hit, a skip, or a submission.

        At most the executor's `slots` run at once, taken in `waiting`'s order: the targets' depth-first
        dependency order, so the first target's chain (its character, then its first clip) goes before
        the next character's first task, and a finished upstream task's consumer jumps the queue."""
        slots = getattr(self.executor, "slots", None)
        still = []
        for node in waiting:
            found = [done.get(u.id) for u in node.upstream()]
            ups = [u for u in found if u is not None]
            if len(ups) != len(found):
                still.append(node)
                continue
            bad = next((u for u in ups if u.status in ("failed", "skipped")), None)
            if bad is not None:
                self._finish(done, Outcome(node, "skipped", error=f"{bad.node.task} {bad.node.target} {bad.status}"))
                continue
            key, digests, params = self.planner.key_of(node, done)
            assert key is not None, node.id  # every upstream result is in: ran or cached, with outputs
            hit = self.store.actions.get(key)
            if hit is not None:
                self._finish(done, Outcome(node, "cached", key, hit["seconds"], hit["outputs"], hit.get("log"),
                                           params=params, inputs=digests))
            elif stop:
                self._finish(done, Outcome(node, "skipped", key, error="an earlier task failed"))
            elif slots is not None and len(running) >= slots:
                still.append(node)  # every worker is busy: wait, so a higher-priority node can go first later
            else:
                spec = self.planner.spec(node, key, digests, params, done)
                self.on_event({"event": "start", "task": node.task, "target": node.target, "key": key})
                running[self.executor.submit(spec)] = (node, time.perf_counter())
                self._submitted[node.id] = Outcome(node, "pending", key, params=params, inputs=digests)
        return still

    def _retry(self, node: Node, fut: cf.Future, done: dict[str, Outcome]) -> list[Node]:
        """Return the nodes to plan again when `node` failed on a stale source or a corrupt (now
        quarantined) upstream object: its sources are re-hashed, upstream results no longer served
        are rebuilt, then `node` runs. Once per node, so damage that keeps coming back still fails."""
        try:
            res = fut.result()
        except Exception:  # noqa: BLE001 - _collect reports a lost worker
            return []
        if res.get("status") != "failed" or not res.get("retry") or node.id in self._retried:
            return []
        self._retried.add(node.id)
        self._submitted.pop(node.id, None)
        for inp in node.inputs.values():
            if isinstance(inp, Source):
                self.store.stats.forget(inp.path)
        again = []
        for up in node.upstream():
            o = done.get(up.id)
            if o is not None and o.key and self.store.actions.get(o.key) is None:
                del done[up.id]
                again.append(up)
        return again + [node]

    def _collect(self, node: Node, fut: cf.Future, done: dict[str, Outcome]) -> Outcome:
        pending = self._submitted.pop(node.id)
        try:
            res = fut.result()
        except Exception as e:  # noqa: BLE001 - a lost worker fails this node, not the run
            res = {"status": "failed", "error": f"worker died: {type(e).__name__}: {e}".splitlines()[0],
                   "key": pending.key, "seconds": 0.0}
        out = Outcome(node, res["status"], res.get("key"), res.get("seconds", 0.0), res.get("outputs"),
                      res.get("log"), res.get("error"), res.get("user_error", False),
                      params=pending.params, inputs=pending.inputs)
        self._finish(done, out)
        return out

    def _finish(self, done: dict[str, Outcome], out: Outcome) -> None:
        done[out.node.id] = out
        self.on_event({"event": out.status, "task": out.node.task, "target": out.node.target, "key": out.key,
                       "seconds": out.seconds, "error": out.error, "log": out.log})
