"""`spinup report JOB [DIR]`: one self-contained HTML page of a job's results, readable offline.

The page knows no stage: for every task of the job it shows the key, whether it is built, its
seconds, parameters and log, and its output files by kind (images and GIFs inline, MP4s as
videos, small JSON/text inline). A workflow that names a drawing, a model and clips (its `Workflow(viewer=...)`)
also gets, per character, the drawing | a 3D viewer of each animated model | the clips
(spinup/report_viewer.py). Everything it shows is copied under DIR, linked relatively, and
nothing is fetched from elsewhere (no scripts, fonts or styles from a network).
"""

from __future__ import annotations

import html
import json
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from spinup import report_viewer as viewer
from spinup.errors import StoreError

IMAGES = (".png", ".jpg", ".jpeg", ".gif")
VIDEOS = (".mp4",)
TEXTS = (".json", ".txt", ".md", ".toml", ".yaml")
# Per task: the first this many images (top-level files first) go on the page; the rest are counted.
MAX_IMAGES = 6
MAX_TEXT_BYTES = 20_000

_STYLE = """
body{font:14px/1.4 system-ui,sans-serif;margin:1.5em;color:#222;background:#fff}
h1{font-size:1.5em}.preview{background:#fff4d6;border:1px solid #e0b44c;padding:6px 10px}h2{font-size:1.25em;border-bottom:1px solid #ccc;margin-top:2em}
table{border-collapse:collapse}td,th{border:1px solid #ddd;padding:2px 8px;text-align:left}
.task{border:1px solid #ddd;border-radius:6px;padding:.6em;margin:.8em 0}
.task h3{margin:.1em 0 .4em;font-size:1.05em}.meta{color:#666;font-size:.9em}
.files img,.files video{max-width:256px;max-height:256px;margin:4px;border:1px solid #eee;vertical-align:top;
image-rendering:auto;background:#fafafa}
.missing{color:#a00}pre{background:#f6f6f6;padding:.5em;max-height:16em;overflow:auto;font-size:.85em}
figure{display:inline-block;margin:4px}figcaption{font-size:.8em;color:#555;max-width:256px;word-break:break-all}
"""


@dataclass
class Row:
    """One task of the job as the report shows it."""

    task: str
    target: str
    key: str | None
    built: bool
    seconds: float | None = None
    params: dict[str, Any] = field(default_factory=dict)
    log: str | None = None
    shown: list[tuple[str, str]] = field(default_factory=list)  # (kind, relative path under DIR)
    texts: list[tuple[str, str]] = field(default_factory=list)  # (name, content)
    hidden: int = 0


def _pick(entries: dict[str, Any]) -> tuple[list[str], list[str], int]:
    """Split a task's output files into (media to show, texts to inline, count left out)."""
    names = sorted(entries, key=lambda r: (r.count("/"), r))
    media = [r for r in names if r.lower().endswith(VIDEOS)]
    images = [r for r in names if r.lower().endswith(IMAGES)]
    texts = [r for r in names if r.lower().endswith(TEXTS) and entries[r]["size"] <= MAX_TEXT_BYTES]
    shown = media + images[:MAX_IMAGES]
    return shown, texts[:4], len(names) - len(shown) - len(texts[:4])


def collect(loaded, store, dest: Path, done: dict[str, Any]) -> list[Row]:
    """Copy what the page shows under `dest/files/` and return one row per selected task."""
    from store.objects import write_inside

    rows = []
    for node in loaded.nodes:
        o = done[node.id]
        row = Row(node.task, node.target, o.key, o.status == "cached")
        if row.built:
            entry = store.actions.get(o.key) or {}
            row.seconds, row.params = entry.get("seconds"), entry.get("params", {})
            entries = o.outputs["entries"]
            shown, texts, row.hidden = _pick(entries)
            base = f"files/{node.target}/{node.task}"
            # the store's own writer: entries validated, atomic, never outside `dest` or through a symlink
            store.objects.materialize({f"{base}/{rel}": entries[rel] for rel in shown}, dest, link=False)
            row.shown += [("video" if rel.lower().endswith(VIDEOS) else "image", f"{base}/{rel}") for rel in shown]
            for rel in texts:
                row.texts.append((rel, store.objects.read_bytes(entries[rel]["digest"]).decode("utf-8", "replace")))
            log = store.actions.log_path(o.key)
            if log.is_file():
                row.log = f"logs/{o.key}.log"
                write_inside(dest, row.log, log, link=False)
        rows.append(row)
    return rows


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


def _summary(rows: list[Row]) -> str:
    by_task: dict[str, list[Row]] = {}
    for r in rows:
        by_task.setdefault(r.task, []).append(r)
    out = ["<table><tr><th>task</th><th>built</th><th>missing</th><th>seconds (sum)</th></tr>"]
    for task, rs in by_task.items():
        secs = sum(r.seconds or 0.0 for r in rs)
        out.append(f"<tr><td>{_e(task)}</td><td>{sum(r.built for r in rs)}</td>"
                   f"<td>{sum(not r.built for r in rs)}</td><td>{secs:.1f}</td></tr>")
    out.append("</table>")
    return "\n".join(out)


def _task_html(r: Row) -> str:
    state = (f"built, {r.seconds:.2f} s" if r.seconds is not None else "built") if r.built else \
        "<span class='missing'>not built</span>"
    parts = [f"<div class='task' id='{_e(r.target + ':' + r.task)}'><h3>{_e(r.task)} "
             f"<span class='meta'>{_e(r.target)}</span></h3>",
             f"<div class='meta'>key {_e((r.key or 'pending')[:16])} · {state}"
             + (f" · <a href='{_e(r.log)}'>log</a>" if r.log else "") + "</div>"]
    if r.params:
        parts.append(f"<details><summary>parameters</summary><pre>{_e(json.dumps(r.params, indent=1, sort_keys=True))}"
                     "</pre></details>")
    if r.shown:
        parts.append("<div class='files'>")
        for kind, rel in r.shown:
            name = _e(rel.split("/", 3)[-1])
            media = (f"<video src='{_e(rel)}' controls muted loop preload='auto'></video>" if kind == "video"
                     else f"<a href='{_e(rel)}'><img src='{_e(rel)}' alt='{name}' loading='eager'></a>")
            parts.append(f"<figure>{media}<figcaption>{name}</figcaption></figure>")
        parts.append("</div>")
    for name, text in r.texts:
        parts.append(f"<details><summary>{_e(name)}</summary><pre>{_e(text)}</pre></details>")
    if r.hidden:
        parts.append(f"<div class='meta'>{r.hidden} more file(s): <code>spinup export</code> copies them all</div>")
    parts.append("</div>")
    return "\n".join(parts)


PREVIEW_NOTE = ("<p class='preview'><b>Preview.</b> The stylisation nets were not trained on these drawings: "
                "they are the shipped style prior as it is (<code>preset = \"preview\"</code>, or 0 training "
                "steps). Remove the preset for clips fine-tuned to each drawing's style.</p>")


def is_preview(nodes: Iterable[Any]) -> bool:
    """Whether any of `nodes` is a style training with 0 steps: the clips come from the prior untouched."""
    return any(n.task in ("train_texture", "train_outline") and getattr(n.params, "steps", 1) == 0 for n in nodes)


def render_html(job_path: Path, rows: list[Row], panels: Sequence[viewer.Panel] = (), live: bool = False,
                preview: bool = False) -> str:
    """Return the report page for `rows` (and the characters' viewer `panels`), grouped by the first part
    of each target; `live`: the viewer script is there; `preview`: say the nets are the untrained prior."""
    groups: dict[str, list[Row]] = {}
    for r in rows:
        groups.setdefault(r.target.split("/")[0], []).append(r)
    by_char = {p.character: p for p in panels}
    body = [f"<h1>spinup report</h1><p class='meta'>job {_e(job_path)} · {len(rows)} tasks, "
            f"{sum(r.built for r in rows)} built</p>"]
    if preview:
        body.append(PREVIEW_NOTE)
    if panels:
        body.append(f"<p>{viewer.NOTE}</p>")
    body += [_summary(rows), "<p>" + " · ".join(f"<a href='#g-{_e(g)}'>{_e(g)}</a>" for g in groups) + "</p>"]
    for g, rs in groups.items():
        body.append(f"<h2 id='g-{_e(g)}'>{_e(g)}</h2>")
        if g in by_char:
            body.append(viewer.panel_html(by_char[g], live))
        body.extend(_task_html(r) for r in rs)
    body.append(viewer.scripts_html(panels, live))
    return ("<!doctype html><html><head><meta charset='utf-8'><title>spinup report</title>"
            f"<style>{_STYLE}{viewer.STYLE if panels else ''}</style></head><body>\n" + "\n".join(body)
            + "\n</body></html>\n")


@dataclass
class Report:
    """What `write_report` wrote."""

    page: Path
    rows: list[Row]
    panels: list[viewer.Panel]
    viewer_built: bool  # False: the page says how to build the 3D viewer instead of showing it


def write_report(loaded, store, dest: Path) -> Report:
    """Write `dest/index.html` (and the files it shows) for the loaded job."""
    from spinup.scheduler import Planner

    if not store.exists():
        raise StoreError(f"no store at {store.root}; run spinup make first")
    dest = Path(dest)
    dest.mkdir(parents=True, exist_ok=True)
    from store.outfiles import write_file

    done = Planner(store).probe(loaded.nodes)
    rows = collect(loaded, store, dest, done)
    panels = viewer.collect_panels(loaded, store, dest, done)
    live = bool(panels) and viewer.copy_bundle(dest)
    # atomic, never through a symlink
    page = write_file(dest / "index.html", render_html(loaded.job.path, rows, panels, live, is_preview(loaded.nodes)))
    return Report(page, rows, panels, live or not panels)
