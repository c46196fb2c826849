"""Every file written outside the store goes through store/outfiles.py (issue 30): a plain write
follows a symlink planted at its path, and a non-atomic one leaves half a file behind."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
# Code that writes where the user points (report, export, eval sheets and tables, --report JSON, the
# regression tools' artifacts, bench results). Task code writes only into ctx.out, inside the store.
OUTSIDE = ["spinup", "workflows", "tests/regress/harness.py", "tests/regress/spread.py", "tests/regress/breakages.py",
           "tests/bench", "tasks/evaluation/contour_metrics.py"]
# A plain write: pathlib's writers, cv2.imwrite, an open() for writing, tempfile + replace by hand.
PLAIN = re.compile(r"\.write_text\(|\.write_bytes\(|cv2\.imwrite\(|\bopen\([^)]*[\"'][wax]b?[\"']|\.replace\(\w+\)|mkstemp\(")
# Writes that are not to the user's folders: scratch copies of the tree and jobs the tools build for
# themselves in temporary folders, the code cache (under the store or the user's cache, its own
# atomic writer), and the store's own writers.
ALLOWED = {
    "spinup/code_cache.py", "spinup/worker.py",  # task logs, under the store's logs/
    "tests/regress/breakages.py:_job_with_swap", "tests/regress/breakages.py:_tree_with_colour_shift",
    "tests/bench/clip.py:main", "tests/bench/framing.py:main", "tests/bench/run.py:write_job",
    "tests/bench/run.py:write_random", "tests/bench/run.py:bench_store", "tests/bench/timing.py:bench",
}


def _files() -> list[Path]:
    out = []
    for rel in OUTSIDE:
        p = ROOT / rel
        out += sorted(p.rglob("*.py")) if p.is_dir() else [p]
    return out


def _function_at(lines: list[str], i: int) -> str:
    for j in range(i, -1, -1):
        m = re.match(r"(?:async )?def (\w+)", lines[j])
        if m:
            return m.group(1)
    return "<module>"


def test_nothing_outside_the_store_is_written_but_through_the_one_writer():
    offenders = []
    for path in _files():
        rel = path.relative_to(ROOT).as_posix()
        lines = path.read_text().splitlines()
        for i, line in enumerate(lines):
            code = line.split("#")[0]
            if PLAIN.search(code) and "os.devnull" not in code and rel not in ALLOWED and f"{rel}:{_function_at(lines, i)}" not in ALLOWED:
                offenders.append(f"{rel}:{i + 1}: {line.strip()}")
    assert offenders == [], "\n".join(offenders)


@pytest.mark.parametrize("planted", ["final", "temp"])
def test_the_writer_replaces_a_symlink_and_never_follows_one(tmp_path: Path, planted: str):
    from store.outfiles import write_file

    victim = tmp_path / "victim"
    victim.write_text("mine")
    out = tmp_path / "out"
    out.mkdir()
    if planted == "final":
        (out / "page.html").symlink_to(victim)
    else:
        for i in range(64):  # the temp name is random: nothing planted can be it
            (out / f".page.html.{i}").symlink_to(victim)
    write_file(out / "page.html", "page")
    assert victim.read_text() == "mine" and (out / "page.html").read_text() == "page"
    assert not (out / "page.html").is_symlink()
