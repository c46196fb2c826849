"""Terminal output: one line per task event, a progress bar inside long tasks, a summary table."""

from __future__ import annotations

import os
import sys
from collections import Counter
from typing import Any, TextIO

from spinup.errors import shown
from spinup.scheduler import Outcome

LABEL = {"start": "start", "ran": "ran", "cached": "cached", "failed": "FAILED", "skipped": "skipped",
         "pending": "would run"}


def event_line(ev: dict[str, Any]) -> str:
    """Format one task event: action, task, target, short key, seconds."""
    key = (ev.get("key") or "")[:8] or "-"
    secs = f"{ev['seconds']:7.2f}s" if ev.get("event") in ("ran", "failed") else ""
    line = f"{LABEL.get(ev['event'], ev['event']):<9} {ev['task']:<22} {ev['target']:<20} {key:<8} {secs}".rstrip()
    if ev.get("event") == "failed":
        line += f"\n          {shown(str(ev.get('error')), 400)}  (log: {ev.get('log')})"
    elif ev.get("event") == "skipped" and ev.get("error"):
        line += f"  ({ev['error']})"
    return line


class Console:
    """Print task events as they come; show a live bar for tasks that report progress."""

    def __init__(self, stream: TextIO = sys.stdout, quiet_cached: bool = False):
        self.stream = stream
        self.quiet_cached = quiet_cached
        self._progress: Any = None  # a rich Progress while a bar is shown (rich is imported only then)
        self._bars: dict[tuple[str, str], Any] = {}
        self._finished: set[tuple[str, str]] = set()

    def __call__(self, ev: dict[str, Any]) -> None:
        if ev["event"] == "progress":
            if (ev["task"], ev["target"]) not in self._finished:  # late events of a finished task
                self._bar(ev)
            return
        if ev["event"] == "notice":
            self._print(ev["message"])
            return
        if ev["event"] == "warning":
            self._print(f"{'warning':<9} {ev['task']:<22} {ev['target']:<20} {shown(str(ev['message']), 400)}")
            return
        if ev["event"] != "start":
            self._finished.add((ev["task"], ev["target"]))
        if ev["event"] in ("ran", "failed", "cached") and (ev["task"], ev["target"]) in self._bars:
            self._progress.remove_task(self._bars.pop((ev["task"], ev["target"])))
        if ev["event"] == "cached" and self.quiet_cached:
            return
        self._print(event_line(ev))

    def _print(self, text: str) -> None:
        try:
            if self._progress is not None:
                self._progress.console.print(text, markup=False, highlight=False)
            else:
                print(text, file=self.stream, flush=True)
        except BrokenPipeError:  # the reader went away (e.g. `| head`): keep building, stop printing
            self.stream = open(os.devnull, "w")

    def _bar(self, ev: dict[str, Any]) -> None:
        if not self.stream.isatty():
            return
        if self._progress is None:
            from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

            self._progress = Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed:.0f}/{task.total:.0f}"),
                                      TimeElapsedColumn(), transient=True)
            self._progress.start()
        k = (ev["task"], ev["target"])
        if k not in self._bars:
            self._bars[k] = self._progress.add_task(f"  {ev['task']} {ev['target']} {ev.get('label', '')}", total=ev.get("total"))
        self._progress.update(self._bars[k], completed=ev["done"], total=ev.get("total"))

    def close(self) -> None:
        if self._progress is not None:
            self._progress.stop()
            self._progress = None


def summary(done: dict[str, Outcome], wall: float) -> str:
    """Return the end-of-run table: tasks per status, per task name, and time spent."""
    by_task: dict[str, Counter] = {}
    secs: Counter[str] = Counter()
    for o in done.values():
        by_task.setdefault(o.node.task, Counter())[o.status] += 1
        if o.status == "ran":
            secs[o.node.task] += o.seconds  # type: ignore[assignment]  # Counter sums floats too
    cols = ["ran", "cached", "failed", "skipped", "pending"]
    used = [c for c in cols if any(c in c_ for c_ in by_task.values())] or ["ran"]
    head = f"{'task':<22}" + "".join(f"{LABEL[c]:>10}" for c in used) + f"{'task s':>10}"
    lines = [head, "-" * len(head)]
    total: Counter = Counter()
    for task, c in by_task.items():
        total.update(c)
        lines.append(f"{task:<22}" + "".join(f"{c.get(s, 0):>10}" for s in used) + f"{secs[task]:>10.2f}")
    lines.append("-" * len(head))
    lines.append(f"{'total':<22}" + "".join(f"{total.get(s, 0):>10}" for s in used) + f"{sum(secs.values()):>10.2f}")
    lines.append(f"wall time {wall:.2f}s")
    return "\n".join(lines)
