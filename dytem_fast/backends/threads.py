"""The threads backend: the chunks of a sweep one after the other on this machine, each
on all its threads (the blocks of a chunk are shared dynamically, so the tail of a
chunk is short)."""

from __future__ import annotations

import threading
from typing import Callable

import numpy as np

from ..errors import ValidationError
from ..interrupt import clear_pool_stop, stop_pool_calls
from .jobs import encode_part


class ThreadBackend:
    """Local threads (:class:`~dytem_fast.backends.base.Backend`)."""

    name = "threads"

    def cores(self) -> int:
        from ..sweeper import default_threads

        return default_threads()

    def slots(self) -> int:
        return 1  # one chunk at a time, on every core

    def close(self) -> None:
        pass

    def run(self, job, grid, plan, todo: list[int], *, threads: int | None,
            on_part: Callable[[int, bytes], None], on_points: Callable[[int], None],
            categories: dict, identity: dict) -> None:
        """Run in a helper thread; Ctrl-C in the calling (main) thread sets ``stop``, the
        kernel's stop flag and that of the continuation's pools: the points running end
        within a few hundred steps (status INTERRUPTED), the chunk is not written, the
        chunks written before are kept."""
        threads = self.cores() if threads is None else int(threads)
        if threads < 1:
            raise ValidationError("threads", threads, "must be >= 1")
        stop = threading.Event()
        flag = np.zeros(1, np.int64)  # read by the kernel: Ctrl-C ends even a long point at once
        errors: list[BaseException] = []

        def loop():
            try:
                for i in todo:
                    if stop.is_set():
                        return
                    rows = plan.rows(i)
                    got = job.compute(job.chunk_grid(grid, rows), rows, threads=threads,
                                      categories=categories, stop=stop, stop_flag=flag,
                                      on_points=on_points)
                    if got is None or stop.is_set():
                        return
                    df, extra = got
                    on_part(i, encode_part(df, {**identity, **extra, "chunk": i}))
            except BaseException as exc:  # re-raised in the main thread
                errors.append(exc)
            finally:
                finished.set()

        # An Event, not Thread.join: a join interrupted by Ctrl-C can mark the thread stopped
        # while it still runs (CPython's bpo-45274 handling releases the running thread's
        # lock), and a second join then returns at once, before the part being written is
        # complete; the interpreter's exit would kill it halfway.
        finished = threading.Event()
        worker = threading.Thread(target=loop, name="dytem-sweep", daemon=True)
        worker.start()
        try:
            while not finished.wait(0.1):
                pass
        except BaseException:
            stop.set()
            flag[0] = 1  # the points running end within a few hundred steps, unwritten
            stop_pool_calls()  # ... and the kernel runs of a continuation's pools
            finished.wait()
            clear_pool_stop()
            raise
        if errors:
            raise errors[0]
