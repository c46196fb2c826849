"""The scheduler keeps only as many tasks in flight as the executor has slots, first target first (issue 18):
the first character's first clip finishes before the last character starts."""

from __future__ import annotations

import concurrent.futures as cf
import threading

from conftest import TextJob


class SlotExecutor:
    """Run specs on `slots` threads in this process, recording the order and the most running at once."""

    def __init__(self, slots: int):
        self.slots = slots
        self.pool = cf.ThreadPoolExecutor(slots)
        self.order: list[tuple[str, str]] = []
        self.lock = threading.Lock()
        self.now = self.most = 0

    def submit(self, spec):
        from spinup.worker import execute

        self.order.append((spec["task"], spec["target"]))

        def run():
            with self.lock:
                self.now += 1
                self.most = max(self.most, self.now)
            try:
                return execute(spec)
            finally:
                with self.lock:
                    self.now -= 1

        return self.pool.submit(run)

    def events(self):
        return []

    def close(self):
        self.pool.shutdown()


def test_first_target_first_and_never_more_than_the_slots(tmp_path):
    from spinup import runs
    from store import Store

    job = TextJob(tmp_path, chars=("a", "b", "c", "d"), motions=("walk",))
    ex = SlotExecutor(1)
    runs.make(runs.load(job.path), Store(tmp_path / ".spinup"), ex, lambda e: None)
    assert len(ex.order) == 13 and ex.most == 1
    first_clip = ex.order.index(("wf_join", "a/walk"))
    assert first_clip < ex.order.index(("wf_strip", "c")) and first_clip < ex.order.index(("wf_strip", "d"))

    ex2 = SlotExecutor(2)
    job.params["wf_upper"] = "repeat = 2"
    job.write()
    runs.make(runs.load(job.path), Store(tmp_path / ".spinup"), ex2, lambda e: None)
    assert ex2.most == 2 and len(ex2.order) == 8  # only the wf_upper changes and what follows re-run
    assert ex2.order.index(("wf_join", "a/walk")) < ex2.order.index(("wf_upper", "c"))
    ex.close()
    ex2.close()
