"""The Dask backend of :func:`dytem_fast.store.run_sweep`: chunks of grid points as tasks
(:class:`~dytem_fast.backends.base.Backend`).

What travels: each task gets only the system variants its chunk uses
(:meth:`Grid.chunk`: their kernel inputs and ISO views, renumbered; per point its
variant index and mesh frequency, 16 B) and its rows' labels (slices of numpy columns);
the concatenated mesh tables go once to every worker (``Client.scatter`` with
``broadcast`` and ``hash``: content-addressed). So a task's bytes follow its chunk, not
the grid: a chunk of 2000 points of a 10^5-variant grid is about 150 kB (669 kB for 200
points of 1000 variants before issue 17, when every task carried every variant). The
worker wraps them in a :class:`~dytem_fast.sweeper.Grid`, calls ``sweeper.run_grid`` with
N threads over the GIL-free kernel, builds the chunk's rows and returns the part's
Parquet bytes (:func:`~dytem_fast.backends.jobs.encode_part`); the client only writes them
(workers need neither the sweep file, nor its system files, nor the output folder: no
shared file system). Shipping the arrays rather than the sweep text means the workers
compute from exactly the bytes a local run uses (results equal bit for bit on the same
CPU type) without reading files that may not exist on a worker host.

Submission is a sliding window (twice the cluster's Dask threads, counted by
``Client.nthreads`` at most every SLOTS_REFRESH_S, costliest chunks first), so the
client and the scheduler hold only the chunks in flight. A worker lost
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
#: how often the client looks for finished chunks (and for a Ctrl-C), s
POLL_S = 0.02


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
        labels = label_columns(grid.labels, grid.variant, grid.fmesh)
        # the mesh tables once per worker, content-addressed (hash=True: a resume or a
        # second sweep of the same tables reuses them); a worker that joins later fetches
        # them from a peer
        tables_arg = client.scatter(list(grid.tables), broadcast=True, hash=True)
        share = self.host_share()
        vers = versions()
        cost = grid.cost()
        order = sorted(todo, key=lambda i: -float(cost[plan.rows(i)].sum()))
        pending = iter(order)
        futures: dict = {}
        ac = as_completed(loop=client.loop)  # not default_client(): another Client may be the default
        failures: list[tuple[int, BaseException]] = []

        def submit_next() -> bool:
            i = next(pending, None)
            if i is None:
                return False
            # only the chunk's variants and its rows' labels (the tables were sent once)
            rows = plan.rows(i)
            payload = dataclasses.replace(grid.chunk(rows, labels=False), tables=None)
            lab = task_labels(labels, rows, np.unique(grid.variant[rows]))
            fut = client.submit(_chunk_task, job, payload, lab, tables_arg, threads, share, vers,
                                categories, {**identity, "chunk": i}, (int(rows[0]), int(rows[-1]) + 1),
                                key=f"dytem-chunk-{plan.key}-{i:06d}", pure=False, retries=1)
            futures[fut.key] = (i, fut)
            ac.add(fut)
            return True

        def fill() -> None:  # the window follows the cluster as workers join or leave
            window = 2 * self.slots() + 2
            while len(futures) < window and submit_next():
                pass

        def take(fut) -> None:
            i, _ = futures.pop(fut.key)
            try:
                data = fut.result()
            except Exception as exc:  # KilledWorker, or an error inside the task
                failures.append((i, exc))
            else:
                on_part(i, data)
                on_points(int(plan.rows(i).size))
            fut.release()

        with _deferred_sigint() as interrupted:
            try:
                fill()
                while not ac.is_empty():
                    if interrupted.is_set():
                        for fut in ac.next_batch(block=False):  # finished chunks are kept
                            take(fut)
                        raise KeyboardInterrupt
                    batch = ac.next_batch(block=False)
                    if not batch:
                        time.sleep(POLL_S)
                    for fut in batch:
                        take(fut)
                        fill()
            finally:
                left = [f for _, f in futures.values()]
                if left:
                    client.cancel(left)
        if failures:
            i, exc = failures[0]
            rows = plan.rows(i)
            raise IncompleteSweep(f"{len(failures)} chunk(s) failed on the cluster; first: chunk {i} "
                                  f"(grid points {rows[0]}-{rows[-1]}): {type(exc).__name__}: {exc}. "
                                  "The other chunks are written; rerun with --resume to retry.")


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


def label_columns(labels, variant: np.ndarray, fmesh: np.ndarray) -> dict:
    """The grid's row labels, made once per run, as {column: (kind, values, categories)}:
    text columns as category codes; a column that is one value per system variant (the
    case, the model, every varied parameter) as that value per variant (``"variant"``),
    the mesh frequency, where it equals the kernel's ``fmesh``, as a reference to it
    (``"fmesh"``), anything else per point (``"point"``). A task then carries its
    variants' values and per point only what varies with the point (the speed)."""
    import pandas as pd

    first = np.unique(variant, return_index=True)[1]  # the first row of every variant
    out = {}
    for col in labels.columns:
        v = labels[col]
        cats = None
        if v.dtype.kind in "fiub":
            arr = v.to_numpy()
        else:
            cat = pd.Categorical(v)
            arr, cats = np.asarray(cat.codes), list(cat.categories)
        if arr.dtype == fmesh.dtype and arr.tobytes() == fmesh.tobytes():
            out[col] = ("fmesh", None, cats)
        elif arr[first][variant].tobytes() == arr.tobytes():  # bit for bit, NaN included
            out[col] = ("variant", arr[first], cats)
        else:
            out[col] = ("point", arr, cats)
    return out


def task_labels(cols: dict, rows: np.ndarray, used: np.ndarray) -> dict:
    """The labels of a task's ``rows`` (whose variants are ``used``, sorted) from
    :func:`label_columns`: per-variant values of its variants, per-point slices."""
    out = {}
    for col, (kind, arr, cats) in cols.items():
        if kind == "variant":
            arr = arr[used]
        elif kind == "point":
            arr = arr[rows[0]:rows[-1] + 1]
        out[col] = (kind, arr, cats)
    return out


def _labels_frame(cols: dict, variant: np.ndarray, fmesh: np.ndarray):
    """The inverse of :func:`task_labels` on the worker (``variant``: the chunk's local
    variant index of every point, ``fmesh`` its mesh frequencies)."""
    import pandas as pd

    data = {}
    for col, (kind, arr, cats) in cols.items():
        v = fmesh if kind == "fmesh" else arr[variant] if kind == "variant" else arr
        data[col] = v if cats is None else pd.Categorical.from_codes(v, categories=cats)
    return pd.DataFrame(data)


def _chunk_task(job, payload, labels, tables, threads, host_share, client_versions, categories,
                identity, span):
    """One chunk on a worker: the same kernel, job and part encoding as a local run
    (:mod:`dytem_fast.backends.jobs`); returns the part's Parquet bytes."""
    mine = versions()
    if mine != client_versions:
        raise RuntimeError(f"this worker runs {mine}, the client {client_versions}: install the "
                           "same versions on every worker host (results must be identical)")

    grid = dataclasses.replace(payload, tables=tuple(tables),
                               labels=_labels_frame(labels, payload.variant, payload.fmesh))
    n = task_threads(threads, host_share)
    rows = np.arange(span[0], span[1], dtype=np.int64)
    df, extra = job.compute(grid, rows, threads=n, categories=categories)
    return encode_part(df, {**identity, **extra})
