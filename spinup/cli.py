"""The `spinup` command line: make, explain, status, export, store verify|gc|du.

Only this module prints errors and exits: "error: ..." on one line, exit 1 (2 for usage).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

from spinup.errors import SpinupError, UsageError, shown


def _plugins(argv: list[str]) -> list:
    """Entry points of group "spinup.commands" (commands a workflow package adds), unless a core command is asked."""
    if any(a in COMMANDS for a in argv if not a.startswith("-")):
        return []
    from importlib.metadata import entry_points

    return sorted(entry_points(group="spinup.commands"), key=lambda ep: ep.name)


def _parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="spinup", description="One drawing + a motion -> a 3D animation in its own style.")
    p.add_argument("--store", type=Path, default=None, help="artifact store directory (default $SPINUP_STORE or ./.spinup)")
    p.add_argument("-v", "--verbose", action="store_true", help="show tracebacks and cache hits")
    # The same options after the command too (`spinup make JOB --store DIR`); SUPPRESS keeps the
    # value given before the command when they are not repeated after it.
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--store", type=Path, default=argparse.SUPPRESS, help="artifact store directory")
    common.add_argument("-v", "--verbose", action="store_true", default=argparse.SUPPRESS, help="show tracebacks")
    sub = p.add_subparsers(dest="cmd", required=True, metavar="COMMAND")
    add = sub.add_parser

    def sub_add(name, **kw):
        return add(name, parents=[common], **kw)

    sub.add_parser = sub_add  # type: ignore[method-assign]

    m = sub.add_parser("make", help="build targets of a job (only what is out of date)")
    m.add_argument("job", type=Path)
    m.add_argument("targets", nargs="*", metavar="TARGET", help="CHAR, CHAR/MOTION or CHAR/MOTION/CAMERA (default: all)")
    m.add_argument("-j", "--jobs", type=int, default=1, help="tasks run at once (default 1)")
    m.add_argument("--dry-run", "-n", action="store_true", help="show what would run; run nothing")
    m.add_argument("--keep-going", "-k", action="store_true", help="after a failure, build what does not depend on it")
    m.add_argument("--report", type=Path, help="write a JSON report of every task to this file")
    m.add_argument("--executor", default="local", choices=["local", "dask"])
    m.add_argument("--scheduler", default=None, help="address of a Dask scheduler (default: start a LocalCluster)")
    m.add_argument("--until", default=None, metavar="TASK", help="stop each target's chain after TASK")
    m.add_argument("--pin", default=None, metavar="NAME", help="keep this run's results from gc under NAME")
    m.add_argument("--quiet-cached", action="store_true", help="do not print a line per cache hit")
    m.add_argument("--device", default=None, choices=["auto", "cpu", "cuda"],
                   help="where the networks run (default auto: CUDA when present); not part of any key")

    e = sub.add_parser("explain", help="say why each task of a target would (or would not) run")
    e.add_argument("job", type=Path)
    e.add_argument("targets", nargs="+", metavar="TARGET")
    e.add_argument("--until", default=None, metavar="TASK")

    s = sub.add_parser("status", help="show which tasks of a job are up to date")
    s.add_argument("job", type=Path)

    r = sub.add_parser("report", help="write a self-contained HTML page of a job's results (DIR/index.html)")
    r.add_argument("job", type=Path)
    r.add_argument("dest", type=Path, nargs="?", default=Path("out/report"), metavar="DIR")
    r.add_argument("targets", nargs="*", metavar="TARGET")

    x = sub.add_parser("export", help="copy finished outputs to DIR/<target>/<task>/")
    x.add_argument("job", type=Path)
    x.add_argument("dest", type=Path, metavar="DIR")
    x.add_argument("targets", nargs="*", metavar="TARGET")

    for ep in _plugins(sys.argv[1:] if argv is None else argv):
        ep.load()(sub.add_parser)  # adds its subparser and sets `handler` on its arguments

    st = sub.add_parser("store", help="maintain the artifact store")
    ss = st.add_subparsers(dest="store_cmd", required=True, metavar="ACTION")
    ss.add_parser("verify", parents=[common], help="re-hash everything; quarantine what is corrupt")
    g = ss.add_parser("gc", parents=[common], help="remove what no current result or pinned run references")
    g.add_argument("--dry-run", "-n", action="store_true")
    ss.add_parser("du", parents=[common], help="disk usage by task")
    return p


def _path(p) -> str:
    """Return a path as the terminal may show it: control characters (ANSI escapes) escaped."""
    return shown(str(p), 400)


def open_store(args):  # -> store.Store
    """Open the store the command line names (--store, else $SPINUP_STORE, else ./.spinup)."""
    from store import Store

    return Store(args.store)


def cmd_make(args) -> int:
    from spinup import runs
    from spinup.console import Console, event_line, summary
    from spinup.executors import make_executor

    t0 = time.perf_counter()
    loaded = runs.load(args.job, args.targets, args.until)
    store = open_store(args)
    if args.dry_run:
        done = runs.dry_run(loaded, store)
        for o in done.values():
            print(event_line({"event": o.status, "task": o.node.task, "target": o.node.target, "key": o.key}))
    else:
        console = Console(quiet_cached=args.quiet_cached)
        executor = make_executor(args.executor, args.jobs, args.scheduler, args.device)
        try:
            done = runs.make(loaded, store, executor, console, keep_going=args.keep_going, pin=args.pin)
        finally:
            console.close()
            executor.close()
    if args.report:
        from store.outfiles import write_file

        args.report.parent.mkdir(parents=True, exist_ok=True)
        write_file(args.report, json.dumps(runs.report(done), indent=1))
    print(summary(done, time.perf_counter() - t0))
    failed = [o for o in done.values() if o.status == "failed"]
    if failed:
        f = failed[0]
        more = f" (and {len(failed) - 1} more)" if len(failed) > 1 else ""
        if f.user_error:
            raise SpinupError(f"{f.error}{more}")
        raise SpinupError(f"task {f.node.task} ({f.node.target}) failed: {f.error}; log: {f.log}{more}")
    return 0


def cmd_explain(args) -> int:
    from spinup import runs

    rows = runs.explain(runs.load(args.job, args.targets, args.until), open_store(args))
    for node, state, reason in rows:
        print(f"{state:<10} {node.task:<22} {node.target:<20} {reason}")
    return 0


def cmd_status(args) -> int:
    from spinup import runs

    loaded = runs.load(args.job)
    done = runs.dry_run(loaded, open_store(args))
    for name in loaded.graph.targets:
        ids = [n.id for n in loaded.graph.select([name])]
        ok = sum(done[i].status == "cached" for i in ids)
        print(f"{name:<30} {ok}/{len(ids)} tasks up to date" + ("" if ok < len(ids) else "  (done)"))
    return 0


def cmd_export(args) -> int:
    from spinup import runs

    written, missing = runs.export(runs.load(args.job, args.targets), open_store(args), args.dest)
    print(f"exported {len(written)} files to {_path(args.dest)}")
    for node in missing:
        print(f"not built: {node.task} ({node.target}); run spinup make first")
    return 0


def cmd_report(args) -> int:
    from spinup import runs
    from spinup.report import write_report

    rep = write_report(runs.load(args.job, args.targets), open_store(args), args.dest)
    rows, missing = rep.rows, sum(not r.built for r in rep.rows)
    if not rep.viewer_built:
        print("note: the 3D viewer is not built (make viewer: Node.js and npm); the page shows the drawings and clips")
    print(f"report: {_path(rep.page)} ({len(rows)} tasks, {len(rows) - missing} built" + (f", {missing} not built yet)" if missing else ")"))
    return 0


def cmd_store(args) -> int:
    from store import maintenance

    store = open_store(args)
    if not store.exists():
        raise UsageError(f"no store at {_path(store.root)}")
    wait = lambda: print(f"waiting for the store lock on {_path(store.root)}: a make (or another store command) "  # noqa: E731
                         "holds it", flush=True)
    if args.store_cmd == "verify":
        rep = maintenance.verify(store, on_wait=wait)
        for d in rep.corrupt_objects:
            print(f"corrupt object {d} (not a readable file with that digest; moved to quarantine)")
        for e in rep.broken_entries:
            print(f"dropped result {e}")
        for r in rep.damaged_refs:
            print(f"damaged run record {r}: store gc refuses to run until the job's make rewrites it")
        print(f"checked {rep.objects_checked} objects, {rep.entries_checked} results: "
              + ("ok" if rep.ok else f"{len(rep.corrupt_objects)} corrupt objects, {len(rep.broken_entries)} broken "
                 f"results, {len(rep.damaged_refs)} damaged run records"))
        return 0 if rep.ok else 1
    if args.store_cmd == "gc":
        with store.session_lock(exclusive=True, on_wait=wait):
            gc_rep = maintenance.gc(store, dry_run=args.dry_run)
        verb = "would remove" if args.dry_run else "removed"
        for key in gc_rep.damaged:
            print(f"{verb} damaged result {key} (unreadable or malformed entry)")
        print(f"{verb} {len(gc_rep.entries)} results, {len(gc_rep.objects)} objects, {len(gc_rep.logs)} logs, "
              f"{gc_rep.bytes / 1e6:.1f} MB")
        return 0
    damaged: list[str] = []
    rows = maintenance.du(store, damaged)
    print(f"{'task':<44}{'results':>8}{'MB':>10}{'unique MB':>11}")
    for task, n, size, uniq in rows:
        print(f"{shown(task, 43):<44}{n:>8}{size / 1e6:>10.2f}{uniq / 1e6:>11.2f}")
    for key in damaged:
        print(f"damaged result {key} (unreadable or malformed entry; not counted): store verify drops it")
    return 0


COMMANDS = {"make": cmd_make, "explain": cmd_explain, "status": cmd_status, "export": cmd_export, "report": cmd_report, "store": cmd_store}


def main(argv: list[str] | None = None) -> int:
    """Run the command line; return the exit status."""
    parser = _parser(argv)
    args, extra = parser.parse_known_args(argv)
    # Targets may follow options (`make JOB --report r.json char1`); argparse leaves them over.
    if extra and hasattr(args, "targets") and not any(x.startswith("-") for x in extra):
        args.targets = [*args.targets, *extra]
    elif extra:
        parser.error(f"unrecognized arguments: {' '.join(extra)}")
    try:
        return COMMANDS[args.cmd](args) if args.cmd in COMMANDS else args.handler(args)
    except SpinupError as e:
        if args.verbose:
            import traceback

            traceback.print_exc()
        print(f"error: {shown(str(e), 2000)}", file=sys.stderr)  # a backstop: messages bound what they echo
        return e.exit_code
    except BrokenPipeError:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except KeyboardInterrupt:
        print("error: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # noqa: BLE001 - a bug in spinup itself: one line unless --verbose
        if args.verbose:
            raise
        print(f"error: internal error {type(e).__name__}: {shown(str(e), 400)} (rerun with --verbose for the traceback)",
              file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
