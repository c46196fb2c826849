"""The docs stay documentation: sizes bounded, links that resolve, no numbered work sessions or rounds.

README.md ≤ 10 kB and docs/*.md ≤ 120 kB in all (history goes to CHANGELOG.md); every relative link
in README.md and docs/*.md names a file that exists; no text file of the tree says "session" or
"round" followed by a number (name a change by its date or commit instead)."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
README_MAX = 10_000
DOCS_MAX = 120_000
TOP_SKIP = {".git", ".venv", ".spinup", ".ci-test-store", "out", "bench"}  # bench/: results written by make bench
SKIP = {"node_modules", "__pycache__", "dist"}
TEXT = {".py", ".md", ".toml", ".txt", ".yaml", ".yml", ".json", ".js", ".html", ".cfg", ".sh", ""}
NUMBERED = re.compile(r"\b(session|round)s?\s+(\d+|N)\b", re.IGNORECASE)
LINK = re.compile(r"\]\(([^)#\s]+)(#[^)\s]*)?\)")


def _pages() -> list[Path]:
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


# The stylisation and speed pages keep to STYLE_MAX together, the rest of docs/ to DOCS_MAX - STYLE_MAX.
STYLE_PAGES = ("stylisation.md", "speed.md")
STYLE_MAX = 35_000


def _sizes() -> dict[str, int]:
    return {p.name: p.stat().st_size for p in (ROOT / "docs").glob("*.md")}


def test_readme_size():
    readme = (ROOT / "README.md").stat().st_size
    assert readme <= README_MAX, f"README.md is {readme} bytes; at most {README_MAX}"


def test_docs_size_outside_the_stylisation_pages():
    rest = sum(s for n, s in _sizes().items() if n not in STYLE_PAGES)
    assert rest <= DOCS_MAX - STYLE_MAX, f"docs/*.md but {STYLE_PAGES} are {rest} bytes; at most {DOCS_MAX - STYLE_MAX}"


def test_docs_size():
    style = sum(_sizes().get(n, 0) for n in STYLE_PAGES)
    assert style <= STYLE_MAX, f"docs/{' and '.join(STYLE_PAGES)} are {style} bytes together; at most {STYLE_MAX}"
    docs = _sizes()
    total = sum(docs.values())
    biggest = ", ".join(f"{n} {s}" for n, s in sorted(docs.items(), key=lambda kv: -kv[1])[:4])
    assert total <= DOCS_MAX, f"docs/*.md are {total} bytes in all; at most {DOCS_MAX} (largest: {biggest})"


def test_relative_links_resolve():
    broken = []
    for page in _pages():
        for m in LINK.finditer(page.read_text(encoding="utf-8")):
            target = m.group(1)
            if re.match(r"[a-z]+:", target):  # http:, file:, mailto:
                continue
            if not (page.parent / target).exists():
                broken.append(f"{page.relative_to(ROOT)} -> {target}")
    assert not broken, "links to missing files: " + "; ".join(broken)


def _text_files():
    for p in ROOT.rglob("*"):
        rel = p.relative_to(ROOT)
        if rel.parts[0] in TOP_SKIP or any(part in SKIP for part in rel.parts[:-1]) or not p.is_file():
            continue
        if p.suffix in TEXT and p.stat().st_size < 2_000_000:
            yield p


def test_no_numbered_sessions_or_rounds():
    hits = []
    for p in _text_files():
        try:
            text = p.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        for n, line in enumerate(text.splitlines(), 1):
            if NUMBERED.search(line):
                hits.append(f"{p.relative_to(ROOT)}:{n}: {line.strip()[:80]}")
    assert not hits, "name changes by date or commit, not by session or round:\n" + "\n".join(hits[:20])
