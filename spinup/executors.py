"""Executors: where task specs run. Local worker processes (default) or a Dask distributed cluster.

Both run ``spinup.worker.execute`` on a spec and hand back a ``concurrent.futures.Future`` of its
result dict; workers publish straight into the shared store, so results never travel as bytes.

Runtime settings travel with each spec (`spec["runtime"]`, environment variables the worker sets
before the task runs) and are never part of a key: SPINUP_DEVICE (auto | cpu | cuda, where the
networks run) and SPINUP_THREADS (CPU threads per task).
"""

from __future__ import annotations

import concurrent.futures as cf
import queue as _queue
from typing import Any

from spinup.errors import UsageError

_EVENTS = None  # set in each local worker process by _init_worker


def _init_worker(events, threads: int, owner: int) -> None:
    import os

    global _EVENTS
    _EVENTS = events
    # Share the cores between the workers: torch with more threads than free cores slows its small
    # ops 20-40x (every parallel region waits for a descheduled thread). Not part of any task key.
    os.environ.setdefault("SPINUP_THREADS", str(threads))
    _die_with_owner(owner)


def _die_with_owner(owner: int) -> None:
    """Terminate this worker soon after the process that started the pool is gone (e.g. the CLI was
    SIGKILLed): a worker left in a long training task would otherwise hold a core for minutes."""
    import os
    import signal
    import threading
    import time

    def watch() -> None:
        while True:
            time.sleep(1.0)
            try:
                os.kill(owner, 0)
            except ProcessLookupError:
                os.kill(os.getpid(), signal.SIGTERM)
                return
            except PermissionError:  # alive, owned by someone else: cannot happen for our parent
                pass

    threading.Thread(target=watch, name="spinup-owner-watch", daemon=True).start()


def _emit(event: dict[str, Any]) -> None:
    if _EVENTS is not None:
        try:
            _EVENTS.put_nowait(event)
        except Exception:  # noqa: BLE001 - progress is best effort
            pass


def _run_local(spec: dict[str, Any]) -> dict[str, Any]:
    from spinup.worker import execute

    return execute(spec, emit=_emit)


def runtime_settings(device: str | None, threads: int | None) -> dict[str, str]:
    """Return the runtime environment every task of this run gets (the user's own settings win)."""
    import os

    out = {k: os.environ[k] for k in ("SPINUP_DEVICE", "SPINUP_THREADS") if os.environ.get(k)}
    if device:
        out["SPINUP_DEVICE"] = device
    if threads and "SPINUP_THREADS" not in out:
        out["SPINUP_THREADS"] = str(threads)
    return out


class LocalExecutor:
    """Run specs in up to `jobs` worker processes on this machine (started on first use)."""

    name = "local"

    def __init__(self, jobs: int = 1, device: str | None = None):
        if jobs < 1:
            raise UsageError(f"-j {jobs}: expected at least 1 worker")
        import os

        self.jobs = self.slots = jobs  # slots: how many specs the scheduler keeps in flight
        self.runtime = runtime_settings(device, max(1, (os.cpu_count() or 1) // jobs))
        self._pool: cf.ProcessPoolExecutor | None = None
        self._events: Any = None  # the workers' progress queue, once the pool starts

    def _start(self) -> cf.ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing as mp

            # forkserver: workers start from a clean process, not a fork of this threaded one.
            ctx = mp.get_context("forkserver")
            self._events = ctx.Queue()
            import os

            threads = max(1, (os.cpu_count() or 1) // self.jobs)
            self._pool = cf.ProcessPoolExecutor(self.jobs, mp_context=ctx, initializer=_init_worker,
                                                initargs=(self._events, threads, os.getpid()))
        return self._pool

    def submit(self, spec: dict[str, Any]) -> cf.Future:
        return self._start().submit(_run_local, {**spec, "runtime": self.runtime})

    def events(self) -> list[dict[str, Any]]:
        """Drain the progress events workers sent since the last call."""
        out: list[dict[str, Any]] = []
        while self._events is not None:
            try:
                out.append(self._events.get_nowait())
            except (_queue.Empty, OSError, ValueError):
                break
        return out

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor:
    """Run specs on a Dask distributed cluster: the one at `address`, or a LocalCluster of `workers`."""

    name = "dask"

    def __init__(self, address: str | None = None, workers: int = 2, device: str | None = None):
        import os

        # A remote cluster's cores are unknown here: only the user's own SPINUP_THREADS travels there.
        self.runtime = runtime_settings(device, None if address else max(1, (os.cpu_count() or 1) // workers))
        try:
            from distributed import Client, LocalCluster
        except ImportError:
            raise UsageError("--executor dask needs the dask extra: pip install 'spinup[dask]'") from None
        self._cluster = None
        self.slots = None if address else workers  # a remote cluster schedules its own queue
        if address:
            self.client = Client(address, timeout="10s")
        else:
            # One thread per worker: a task redirects its process's stdout/stderr to its log.
            self._cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                         dashboard_address=None, silence_logs=40)
            self.client = Client(self._cluster)

    def submit(self, spec: dict[str, Any]) -> cf.Future:
        from spinup.worker import execute

        fut: cf.Future = cf.Future()
        dfut = self.client.submit(execute, {**spec, "runtime": self.runtime}, pure=False, key=f"spinup-{spec['task']}-{spec['key']}")

        def done(d) -> None:
            try:
                fut.set_result(d.result())
            except Exception as e:  # noqa: BLE001 - surface worker loss as a failed future
                fut.set_exception(e)

        dfut.add_done_callback(done)
        fut._dask = dfut  # type: ignore[attr-defined]  # keep the dask future alive until it resolves
        return fut

    def events(self) -> list[dict[str, Any]]:
        return []

    def close(self) -> None:
        self.client.close()
        if self._cluster is not None:
            self._cluster.close()


def make_executor(kind: str, jobs: int, scheduler: str | None, device: str | None = None):
    """Return the executor named on the command line."""
    if kind == "local":
        if scheduler:
            raise UsageError("--scheduler is only meaningful with --executor dask")
        return LocalExecutor(jobs, device)
    if kind == "dask":
        return DaskExecutor(scheduler, workers=jobs if jobs > 1 else 2, device=device)
    raise UsageError(f"--executor {kind!r}: expected local or dask")
