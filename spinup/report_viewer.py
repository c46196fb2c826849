"""The report's 3D viewer: per character, the drawing | the animated mesh of each motion | the stylised clips.

A workflow opts in with `Workflow(viewer={"drawing": (task, file), "model": (task, file), "clip": (task, file)})`
(with `"up": "-z"` when its GLBs stand along -z instead of glTF's +y, and `"colours": "srgb"` when their
vertex colours hold sRGB values where glTF expects linear ones): the drawing comes from the
character's node (target CHAR), one model from each node below it (say CHAR/MOTION), and the clips
from the nodes below a model's (CHAR/MOTION/CAMERA). The page loads no ES module and fetches
nothing, since Chromium allows neither from file://: the viewer (three.js, bundled at install from
spinup/viewer/'s pinned lockfile) is a classic script, and each GLB reaches it as a script too,
`files/<target>/<task>/<file>.js` setting `window.SPINUP_GLB[target] = "<base64>"`, added to the page
when its motion is first shown (a default-preset GLB is ~7 MB; the page has one per motion).
"""

from __future__ import annotations

import base64
import html
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

BUNDLE = Path(__file__).resolve().parent / "viewer" / "dist" / "viewer.js"
BUNDLE_REL = "viewer/viewer.js"
CANVAS_PX = 480

STYLE = """
.viewer [hidden]{display:none}
.viewer{border:1px solid #ccd;border-radius:6px;padding:.6em;margin:.8em 0;background:#fbfbfd}
.trio{display:flex;gap:14px;align-items:flex-start;flex-wrap:wrap}.trio figure{margin:0}
.trio img.drawing,.trio .clip img,.trio .clip video{width:300px;height:auto;border:1px solid #eee;background:#fff}.trio canvas{border:1px solid #ddd;cursor:grab;display:block;touch-action:none}
.controls{display:flex;gap:8px;align-items:center;margin:4px 0}.controls input{flex:1}
.clock{font:12px ui-monospace,monospace;color:#555;min-width:8em}.trio figcaption{max-width:480px}
"""


@dataclass
class Model:
    """One motion's animated mesh as the viewer loads it."""

    name: str  # the motion as written in the job (the target below the character)
    target: str
    script: str  # relative path under DIR: the GLB's bytes as a script


@dataclass
class Clip:
    """One stylised clip shown beside the viewer while its model is selected."""

    target: str  # its model's target
    label: str  # what sets it apart from its siblings (the camera)
    rel: str
    video: bool


@dataclass
class Panel:
    """One character's viewer section."""

    character: str
    up: str = "y"  # the models' up axis in glTF coordinates ("y", or "-z")
    colours: str = "linear"  # how their vertex colours are encoded ("linear" as glTF says, or "srgb")
    drawing: str | None = None
    models: list[Model] = field(default_factory=list)
    clips: list[Clip] = field(default_factory=list)


def _write_text_inside(dest: Path, rel: str, text: str) -> None:
    """Write `text` to dest/rel through the one writer (atomic, inside `dest`, never through a symlink)."""
    from store.outfiles import write_inside

    write_inside(dest, rel, data=text)


def collect_panels(loaded, store, dest: Path, done: dict[str, Any]) -> list[Panel]:
    """Copy what the viewers show under `dest` (files/<target>/<task>/...) and return one panel per character."""
    from spinup.job import workflow

    spec = workflow(loaded.job).viewer or {}
    roles = {r: spec[r] for r in ("drawing", "model", "clip") if r in spec}
    if "model" not in roles:
        return []
    panels: dict[str, Panel] = {}
    models: dict[str, Model] = {}
    for node in loaded.nodes:
        o = done[node.id]
        role = next((r for r, (task, _) in roles.items() if task == node.task), None)
        if role is None or o.status != "cached" or roles[role][1] not in o.outputs["entries"]:
            continue
        name = roles[role][1]
        entry = o.outputs["entries"][name]
        rel = f"files/{node.target}/{node.task}/{name}"
        char, _, below = node.target.partition("/")
        panel = panels.setdefault(char, Panel(char, spec.get("up", "y"), spec.get("colours", "linear")))
        if role == "model" and below:
            # the store checks the bytes against their digest; only the script copy goes on the page
            data = base64.b64encode(store.objects.read_bytes(str(entry["digest"]))).decode("ascii")
            _write_text_inside(dest, rel + ".js", "(window.SPINUP_GLB=window.SPINUP_GLB||{})"
                               f"[{json.dumps(node.target)}]=\"{data}\";\n")
            models[node.target] = Model(below, node.target, rel + ".js")
            panel.models.append(models[node.target])
            continue
        store.objects.materialize({rel: entry}, dest, link=False)
        if role == "drawing" and not below:
            panel.drawing = rel
        elif role == "clip" and "/" in below:
            parent, _, label = node.target.rpartition("/")
            panel.clips.append(Clip(parent, label, rel, rel.lower().endswith(".mp4")))
    for p in panels.values():
        p.clips = [c for c in p.clips if c.target in models]
    return [p for p in panels.values() if p.models]


def copy_bundle(dest: Path) -> bool:
    """Copy the built viewer script to dest/viewer/viewer.js; False when it was never built (`make viewer`)."""
    from store.objects import write_inside

    if not BUNDLE.is_file():
        return False
    write_inside(dest, BUNDLE_REL, BUNDLE, link=False)
    return True


def _e(x: Any) -> str:
    return html.escape(str(x), quote=True)


NOTE = ("The 3D view shows the rigged, animated mesh <b>unstylised</b>: the drawing's colours baked on the "
        "geometry, unlit, as the renderer hands it to the stylisation. The <b>stylised clips</b> beside it are "
        "the paper's result.")


def panel_html(p: Panel, live: bool) -> str:
    """Return one character's section: drawing | viewer (or why there is none) | the selected motion's clips."""
    spec = {"up": p.up, "colours": p.colours,
            "models": [{"motion": m.name, "glb": m.target, "script": m.script} for m in p.models]}
    parts = [f"<section class='viewer' id='viewer-{_e(p.character)}'"
             + (f" data-viewer='{_e(json.dumps(spec))}'" if live else "") + "><div class='trio'>"]
    if p.drawing:
        parts.append(f"<figure><img class='drawing' src='{_e(p.drawing)}' alt='the drawing of {_e(p.character)}'>"
                     "<figcaption>the drawing</figcaption></figure>")
    if live:
        options = "".join(f"<option>{_e(m.name)}</option>" for m in p.models)
        parts.append(f"<figure class='stage'><canvas width='{CANVAS_PX}' height='{CANVAS_PX}'></canvas>"
                     "<div class='controls'><button class='play' type='button'>pause</button>"
                     "<input class='time' type='range' min='0' max='1000' value='0' aria-label='time'>"
                     f"<select class='motion' aria-label='motion'>{options}</select><span class='clock'></span></div>"
                     "<figcaption>the animated mesh, unstylised: drag to orbit, scroll to zoom, right-drag to pan"
                     "</figcaption></figure>")
    else:
        parts.append("<figure class='stage'><p class='missing'>The 3D viewer is not built: run <code>make viewer"
                     "</code> (Node.js and npm) and write the report again.</p></figure>")
    parts.append("<div class='clips'>")
    for c in p.clips:
        name = c.target.split("/", 1)[1]
        hidden = " hidden" if live and c.target != p.models[0].target else ""
        media = (f"<video src='{_e(c.rel)}' muted loop playsinline preload='auto'"
                 + ("" if hidden else " autoplay") + "></video>") if c.video else f"<img src='{_e(c.rel)}' alt=''>"
        parts.append(f"<figure class='clip' data-motion='{_e(name)}'{hidden}>{media}"
                     f"<figcaption>stylised: {_e(name)} · {_e(c.label)}</figcaption></figure>")
    parts.append("</div></div>")
    glb = p.models[0].script.removeprefix("files/").removesuffix(".js")
    parts.append(f"<p class='meta'>{NOTE} The GLB files themselves: <code>spinup export</code> writes them, "
                 f"<code>DIR/{_e(glb)}</code> and the like.</p></section>")
    return "\n".join(parts)


def scripts_html(panels: Sequence[Panel], live: bool) -> str:
    """Return the viewer's script tag (it adds each model's script when its motion is first shown)."""
    return f"<script src='{BUNDLE_REL}'></script>" if live and panels else ""
