"""The Dask backend of :func:`dytem_fast.store.run_sweep`: chunks of grid points as tasks
(:class:`~dytem_fast.backends.base.Backend`).

What travels (issue 17): the grid's *spec* (:class:`~dytem_fast.sweeper.LazyGrid`: the
cases' systems and mesh tables, the varied values, the speeds, the settings; about 12 kB
for System C) goes once to every worker (``Client.scatter`` with ``broadcast`` and
``hash``: content-addressed), and a task carries its chunk number and its first and
end grid rows. The worker builds its chunk's variants from the spec
(``LazyGrid.chunk``: the same code as a grid built whole, so the same kernel inputs bit
for bit; each distinct mesh rebuild once per worker process), calls
``sweeper.run_grid`` with N threads over the GIL-free kernel, builds the chunk's rows
and returns the part's Parquet bytes (:func:`~dytem_fast.backends.jobs.encode_part`);
the client only writes them (workers need neither the sweep file, nor its system
files, nor the output folder: no shared file system). Shipping the spec's objects
rather than the sweep text means the workers compute from exactly the inputs a local
run uses (results equal bit for bit on the same CPU type) without reading files that
may not exist on a worker host; the client never builds every variant.

Submission is a sliding window (twice the cluster's Dask threads, counted by
``Client.nthreads`` at most every SLOTS_REFRESH_S, costliest chunks first), filled in
batches of at least SUBMIT_BATCH chunks (one ``Client.map`` call each), and results
come back with their completion (``as_completed(with_results=True)``), so the client
and the scheduler hold only the chunks in flight, and no call per task asks the
scheduler anything whose reply grows with the cluster. A worker lost
mid-task is handled by Dask (its tasks go to other workers, ``allowed-failures`` times);
a chunk that still fails is reported at the end, the other chunks are written, and
``--resume`` retries it. A task refuses to run on a worker whose dytem_fast, numba or
numpy version differs from the client's (the results would not be the same bits).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import os
import re
import signal
import threading
import time
from urllib.parse import urlparse

import numpy as np

from ..errors import ValidationError
from .base import IncompleteSweep
from .jobs import encode_part

#: how long the client trusts its count of the cluster's Dask threads, s: the submission
#: window follows workers that join or leave without asking the scheduler per task
SLOTS_REFRESH_S = 5.0
#: how often the client looks for finished chunks (and for a Ctrl-C), s. Each look that
#: finds some costs a gather and a refill whatever their number, so a longer interval
#: takes more chunks a look where they finish slowly (a few a second); it costs no
#: compute: the window keeps a second chunk queued on every Dask thread, so a worker
#: that finishes one starts the next at once (0.02 s: 2.0 ms of client CPU a task in the
#: dry run of issue 17, where tasks finished at 15 a second)
POLL_S = 0.1
#: chunks submitted at once (one client.map call) once the window has that much room
SUBMIT_BATCH = 64


#: local:N at most this many worker processes
MAX_LOCAL_WORKERS = 1024
_ADDRESS = re.compile(r"(?:(tcp|tls)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9][A-Za-z0-9.\-]*):(\d{1,5})")


def parse_scheduler(scheduler: str) -> tuple[str, int | None]:
    """("local", n) for ``local`` / ``local:N``, else ("address", None) for
    ``tcp://HOST:PORT``, ``tls://HOST:PORT`` or ``HOST:PORT`` (tcp)."""
    s = str(scheduler).strip()
    m = re.fullmatch(r"local(?::(\d+))?", s)
    if m:
        n = int(m.group(1)) if m.group(1) else None
        if n is not None and not 1 <= n <= MAX_LOCAL_WORKERS:
            raise ValidationError("scheduler", s, f"local:N needs 1 <= N <= {MAX_LOCAL_WORKERS} "
                                                  "worker processes")
        return "local", n
    if s.startswith("inproc://"):  # a scheduler in this process (tests, embedding)
        return "address", None
    m = _ADDRESS.fullmatch(s)
    if not m or not 1 <= int(m.group(3)) <= 65535:
        raise ValidationError("scheduler", s, "must be local, local:N, tcp://HOST:PORT or "
                                              "tls://HOST:PORT (a Dask scheduler, port 1-65535)")
    return "address", None


def is_local_address(scheduler: str) -> bool:
    """Whether a scheduler address names this machine (loopback or its own name)."""
    import socket

    if str(scheduler).strip().startswith("inproc://"):
        return True
    host = _ADDRESS.fullmatch(str(scheduler).strip()).group(2).strip("[]")
    if host in ("localhost", socket.gethostname(), socket.getfqdn()):
        return True
    try:
        import ipaddress

        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _import_distributed():
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ValidationError("scheduler", "dask", "needs dask.distributed: "
                                                   "pip install 'dask[distributed]'") from None


def _affinity_cores() -> int:
    from ..sweeper import default_threads

    return default_threads()


def _host(address: str) -> str:
    return urlparse(address).hostname or address


class DaskBackend:
    """A connected Dask client (and the LocalCluster it started, if any)
    (:class:`~dytem_fast.backends.base.Backend`)."""

    def __init__(self, client, cluster=None, label: str = ""):
        self.client = client
        self.cluster = cluster
        self.name = label
        self._nthreads: dict = {}
        self._asked = -math.inf

    # ---- the cluster
    def nthreads(self, max_age: float = SLOTS_REFRESH_S) -> dict:
        """Dask threads per worker address, asked of the scheduler at most every
        ``max_age`` seconds (``Client.nthreads``: a reply of a few bytes per worker,
        where ``scheduler_info`` sends every worker's full record)."""
        now = time.monotonic()
        if now - self._asked >= max_age or not self._nthreads:
            self._nthreads = {a: int(n) for a, n in self.client.nthreads().items()}
            self._asked = now
        return self._nthreads

    def host_share(self) -> dict[str, int]:
        """Dask threads per host (tasks that can run at once on it)."""
        share: dict[str, int] = {}
        for addr, n in self.nthreads().items():
            h = _host(addr)
            share[h] = share.get(h, 0) + n
        return share

    def slots(self) -> int:
        """The cluster's Dask threads (cached for SLOTS_REFRESH_S)."""
        return max(1, sum(self.nthreads().values()))

    def cores(self) -> int:
        """Cores of the cluster: per host, the largest affinity a worker reports."""
        try:
            per_worker = self.client.run(_affinity_cores)
        except Exception:
            return self.slots()
        per_host: dict[str, int] = {}
        for addr, c in per_worker.items():
            h = _host(addr)
            per_host[h] = max(per_host.get(h, 0), int(c))
        return max(1, sum(per_host.values()))

    def close(self) -> None:
        """Close the client, and the LocalCluster this backend started. Shutting down our own
        cluster is quiet: a worker whose scheduler closes during its heartbeat logs a
        traceback (harmless, and alarming after a Ctrl-C), so the parent's distributed
        loggers are held at CRITICAL meanwhile (the workers' by :func:`_quiet_worker_logs`)."""
        if self.cluster is None:
            self.client.close()
            return
        parent = logging.getLogger("distributed")
        level = parent.level
        parent.setLevel(logging.CRITICAL)
        try:
            self.client.close()
        finally:
            try:
                self.cluster.close()
            finally:
                parent.setLevel(level)

    # ---- the run
    def run(self, job, grid, plan, todo: list[int], *, threads: int | None, on_part,
            on_points, categories: dict, identity: dict) -> None:
        """Run the chunks ``todo``; each task returns its part's Parquet bytes
        (:func:`~dytem_fast.backends.jobs.encode_part` with ``identity``, the label
        columns typed with ``categories``), and ``on_part(i, data)`` and
        ``on_points(points of the chunk)`` are called in this thread as each finishes.
        Raises :class:`~dytem_fast.backends.base.IncompleteSweep` naming the chunks that
        failed, after all the others are done."""
        from distributed import as_completed

        client = self.client
        grid_arg, shared = self._scatter(grid, _Shared(job, threads, self.host_share(), versions(),
                                                       categories, identity))
        order = sorted(todo, key=lambda i: -_rows_cost(grid, plan.rows(i)))
        pending = list(reversed(order))  # popped from the end: costliest first
        futures: dict = {}
        # the finished futures come back in batches, and each batch's results are fetched
        # with one gather (one request per worker holding some); with_results=True fetched
        # every result on its own, most of the client's CPU per task (issue 17)
        ac = as_completed(loop=client.loop)
        failures: list[tuple[int, BaseException]] = []

        def submit(count: int) -> None:
            """The next ``count`` chunks as one client.map call: one message to the
            scheduler for the batch, whatever its size."""
            batch = [pending.pop() for _ in range(min(count, len(pending)))]
            if not batch:
                return
            spans = [plan.span(i) for i in batch]
            futs = client.map(_chunk_task, batch, [s[0] for s in spans], [s[1] for s in spans],
                              key=[f"dytem-chunk-{plan.key}-{i:06d}" for i in batch],
                              pure=False, retries=1, grid=grid_arg, shared=shared)
            for i, fut in zip(batch, futs):
                futures[fut.key] = (i, fut)
            ac.update(futs)

        def fill() -> None:  # the window follows the cluster as workers join or leave
            room = 2 * self.slots() + 2 - len(futures)
            if room > 0 and (room >= SUBMIT_BATCH or len(futures) < self.slots()):
                submit(room)

        def take(fut, data) -> None:
            if data is None and fut.status == "pending":  # its result was lost: computed again
                ac.add(fut)
                return
            i, _ = futures.pop(fut.key)
            if fut.status != "finished" or not isinstance(data, bytes):
                try:  # KilledWorker, or an error inside the task
                    exc = fut.exception()
                except BaseException as err:  # cancelled
                    exc = err
                failures.append((i, exc))
            else:
                on_part(i, data)
                first, end = plan.span(i)
                on_points(end - first)
            fut.release()

        with _deferred_sigint() as interrupted:
            try:
                fill()
                while futures:
                    if interrupted.is_set():
                        raise KeyboardInterrupt
                    batch = _with_results(client, ac.next_batch(block=False))
                    if not batch:
                        time.sleep(POLL_S)
                    for fut, data in batch:  # Ctrl-C: no part after the one being written
                        if interrupted.is_set():  # (the others: computed again by --resume)
                            break
                        take(fut, data)
                    if batch:
                        fill()
            finally:
                left = [f for _, f in futures.values()]
                if left:
                    client.cancel(left)
        if failures:
            raise _incomplete(failures, plan)

    def _scatter(self, grid, shared: "_Shared") -> tuple:
        """(the grid's future, the shared arguments' future), each sent once to every
        worker, content-addressed (hash=True: a resume or a second sweep of the same grid
        reuses them; a worker that joins later fetches them from a peer); each worker
        builds only its chunks' variants from the grid's spec. Given to client.map as
        plain keyword arguments, the shared ones were pickled into every task (the label
        categories are pandas Index objects): client CPU per task (issue 17)."""
        [grid_arg, shared_arg] = self.client.scatter([grid, shared], broadcast=True, hash=True)
        return grid_arg, shared_arg


def _incomplete(failures: list, plan) -> IncompleteSweep:
    """The error of a run whose chunks ``failures`` ((chunk, exception)) failed."""
    failures.sort(key=lambda f: f[0])
    i, exc = failures[0]
    rows = plan.rows(i)
    return IncompleteSweep(f"{len(failures)} chunk(s) failed on the cluster; first: chunk {i} "
                           f"(grid points {rows[0]}-{rows[-1]}): {type(exc).__name__}: {exc}. "
                           "The other chunks are written; rerun with --resume to retry.")


def _with_results(client, futures: list) -> list[tuple]:
    """(future, result or None) of finished futures, the results of those that succeeded
    fetched by one ``Client.gather``; should that fail (a worker holding a result was lost
    meanwhile: Dask computes it again, or gives up), each is fetched on its own and one
    that fails is paired with None (:meth:`DaskBackend.run` reports its exception)."""
    ok = [f for f in futures if f.status == "finished"]
    try:
        got = dict(zip((f.key for f in ok), client.gather(ok))) if ok else {}
    except Exception:
        got = {}
        for f in ok:
            try:
                got[f.key] = client.gather(f)
            except Exception:
                pass
    return [(f, got.get(f.key)) for f in futures]


def _rows_cost(grid, rows) -> float:
    """The scheduling cost of a chunk (costliest first): of a lazy grid without building
    its variants."""
    if hasattr(grid, "rows_cost"):
        return grid.rows_cost(rows)
    return float(grid.cost()[rows].sum())


@contextlib.contextmanager
def _deferred_sigint():
    """Ctrl-C while chunks run: the handler only sets the event, and :meth:`DaskBackend.run`
    raises KeyboardInterrupt at its next poll. A KeyboardInterrupt raised inside one of
    the client's blocking calls (``distributed.utils.sync``) makes its cancel callback
    fail with a NameError traceback on the event loop (distributed 2026.11), and it could
    interrupt the write of a part. A second Ctrl-C raises at once. Outside the main
    thread, or under a handler that is not Python's default, nothing changes."""
    event = threading.Event()
    if (threading.current_thread() is not threading.main_thread()
            or signal.getsignal(signal.SIGINT) is not signal.default_int_handler):
        yield event
        return

    def handler(signum, frame):
        if event.is_set():  # a second Ctrl-C: stop now, wherever the client is
            signal.signal(signal.SIGINT, old)
            raise KeyboardInterrupt
        event.set()

    old = signal.signal(signal.SIGINT, handler)
    try:
        yield event
    finally:
        signal.signal(signal.SIGINT, old)


@contextlib.contextmanager
def _workers_ignore_sigint():
    """Worker processes started inside inherit SIGINT ignored: Ctrl-C in a terminal goes to
    the whole process group, and only the client should stop (it closes the cluster)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, old)


def connect(scheduler: str, timeout: float = 30.0, security: dict | None = None,
            notify=None) -> DaskBackend:
    """Connect to a scheduler address (waiting up to ``timeout`` s), or start a
    LocalCluster of N single-threaded worker processes for ``local[:N]`` (default N:
    the cores available). ``security``: the TLS files of a ``tls://`` address
    (``tls_ca_file``, ``tls_client_cert``, ``tls_client_key``); ``notify`` gets a
    warning line when the address is not on this machine."""
    kind, n = parse_scheduler(scheduler)
    if kind == "address":
        tls = str(scheduler).strip().startswith("tls://")
        if tls and not security:
            raise ValidationError("scheduler", scheduler, "a tls:// scheduler needs its certificates "
                                  "(--tls-ca-file, --tls-cert, --tls-key)")
        if not is_local_address(scheduler) and notify is not None:
            notify(f"the scheduler {scheduler} is not on this machine: the sweep's inputs and "
                   f"results travel over the network{'' if tls else ' unencrypted (tls:// encrypts them)'}")
    _import_distributed()
    from distributed import Client, LocalCluster

    if kind == "local":
        from ..sweeper import default_threads

        cores = default_threads()
        n = n or cores
        with _workers_ignore_sigint():
            cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                   dashboard_address=":0", silence_logs=logging.ERROR)
        try:
            client = Client(cluster)
            client.register_plugin(_quiet_worker_logs(), name="dytem-quiet-logs")
        except BaseException:
            cluster.close()
            raise
        return DaskBackend(client, cluster, label=f"dask local:{n}")
    sec = None
    if security:
        from distributed.security import Security

        sec = Security(require_encryption=True, **{k: v for k, v in security.items() if v})
    try:
        client = Client(scheduler, timeout=f"{float(timeout)}s", security=sec)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise ValidationError("scheduler", scheduler, f"cannot connect to the Dask scheduler ({exc})") from None
    try:
        client.wait_for_workers(1, timeout=timeout)
    except (OSError, TimeoutError):
        client.close()
        raise ValidationError("scheduler", scheduler, f"no Dask worker joined within {timeout:g} s; "
                              f"start one on each host: dask worker {scheduler}") from None
    return DaskBackend(client, None, label=f"dask {scheduler}")


# -------------------------------------------------------------- on the worker
def _quiet_worker_logs():
    """A worker plugin for the processes of our own LocalCluster, also those the nanny
    starts later (after a worker was lost). Their distributed loggers report ERROR and
    above (as ``silence_logs`` does for the cluster's own loggers), less the
    scheduler-gone-during-heartbeat traceback that every shutdown can print; and they
    ignore SIGINT. Ctrl-C in a terminal signals the whole process group, and only the
    client should stop (it closes the cluster): the first workers inherit SIGINT ignored
    (:func:`_workers_ignore_sigint`), a later one is set so here (the plugin runs on the
    worker's event loop, in its main thread). Workers of a user's cluster are left as
    they are."""
    from distributed import WorkerPlugin

    class LocalWorker(WorkerPlugin):
        def setup(self, worker):
            logging.getLogger("distributed").setLevel(logging.ERROR)
            logging.getLogger("distributed.worker").addFilter(_no_heartbeat_noise)
            if threading.current_thread() is threading.main_thread():
                signal.signal(signal.SIGINT, signal.SIG_IGN)

    return LocalWorker()


def _no_heartbeat_noise(record: logging.LogRecord) -> bool:
    """False for the traceback a worker logs when the scheduler closes during its
    heartbeat (distributed.worker, "Failed to communicate with scheduler during
    heartbeat."): harmless at shutdown, and the worker closes itself."""
    return not str(record.msg).startswith("Failed to communicate with scheduler during heartbeat")


def task_threads(requested: int | None, host_share: dict | None) -> int:
    """Threads for one task: ``requested``, else DYTEM_THREADS or NUMBA_NUM_THREADS from
    the worker's environment, else the worker's cores / the Dask threads on its host."""
    if requested:
        return int(requested)
    for var in ("DYTEM_THREADS", "NUMBA_NUM_THREADS"):
        val = os.environ.get(var)
        if val and val.isdigit() and int(val) >= 1:
            return int(val)
    cores = _affinity_cores()
    try:
        from distributed import get_worker

        w = get_worker()
        share = (host_share or {}).get(_host(w.address)) or w.state.nthreads
    except Exception:
        share = 1
    return max(1, cores // max(1, int(share)))


def versions() -> dict:
    """The versions that decide the results' bits: a worker must match the client."""
    import numba
    import numpy

    from .. import __version__

    return {"dytem_fast": __version__, "numba": numba.__version__, "numpy": numpy.__version__}


@dataclasses.dataclass(frozen=True)
class _Shared:
    """What every task of a run shares besides the grid (scattered once per worker):
    the job, the threads asked for, the Dask threads per host, the client's versions,
    the label categories and the parts' identity."""

    job: object
    threads: int | None
    host_share: dict
    client_versions: dict
    categories: dict
    identity: dict


def _chunk_task(i, start, stop, *, grid, shared: _Shared):
    """Chunk ``i`` (grid rows [start, stop)) on a worker: its variants built from the
    grid's spec (:meth:`~dytem_fast.sweeper.LazyGrid.chunk`), the same kernel, job and
    part encoding as a local run (:mod:`dytem_fast.backends.jobs`); returns the part's
    Parquet bytes."""
    mine = versions()
    if mine != shared.client_versions:
        raise RuntimeError(f"this worker runs {mine}, the client {shared.client_versions}: install "
                           "the same versions on every worker host (results must be identical)")
    rows = np.arange(start, stop, dtype=np.int64)
    n = task_threads(shared.threads, shared.host_share)
    job = shared.job
    df, extra = job.compute(job.chunk_grid(grid, rows), rows, threads=n,
                            categories=shared.categories)
    return encode_part(df, {**shared.identity, **extra, "chunk": int(i)})
