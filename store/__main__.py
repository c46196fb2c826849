"""``python -m store FILE... DIR``: copy files into a folder through the one outside writer (the Makefile's cp)."""

from __future__ import annotations

import sys
from pathlib import Path

from store.outfiles import write_inside


def main(argv: list[str] | None = None) -> int:
    """Copy each FILE to DIR/<its name>: atomically, replacing (never following) a symlink there."""
    args = sys.argv[1:] if argv is None else argv
    if len(args) < 2:
        print("usage: python -m store FILE... DIR", file=sys.stderr)
        return 2
    for src in args[:-1]:
        write_inside(Path(args[-1]), Path(src).name, Path(src))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
