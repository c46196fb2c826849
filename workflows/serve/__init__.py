"""`spinup serve [DIR] [--port N]`: the browser workflow over a project folder (docs/serve.md).

Upload a drawing, brush its mask, drag its joints, pick motions and cameras, press Animate: the
server writes DIR/job.toml and runs `spinup make` of it through the engine into DIR/.spinup, so the
same folder also works from the command line. The web stack is imported only when serving.
"""

from __future__ import annotations

from pathlib import Path

DEFAULT_PORT = 8765


def command(add_parser) -> None:
    """Add `spinup serve` to the CLI's subcommands."""
    sv = add_parser("serve", help="a local web app: upload a drawing, fix its mask and joints, animate it")
    sv.add_argument("dir", type=Path, nargs="?", default=Path("."), metavar="DIR",
                    help="project folder: drawings, job.toml and the store (default: the current folder)")
    sv.add_argument("--port", type=int, default=DEFAULT_PORT, help=f"port on 127.0.0.1 (default {DEFAULT_PORT})")
    sv.add_argument("-j", "--jobs", type=int, default=2, help="tasks run at once per build (default 2)")
    sv.set_defaults(handler=run_serve)


def run_serve(args) -> int:
    """Serve DIR on 127.0.0.1 until interrupted."""
    from spinup.errors import UsageError

    if not 0 < args.port < 65536:
        raise UsageError(f"--port {args.port}: expected 1-65535")
    if getattr(args, "store", None) is not None:
        raise UsageError(f"--store {args.store}: serve keeps its store in DIR/.spinup; expected no --store")
    if args.dir.exists() and not args.dir.is_dir():
        raise UsageError(f"{args.dir}: is a file; expected a project folder")
    import uvicorn

    from workflows.serve.app import create_app

    app = create_app(args.dir, jobs=args.jobs)
    print(f"spinup serve: http://127.0.0.1:{args.port}/  (project {app.state.project.root}; Ctrl-C stops)", flush=True)
    uvicorn.run(app, host="127.0.0.1", port=args.port, log_level="warning")
    return 0
