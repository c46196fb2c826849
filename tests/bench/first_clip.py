"""Time to the first finished clip of a cold build (issue 18): how soon a user sees an animation.

    .venv/bin/python -m tests.bench.first_clip                      # workflows/demo.toml, -j 2
    .venv/bin/python -m tests.bench.first_clip JOB --limit 900      # another job; give up after 900 s

Runs `spinup make JOB -j 2` on an empty temporary store, watches its event lines and stops the build
at the first `ran encode` line (or at --limit seconds). Prints the seconds, that line and how many
tasks had run; the store is deleted afterwards.
"""

from __future__ import annotations

import argparse
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("job", nargs="?", default=str(REPO / "workflows" / "demo.toml"))
    ap.add_argument("--limit", type=float, default=1800.0, help="give up after this long, seconds")
    args = ap.parse_args(argv)
    store = Path(tempfile.mkdtemp(prefix="spinup-first-clip-")) / "store"
    cmd = [str(REPO / ".venv" / "bin" / "spinup"), "--store", str(store), "make", args.job, "-j", "2"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    ran, found = 0, None
    try:
        for line in proc.stdout:
            ran += line.startswith("ran ")
            if line.startswith("ran ") and line.split()[1] == "encode":
                found = line.strip()
                break
            if time.perf_counter() - t0 > args.limit:
                break
    finally:
        seconds = time.perf_counter() - t0
        proc.terminate()
        proc.wait(timeout=60)
        shutil.rmtree(store.parent, ignore_errors=True)
    if found:
        print(f"first clip after {seconds:.1f} s ({ran} tasks had run): {found}")
    else:
        print(f"no clip finished after {seconds:.1f} s ({ran} tasks had run)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
