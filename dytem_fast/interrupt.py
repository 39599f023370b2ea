"""Ctrl-C inside one long kernel call (issue 15).

A kernel call that runs in the main thread holds off Python's SIGINT handler until it
returns: Python runs signal handlers only between bytecodes, and one ``run_point`` of
1e5 mesh cycles is a single call of many seconds. :func:`interruptible` runs the call in a
worker thread instead (the kernels release the GIL: ``nogil=True``), waits for it in the
main thread, where the KeyboardInterrupt does arrive, and on it sets the kernel's stop
flag (int64[1], read every ``STOP_POLL`` steps: the point ends with status INTERRUPTED
within milliseconds), waits for the call to return and re-raises. The result is the same call with
the same arguments: bit-identical to a call in the main thread.
"""
from __future__ import annotations

import queue
import threading
from typing import Callable, TypeVar

import numpy as np

T = TypeVar("T")

#: how often the waiting main thread wakes (s); the wait is interruptible in any case,
#: the timeout only bounds the latency on platforms where a lock wait is not
_WAIT = 0.1

#: one long-lived worker thread (a thread per call cost 120 us: a third of a short
#: point of simulate(), and the shooting solver makes many short kernel calls)
_jobs: queue.SimpleQueue = queue.SimpleQueue()
_worker: threading.Thread | None = None
_worker_lock = threading.Lock()


def _serve() -> None:
    while True:
        call, stop, box, done = _jobs.get()
        try:
            box["value"] = call(stop)
        except BaseException as exc:  # handed to the caller's thread
            box["error"] = exc
        finally:
            done.set()


def _ensure_worker() -> None:
    global _worker
    with _worker_lock:
        if _worker is None or not _worker.is_alive():
            _worker = threading.Thread(target=_serve, name="dytem-kernel", daemon=True)
            _worker.start()


#: the stop flag of every kernel call made outside the main thread (the continuation's
#: pools): no signal arrives in those threads, so the main thread that gets the Ctrl-C
#: sets it (stop_pool_calls) and a long run in a pool thread ends within milliseconds too
_POOL_STOP = np.zeros(1, np.int64)


def stop_pool_calls() -> None:
    """Stop every kernel call running outside the main thread (status INTERRUPTED)."""
    _POOL_STOP[0] = 1


def clear_pool_stop() -> None:
    """Let kernel calls outside the main thread run again (after their pool has ended)."""
    _POOL_STOP[0] = 0


def interruptible(call: Callable[[np.ndarray], T]) -> T:
    """``call(stop)`` with a fresh stop flag, Ctrl-C honoured while it runs.

    In the main thread the call runs in a daemon worker thread; a KeyboardInterrupt in
    the wait sets ``stop[0] = 1``, waits for the call to return (a second Ctrl-C does
    not wait: the worker is a daemon and ends with the process) and re-raises. Outside
    the main thread (sweeps' pools, Dask workers: no signal arrives there) it is a plain
    call with the pool flag (:func:`stop_pool_calls`). An exception of the call is raised
    in the caller's thread."""
    if threading.current_thread() is not threading.main_thread():
        return call(_POOL_STOP)
    stop = np.zeros(1, np.int64)
    box: dict = {}
    # an Event, not Thread.join: a join interrupted by Ctrl-C can leave the thread marked
    # as stopped while it still runs (seen with CPython 3.11), so a second join would not wait
    done = threading.Event()
    _ensure_worker()
    _jobs.put((call, stop, box, done))
    try:
        while not done.wait(_WAIT):
            pass
    except KeyboardInterrupt:
        stop[0] = 1
        done.wait()
        raise
    if "error" in box:
        raise box["error"]
    return box["value"]


#: attempted-step budgets up to this run in the calling thread, not through
#: :func:`interruptible`: its hand-over to the kernel's worker thread and back costs about
#: 30 us, a tenth of a short point of system C, and a run this short (at most about 0.1 s
#: to its budget at 0.3-0.5 us an attempted step) holds off Ctrl-C no longer than that
DIRECT_STEPS = 200_000


def interruptible_run(call: Callable[[np.ndarray], T], steps: int) -> T:
    """``call(stop)`` for a kernel run of at most ``steps`` attempted steps: in this thread
    with a fresh stop flag where the budget is at most :data:`DIRECT_STEPS` and this is
    the main thread (simulate()'s short points, the shooting solver's one-period runs),
    else :func:`interruptible`. The same call with the same arguments either way."""
    if steps <= DIRECT_STEPS and threading.current_thread() is threading.main_thread():
        return call(np.zeros(1, np.int64))
    return interruptible(call)
