"""Gather the paper figures and their captions into one self-contained page (index.html)."""

from __future__ import annotations

import html
import shutil
from pathlib import Path

from spinup.task import Params, TaskContext, task
from tasks.figures.compose import members


class PaperIndexParams(Params):
    """The index page has no settings."""


def _markdown(text: str) -> str:
    """Render a caption's paragraphs and **bold** / `code` spans as HTML (nothing else is used)."""
    import re

    out = []
    for para in text.strip().split("\n\n"):
        p = html.escape(para.strip())
        p = re.sub(r"\*\*(.+?)\*\*", r"<b>\1</b>", p)
        p = re.sub(r"`(.+?)`", r"<code>\1</code>", p)
        out.append(f"<p>{p}</p>")
    return "\n".join(out)


@task(params=PaperIndexParams, inputs=("figures",), outputs=("index.html",))
def paper_index(ctx: TaskContext, params: PaperIndexParams, figures: Path) -> None:
    """Copy every figure PNG and caption beside index.html, which shows them in input order."""
    body = []
    for fig in members(figures):
        for png in sorted(fig.glob("*.png")):
            shutil.copyfile(png, ctx.out / png.name)
            md = png.with_suffix(".md")
            cap = md.read_text(encoding="utf-8") if md.is_file() else ""
            if md.is_file():
                shutil.copyfile(md, ctx.out / md.name)
            body.append(f"<section id='{html.escape(png.stem)}'><h2>{html.escape(png.stem)}</h2>"
                        f"<img src='{html.escape(png.name)}' alt='{html.escape(png.stem)}'>{_markdown(cap)}</section>")
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>DrawingSpinUp figures (spinup)</title><style>"
            "body{font:15px/1.45 system-ui,sans-serif;max-width:1400px;margin:1.5em auto;padding:0 1em;color:#222}"
            "img{max-width:100%;border:1px solid #ddd}section{margin-bottom:2.5em}code{background:#f3f3f3}"
            "</style></head><body><h1>DrawingSpinUp figures, reproduced by spinup</h1>\n"
            + "\n".join(body) + "\n</body></html>\n")
    (ctx.out / "index.html").write_text(page, encoding="utf-8")
