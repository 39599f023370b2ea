"""The Dask backend on a real LocalCluster: same rows bit for bit as a local run, and a
worker killed mid-sweep or an interrupted client loses and duplicates nothing."""

from __future__ import annotations

import os
import signal

import pytest

distributed = pytest.importorskip("distributed")

from dytem_fast import store  # noqa: E402
from dytem_fast.backends.dask import connect, parse_scheduler, task_threads  # noqa: E402
from dytem_fast.errors import ValidationError  # noqa: E402
from dytem_fast.results import read_results  # noqa: E402
from dytem_fast.storage.parts import _read_checked  # noqa: E402
from dytem_fast.store import run_sweep  # noqa: E402

from test_store import TINY, Interrupt, interrupt_after, reference, same_rows, write_sweep  # noqa: E402


@pytest.fixture(scope="module")
def cluster():
    """Two single-threaded worker processes (what `dask worker --nthreads 1` gives)."""
    import logging

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=":0", silence_logs=logging.ERROR) as c:
        yield c


@pytest.fixture
def client(cluster):
    with distributed.Client(cluster) as c:
        yield c
        c.wait_for_workers(2, timeout=60)  # leave the cluster whole for the next test


def test_cluster_rows_equal_a_local_run(tmp_path, cluster, client):
    path = write_sweep(tmp_path)
    s = run_sweep(path, tmp_path / "dask.parquet", scheduler=cluster.scheduler_address,
                  chunk_points=5)
    assert s.backend.startswith("dask") and (s.points, s.chunks, s.computed) == (24, 5, 5)
    local = run_sweep(path, tmp_path / "local.parquet", chunk_points=7, threads=2)
    a, b = read_results(s.path), read_results(local.path)
    same_rows(a, b)  # bit for bit, whatever the chunking and the backend
    same_rows(a, reference(path))
    assert a.dtypes.equals(b.dtypes)


#: 2 systems x 3 backlash values x 12 speeds = 72 points of 6 system variants
VARIANTS = TINY.replace("num = 6", "num = 12").replace("[0.0, 1e-4]", "[0.0, 5e-5, 1e-4]")


@pytest.fixture(scope="module")
def threads_rows(tmp_path_factory):
    folder = tmp_path_factory.mktemp("threads")
    path = write_sweep(folder, template=VARIANTS)
    return path, read_results(run_sweep(path, folder / "threads.parquet", threads=2).path)


@pytest.mark.parametrize("chunk", [1, 7, 64])
def test_any_chunking_on_the_cluster_equals_threads(tmp_path, cluster, client, threads_rows, chunk):
    """Tasks carry only their chunk's variants (renumbered): every chunking gives the
    threads' rows bit for bit."""
    path, expected = threads_rows
    s = run_sweep(path, tmp_path / "dask.parquet", scheduler=cluster.scheduler_address,
                  chunk_points=chunk)
    assert s.chunks == -(-72 // chunk)
    df = read_results(s.path)
    same_rows(df, expected)
    assert df.dtypes.equals(expected.dtypes)


@pytest.mark.parametrize("scheduler", ["local:1", "local:2"])
def test_local_clusters_equal_threads(tmp_path, threads_rows, scheduler):
    path, expected = threads_rows
    s = run_sweep(path, tmp_path / "dask.parquet", scheduler=scheduler, chunk_points=7)
    assert s.backend == f"dask {scheduler}"
    same_rows(read_results(s.path), expected)


def test_a_task_carries_only_its_variants():
    """The payload of a chunk holds the variants its rows use, whatever the grid's size;
    each point keeps the kernel inputs of its variant."""
    import numpy as np

    from dytem_fast.options import Settings
    from dytem_fast.presets import ozguven1991
    from dytem_fast.sweeper import build_grid

    grid = build_grid(ozguven1991("C"), [6000.0, 9000.0, 12000.0],
                      vary={"backlash": list(np.linspace(0, 1e-4, 40))}, settings=Settings())
    rows = np.arange(7, 14)  # variants 2, 3, 4
    part = grid.chunk(rows)
    assert part.vparams.shape[0] == 3 and part.size == rows.size
    for j, i in enumerate(rows):
        assert np.array_equal(part.point_params(j), grid.point_params(i))
        assert np.array_equal(part.y0(j), grid.y0(i)) and part.table_of(j) == grid.table_of(i)
        assert part.vw0[part.variant[j]] == grid.w0[i]
    assert part.labels["rpm"].tolist() == grid.labels["rpm"].iloc[rows].tolist()


def test_killed_worker_loses_and_duplicates_nothing(tmp_path, cluster, client):
    # 72 points of ~12 ms, 3 points a task: ~24 tasks of ~40 ms on 2 workers
    path = write_sweep(tmp_path, settle=80, template=TINY.replace("num = 6", "num = 18"))
    pids = client.run(os.getpid)
    killed = []

    def progress(done, total):
        if done > 0 and not killed:
            addr, pid = next(iter(pids.items()))
            os.kill(pid, signal.SIGKILL)
            killed.append(addr)

    s = run_sweep(path, scheduler=cluster.scheduler_address, chunk_points=3, progress=progress)
    assert killed and s.computed == s.chunks == 24
    df = read_results(s.path)
    assert df["point"].tolist() == list(range(72))  # complete, no duplicate
    same_rows(df, reference(path))
    client.wait_for_workers(2, timeout=60)
    assert set(client.run(os.getpid).values()) != set(pids.values())  # the nanny restarted it


def test_interrupted_client_then_resume_on_the_cluster(tmp_path, cluster, client):
    path = write_sweep(tmp_path, settle=30)
    out = path.with_suffix(".parquet")
    with pytest.raises(Interrupt):
        run_sweep(path, scheduler=cluster.scheduler_address, chunk_points=2,
                  progress=interrupt_after(6))
    staging = store.staging_dir(out)
    done = len(list(staging.glob("part-*.parquet")))
    assert 3 <= done < 12 and not list(staging.glob(".*.tmp"))
    s = run_sweep(path, scheduler=cluster.scheduler_address, resume=True)
    assert s.skipped == done and s.computed == 12 - done
    same_rows(read_results(out), reference(path))


def test_local_scheduler_starts_and_stops_a_cluster(tmp_path):
    path = write_sweep(tmp_path)
    s = run_sweep(path, scheduler="local:1", chunk_points=12)
    assert s.backend == "dask local:1" and s.points == 24
    same_rows(read_results(s.path), reference(path))


def test_scheduler_arguments():
    assert parse_scheduler("local") == ("local", None)
    assert parse_scheduler("local:3") == ("local", 3)
    assert parse_scheduler("tcp://10.0.0.1:8786") == ("address", None)
    assert parse_scheduler("head-node:8786") == ("address", None)
    for bad in ("local:0", "nowhere", "local:x"):
        with pytest.raises(ValidationError) as err:
            parse_scheduler(bad)
        assert err.value.key == "scheduler"
    with pytest.raises(ValidationError, match="cannot connect") as err:
        connect("tcp://127.0.0.1:9", timeout=1)
    assert err.value.key == "scheduler"


def test_task_threads(monkeypatch):
    monkeypatch.delenv("DYTEM_THREADS", raising=False)
    monkeypatch.delenv("NUMBA_NUM_THREADS", raising=False)
    assert task_threads(3, None) == 3
    assert task_threads(None, None) >= 1  # outside a worker: all cores
    monkeypatch.setenv("NUMBA_NUM_THREADS", "5")
    assert task_threads(None, None) == 5
    monkeypatch.setenv("DYTEM_THREADS", "2")
    assert task_threads(None, None) == 2


def test_cli_local_cluster_equals_local_threads(tmp_path):
    from typer.testing import CliRunner

    from dytem_fast.cli import app

    path = write_sweep(tmp_path)
    runner = CliRunner()
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "threads.parquet"), "--threads", "2"])
    assert res.exit_code == 0, res.output
    res = runner.invoke(app, ["sweep", str(path), "-o", str(tmp_path / "dask.parquet"),
                              "--scheduler", "local:2", "--chunk-points", "5"])
    assert res.exit_code == 0, res.output
    assert "24 points" in res.output
    same_rows(read_results(tmp_path / "dask.parquet"), read_results(tmp_path / "threads.parquet"))
    res = runner.invoke(app, ["sweep", str(path), "--scheduler", "nowhere"])
    assert res.exit_code == 2 and "error: scheduler = 'nowhere'" in res.output


def test_a_scheduler_without_workers_is_an_error():
    import logging

    with distributed.LocalCluster(n_workers=0, processes=False, dashboard_address=":0",
                                  silence_logs=logging.ERROR) as empty:
        with pytest.raises(ValidationError, match="no Dask worker joined") as err:
            connect(empty.scheduler_address, timeout=1)
    assert err.value.key == "scheduler" and "dask worker" in str(err.value)


def _cli_sweep_on_local_cluster(tmp_path, settle: int, num: int):
    """`dytem sweep` of a TINY sweep on `local:2` in its own session (so that a test can
    signal the process group as a terminal's Ctrl-C does): (process, staging folder)."""
    import subprocess
    import sys

    path = write_sweep(tmp_path, settle=settle, template=TINY.replace("num = 6", f"num = {num}"))
    staging = store.staging_dir(path.with_suffix(".parquet"))
    cmd = [sys.executable, "-m", "dytem_fast.cli", "sweep", str(path), "--scheduler", "local:2",
           "--chunk-points", "4"]
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            start_new_session=True)
    return proc, staging


def test_ctrl_c_of_a_local_cluster_sweep(tmp_path):
    """Ctrl-C in a terminal signals the whole process group: the client stops cleanly and
    the worker processes do not print tracebacks; only complete parts remain."""
    import time

    proc, staging = _cli_sweep_on_local_cluster(tmp_path, settle=150, num=24)
    deadline = time.monotonic() + 60
    while len(list(staging.glob("part-*.parquet"))) < 2 and proc.poll() is None:
        assert time.monotonic() < deadline
        time.sleep(0.01)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "--resume" in err
    parts = list(staging.glob("part-*.parquet"))
    assert 2 <= len(parts) < 24 and all(_read_checked(p) for p in parts)  # each passes its data checksum


def test_ctrl_c_after_a_worker_was_restarted(tmp_path):
    """A worker the nanny starts during the run (after one was lost) ignores SIGINT too
    (read from /proc/PID/status), and Ctrl-C of the process group then stops the client
    without tracebacks from any worker."""
    import time

    psutil = pytest.importorskip("psutil")
    if not os.path.exists("/proc/self/status"):
        pytest.skip("needs /proc to read a process's ignored signals")
    # ~15 s of work on 2 workers, so that a restarted worker (spawn, imports, cache load:
    # 0.5-1 s here, with or without load) joins long before the end; the test interrupts
    # the run as soon as it has
    proc, staging = _cli_sweep_on_local_cluster(tmp_path, settle=1500, num=48)
    me = psutil.Process(proc.pid)

    def workers():
        found = set()
        for c in me.children(recursive=True):
            try:
                line = " ".join(c.cmdline())
            except psutil.Error:
                continue
            if "spawn_main" in line and "resource_tracker" not in line:
                found.add(c.pid)
        return found

    def ignores_sigint(pid):
        try:
            with open(f"/proc/{pid}/status") as fh:
                mask = next(int(x.split()[1], 16) for x in fh if x.startswith("SigIgn:"))
        except (OSError, StopIteration):
            return False
        return bool(mask & (1 << (signal.SIGINT - 1)))

    def wait(cond, what):
        deadline = time.monotonic() + 60
        while not cond():
            assert proc.poll() is None, f"the sweep ended before {what}"
            assert time.monotonic() < deadline, f"no {what} within 60 s"
            time.sleep(0.01)

    wait(lambda: len(list(staging.glob("part-*.parquet"))) >= 1, "the first part")
    first = workers()
    assert len(first) == 2 and all(ignores_sigint(p) for p in first), first
    os.kill(min(first), signal.SIGKILL)
    wait(lambda: any(ignores_sigint(p) for p in workers() - first), "restarted worker ignoring SIGINT")
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "KeyboardInterrupt" not in err and "--resume" in err
    parts = list(staging.glob("part-*.parquet"))
    assert len(parts) < 48 and all(_read_checked(p) for p in parts)  # each passes its data checksum


class _Fut:
    def __init__(self, key, status):
        self.key, self.status = key, status


class _Client:
    """Gathers a batch, or fails it (a worker holding a result was lost): then each
    future alone, one of which fails."""

    def __init__(self, lost=()):
        self.lost, self.calls = set(lost), []

    def gather(self, futs):
        self.calls.append(futs)
        if isinstance(futs, list):
            if self.lost:
                raise OSError("worker lost")
            return [f"data-{f.key}".encode() for f in futs]
        if futs.key in self.lost:
            raise OSError("worker lost")
        return f"data-{futs.key}".encode()


def test_a_batch_of_results_is_one_gather_and_a_lost_one_is_paired_with_none():
    """Issue 17: the finished futures of a batch are fetched by one gather; the erred are
    paired with None (their exception is reported by run); where the batch's gather fails,
    each is fetched alone and only the one that fails is paired with None (run then waits
    for it again where Dask computes it anew, else reports it)."""
    from dytem_fast.backends.dask import _with_results

    futs = [_Fut("a", "finished"), _Fut("b", "error"), _Fut("c", "finished")]
    c = _Client()
    assert _with_results(c, futs) == [(futs[0], b"data-a"), (futs[1], None), (futs[2], b"data-c")]
    assert len(c.calls) == 1
    c = _Client(lost={"c"})
    assert _with_results(c, futs) == [(futs[0], b"data-a"), (futs[1], None), (futs[2], None)]
    assert len(c.calls) == 3
    assert _with_results(_Client(), []) == []
