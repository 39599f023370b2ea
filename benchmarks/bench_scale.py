"""Issue 17: cluster scale. What the client, the scheduler and the files cost per task.

Part 1, a *dry run* through a real Dask scheduler: ``dask scheduler`` and ``dask worker
--nworkers W --nthreads 1`` as their own processes (so that the client's and the
scheduler's CPU are measured apart), the sweep's kernel replaced on the workers by a
stub (:class:`StubKernel`: every point returns at once with status ok), and
``store.run_sweep`` of a design grid of System C: 5 varied parameters (none of which
rebuilds the mesh), ``variants`` system variants x ``speeds`` speeds, written as Parquet
parts and merged as usual. Measured, in a fresh client interpreter: the seconds until
the first task is submitted (grid build and hash), the client's CPU per task after
that (less its idle rate: CPU per second of a client that only waits, measured before
the run, as the scheduler's is; the raw figure is reported beside it), Dask's own
floor (the same number of no-op tasks returning a part's bytes through the same
cluster, nothing written), the scheduler's tasks per CPU second, the pickled bytes of a task's arguments
(client side, the first tasks), the client's peak resident memory, the part count and
the bytes on disk. From them a projection of the 1e7-point, 1e5-variant sweep on 100
nodes x 32 cores: the compute (per-point CPU of System C, measured below or the
issue's 2.3 ms) against the client's and the scheduler's serial time for the tasks of
that cluster's chunking.

Part 2 (full mode), a *real run* of System C (50 + 10 cycles) on ``local:2`` and on 2
local threads: the per-point CPU of both (client plus worker processes), and that the
rows are bit-identical.

``python benchmarks/bench_scale.py [--quick] [--variants N --speeds M --workers W]``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import _common as C

BENCH_DIR = Path(__file__).resolve().parent
#: the varied keys of the dry run: none rebuilds the mesh table
DESIGN_KEYS = [("bearing_stiffness", 4.0e7, 4.0e9), ("shaft_stiffness_pinion", 1e4, 1e6),
               ("shaft_stiffness_gear", 1e4, 1e6), ("backlash", 0.0, 2e-4),
               ("mesh_damping_ratio", 0.02, 0.2)]
CLUSTER_THREADS = 100 * 32
ISSUE_POINT_CPU_S = 2.3e-3  # System C at 50 + 10 cycles, the issue's measurement


# ------------------------------------------------------------------ the stub kernel
def stub_run_grid(grid, points=None, *, threads=None, **_):
    """run_grid's answer for every point at once: reductions of ones, status ok."""
    import numpy as np

    n = grid.size
    return np.ones((n, grid.settings.reduction_size)), np.zeros(n, dtype=np.int64)


try:
    from distributed import WorkerPlugin
except ImportError:  # pragma: no cover
    WorkerPlugin = object


class StubKernel(WorkerPlugin):
    """Replaces dytem_fast.sweeper.run_grid in a worker process (a dry run)."""

    name = "dytem-bench-stub"

    def setup(self, worker):
        import dytem_fast.sweeper as S

        S.run_grid = stub_run_grid


# ------------------------------------------------------------------ the design grid
def design_sweep(folder: Path, variants: int, speeds: int, *, settle=50, record=10) -> Path:
    """A sweep file of System C with ``variants`` = product of up to 5 varied keys'
    value counts (10 each, the last key taking the remainder)."""
    counts, left = [], variants
    for _ in DESIGN_KEYS:
        if left <= 1:
            break
        c = min(10, left)
        counts.append(c)
        left = math.ceil(left / c)
    assert math.prod(counts) == variants, (counts, variants)
    lines = ['title = "scale"', f'output = "{(folder / "scale.parquet").as_posix()}"',
             f"rpm = {{ start = 4000, stop = 16000, num = {speeds} }}", "[settings]",
             f"settle_cycles = {settle}", f"record_cycles = {record}", "[[case]]",
             'name = "C"', 'system = "ozguven1991-C"', "[vary]"]
    for (key, lo, hi), c in zip(DESIGN_KEYS, counts):
        lines.append(f"{key} = {{ start = {lo!r}, stop = {hi!r}, num = {c} }}")
    path = folder / "scale.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _rss(key: str) -> int:
    for line in open("/proc/self/status"):
        if line.startswith(key + ":"):
            return int(line.split()[1]) * 1024
    return 0


def _du(path: Path) -> int:
    if path.is_file():
        return path.stat().st_size
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def dry_child(variants: int, speeds: int, workers: int) -> dict:
    """The dry run's client, in its own interpreter (prints one JSON line)."""
    import cloudpickle
    import distributed
    import psutil

    from dytem_fast import store

    folder = Path(tempfile.mkdtemp(prefix="dytem-scale-"))
    env = C.subprocess_env(PYTHONPATH=os.pathsep.join([str(BENCH_DIR), str(C.ROOT)]),
                           NUMBA_NUM_THREADS=1, OMP_NUM_THREADS=1)
    sched_file = folder / "scheduler.json"
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    sched = subprocess.Popen([*dask, "--scheduler-file", str(sched_file), "--port", "0",
                              "--dashboard-address", ":0"], env=env, cwd=folder,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    work = None
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists():
            assert time.monotonic() < deadline and sched.poll() is None, "no scheduler"
            time.sleep(0.1)
        time.sleep(0.3)  # the file is written before the scheduler listens
        address = json.loads(sched_file.read_text())["address"]
        work = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                 "--nworkers", str(workers), "--nthreads", "1",
                                 "--no-dashboard", "--memory-limit", "0"], env=env, cwd=folder,
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with distributed.Client(address) as c:
            c.wait_for_workers(workers, timeout=120)
            c.register_plugin(StubKernel(), name=StubKernel.name)
        path = design_sweep(folder, variants, speeds)
        out = folder / "scale.parquet"

        calls = {"n": 0, "first": None, "bytes": [], "batches": 0}
        real_map = distributed.Client.map

        def map_(self, fn, *iterables, **kwargs):  # counts, and measures the first tasks
            n = len(iterables[0]) if iterables else 0
            calls["n"] += n
            calls["batches"] += 1
            if calls["first"] is None:
                calls["first"] = time.perf_counter()
                calls["cpu_first"] = _cpu()
                calls["rss_first"] = _rss("VmHWM")  # the client's peak until the grid is ready
            if len(calls["bytes"]) < 3 and n:
                # what one task carries: its own arguments and the shared keyword
                # arguments (the scattered grid is a Future: sent once per worker)
                plain = {k: v for k, v in kwargs.items() if k not in ("key", "pure", "retries")
                         and not isinstance(v, distributed.Future)}
                calls["bytes"].append(len(cloudpickle.dumps((fn, [it[0] for it in iterables], plain))))
            return real_map(self, fn, *iterables, **kwargs)

        distributed.Client.map = map_
        real_on_part = store._Book.on_part

        def on_part(self, i, data):  # the client's CPU when it wrote the last part
            real_on_part(self, i, data)
            calls["cpu_last"] = _cpu()
            calls["t_last"] = time.perf_counter()
            calls["part_bytes"] = len(data)

        store._Book.on_part = on_part
        from dytem_fast.config import load_sweep
        from dytem_fast.storage.parts import grid_of

        spec_bytes = len(cloudpickle.dumps(grid_of(load_sweep(path))))
        sp = psutil.Process(sched.pid)
        idle0 = sum(sp.cpu_times()[:2])
        time.sleep(2.0)  # the scheduler's own CPU rate while idle (heartbeats), subtracted
        idle_rate = (sum(sp.cpu_times()[:2]) - idle0) / 2.0
        client_idle = client_idle_rate(address)
        s_cpu0 = sum(sp.cpu_times()[:2])
        try:
            with open("/proc/self/clear_refs", "w") as f:
                f.write("5")
        except OSError:
            pass
        rss0 = _rss("VmRSS")
        t0 = time.perf_counter()
        c0 = _cpu()
        summary = store.run_sweep(path, out, scheduler=address, limit=10 ** 9)
        c1 = _cpu()
        wall = time.perf_counter() - t0
        s_cpu = max(0.0, sum(sp.cpu_times()[:2]) - s_cpu0 - idle_rate * wall)
        client_cpu = c1 - c0
        peak = _rss("VmHWM")
        setup = calls["first"] - t0
        setup_cpu = calls["cpu_first"] - c0
        loop_cpu = calls["cpu_last"] - calls["cpu_first"]  # submitting, taking, writing parts
        tasks = calls["n"]
        loop_wall = calls["t_last"] - calls["first"]
        batches = calls["batches"]  # the run's client.map calls (the floor's below are not)
        floor = dask_floor(address, tasks, calls["part_bytes"], workers, client_idle)
        # at the dry run's task rate (its tasks' mean time on a worker), at most 400 tasks
        matched = dask_floor(address, min(tasks, 400), calls["part_bytes"], workers, client_idle,
                             task_s=loop_wall * workers / tasks, tag="-rate")
        size = _du(summary.path)
        import pyarrow.parquet as pq
        from dytem_fast.results import read_metadata

        part = next(iter(sorted(summary.path.glob("part-*.parquet"))), None) if summary.path.is_dir() else None
        part_meta = len(json.dumps(read_metadata(part))) if part is not None else None
        rows = pq.ParquetFile(summary.path).metadata.num_rows if summary.path.is_file() else \
            sum(pq.ParquetFile(p).metadata.num_rows for p in summary.path.glob("part-*.parquet"))
        return {"variants": variants, "speeds": speeds, "points": variants * speeds,
                "workers": workers, "tasks": tasks, "parts": summary.chunks,
                "wall_s": wall, "setup_s": setup, "setup_cpu_s": setup_cpu, "loop_cpu_s": loop_cpu,
                "client_cpu_s": client_cpu,
                "scheduler_cpu_s": s_cpu, "task_bytes": max(calls["bytes"] or [0]),
                "client_rss_before": rss0, "client_peak": peak, "bytes_on_disk": size,
                "layout": summary.layout, "rows": rows, "part_meta_bytes": part_meta,
                "spec_bytes": spec_bytes, "submit_batches": batches,
                "client_peak_ready": calls.get("rss_first", 0), "loop_wall_s": loop_wall,
                "client_idle_core": client_idle, "part_bytes": calls["part_bytes"],
                "floor": floor, "floor_at_rate": matched}
    finally:
        for p in (work, sched):
            if p is not None:
                p.terminate()
        for p in (work, sched):
            if p is not None:
                try:
                    p.wait(30)
                except subprocess.TimeoutExpired:
                    p.kill()
        shutil.rmtree(folder, ignore_errors=True)


def _cpu() -> float:
    """This process's CPU seconds, user and system (clock_gettime of the process CPU
    clock: os.times counts in 10 ms ticks, two ticks a task at the quick mode's 5 tasks)."""
    return time.process_time()


def client_idle_rate(address: str, seconds: float = 3.0) -> float:
    """Cores a connected client uses while it only waits for a running task, polling as
    DaskBackend.run does (its event loop's heartbeats and the poll): a cost per second of
    the run, not per task, subtracted from the client's CPU per task as the scheduler's
    idle rate is from its own (on this 2-core machine shared by the workers, a dry run's
    tasks finish at tens a second, so a per-second cost weighs per task far more than on
    a cluster)."""
    import distributed
    from dytem_fast.backends.dask import POLL_S

    with distributed.Client(address) as c:
        fut = c.submit(time.sleep, seconds, pure=False)
        ac = distributed.as_completed([fut])
        c0, t0 = _cpu(), time.perf_counter()
        while not ac.next_batch(block=False):
            time.sleep(POLL_S)
        return (_cpu() - c0) / (time.perf_counter() - t0)


def _noop_part(i, size, sleep_s=0.0):
    if sleep_s:
        time.sleep(sleep_s)
    return b"\0" * size


def dask_floor(address: str, tasks: int, part_bytes: int, workers: int, idle: float,
               task_s: float = 0.0, tag: str = "") -> dict:
    """Dask's own client cost per task through the same cluster: ``tasks`` no-op tasks
    each returning ``part_bytes`` bytes (a part's size) after ``task_s`` seconds,
    submitted in a window of twice the workers by client.map batches and gathered in
    batches as they complete, as DaskBackend.run does, with nothing written (client CPU
    less ``idle``, its idle rate). With the dry run's task time, the tasks finish at its
    rate, so the batches are as small as its were (the cost per task of a batch of one
    is the largest)."""
    import distributed
    from dytem_fast.backends.dask import POLL_S

    with distributed.Client(address) as c:
        pending = list(range(tasks))[::-1]
        live: set = set()
        ac = distributed.as_completed()
        c0, t0 = _cpu(), time.perf_counter()

        def fill():
            room = 2 * workers + 2 - len(live)
            batch = [pending.pop() for _ in range(min(room, len(pending)))]
            if batch:
                futs = c.map(_noop_part, batch, size=part_bytes, sleep_s=task_s,
                             key=[f"floor{tag}-{i}" for i in batch], pure=False)
                live.update(futs)
                ac.update(futs)

        fill()
        while live:
            done = ac.next_batch(block=False)
            if not done:
                time.sleep(POLL_S)
                continue
            c.gather(done)
            for f in done:
                live.discard(f)
                f.release()
            fill()
        cpu, wall = _cpu() - c0, time.perf_counter() - t0
    return {"tasks": tasks, "wall_s": wall, "cpu_s": cpu, "idle_core": idle,
            "ms_per_task": 1e3 * max(0.0, cpu - idle * wall) / tasks,
            "raw_ms_per_task": 1e3 * cpu / tasks}


def run_dry(variants: int, speeds: int, workers: int) -> dict:
    code = (f"import json, bench_scale as B; "
            f"print(json.dumps(B.dry_child({variants}, {speeds}, {workers})))")
    env = C.subprocess_env(PYTHONPATH=os.pathsep.join([str(BENCH_DIR), str(C.ROOT)]))
    _, proc = C.run_python(code, env=env, timeout=3600)
    return C.last_json_line(proc)


# ------------------------------------------------------------------ the projection
def cluster_chunking(points: int, threads: int, point_s: float) -> int:
    """Points per task the store would choose for a cluster of ``threads`` Dask threads."""
    from dytem_fast import store

    if hasattr(store, "cluster_chunk_points"):  # issue 17
        return store.cluster_chunk_points(points, threads, point_s)
    return max(1, min(store.default_chunk_points(points), math.ceil(points / (4 * threads))))


def projection(dry: dict, point_cpu_s: float, *, points=10 ** 7, variants=10 ** 5,
               threads=CLUSTER_THREADS) -> dict:
    """Wall time of ``points`` on ``threads`` cores: the setup (grid build, linear in
    the variants), then the largest of the compute, the client's serial time per task
    and the scheduler's, as measured in the dry run."""
    cp = cluster_chunking(points, threads, point_cpu_s)
    tasks = math.ceil(points / cp)
    client_per_task = max(0.0, dry["loop_cpu_s"] - dry.get("client_idle_core", 0.0)
                          * dry.get("loop_wall_s", 0.0)) / dry["tasks"]
    sched_per_task = dry["scheduler_cpu_s"] / dry["tasks"]
    setup = dry["setup_s"] * variants / dry["variants"]
    compute = points * point_cpu_s / threads
    loop = max(compute, tasks * client_per_task, tasks * sched_per_task)
    return {"points": points, "variants": variants, "threads": threads, "chunk_points": cp,
            "tasks": tasks, "task_s": cp * point_cpu_s, "setup_s": setup, "compute_s": compute,
            "client_s": tasks * client_per_task, "scheduler_s": tasks * sched_per_task,
            "wall_s": setup + loop, "bound": max(("compute", compute), ("client", tasks * client_per_task),
                                                 ("scheduler", tasks * sched_per_task), key=lambda t: t[1])[0]}


# ------------------------------------------------------------------ the real run
def real_child(variants: int, speeds: int, scheduler: str | None) -> dict:
    import numpy as np
    from dytem_fast import store
    from dytem_fast.results import read_results

    folder = Path(tempfile.mkdtemp(prefix="dytem-scale-real-"))
    try:
        path = design_sweep(folder, variants, speeds)
        out = folder / "real.parquet"
        import dytem_fast
        from dytem_fast.presets import ozguven1991

        dytem_fast.sweep(ozguven1991("C"), [8000.0], settle_cycles=1, record_cycles=1)  # JIT cache
        t0 = time.perf_counter()
        c0 = os.times()
        summary = store.run_sweep(path, out, scheduler=scheduler, threads=None if scheduler else 2,
                                  limit=10 ** 9)
        c1 = os.times()
        wall = time.perf_counter() - t0
        # worker processes have ended: their CPU is in the children's times
        cpu = (c1.user - c0.user + c1.system - c0.system + c1.children_user - c0.children_user
               + c1.children_system - c0.children_system)
        df = read_results(out)
        ok = bool((df["status"] == "ok").all())
        digest = __import__("hashlib").sha256()
        for col in df.columns:
            if df[col].dtype.kind in "fiub":
                digest.update(np.ascontiguousarray(df[col].to_numpy()).tobytes())
        return {"scheduler": scheduler or "threads:2", "points": summary.points, "wall_s": wall,
                "cpu_s": cpu, "point_cpu_ms": cpu / summary.points * 1e3, "ok": ok,
                "digest": digest.hexdigest()[:16], "parts": summary.chunks}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


def run_real(variants: int, speeds: int, scheduler: str | None) -> dict:
    code = (f"import json, bench_scale as B; "
            f"print(json.dumps(B.real_child({variants}, {speeds}, {scheduler!r})))")
    env = C.subprocess_env(PYTHONPATH=os.pathsep.join([str(BENCH_DIR), str(C.ROOT)]))
    _, proc = C.run_python(code, env=env, timeout=3600)
    return C.last_json_line(proc)


# ------------------------------------------------------------------ the small-grid path
def threads_overhead(variants: int, speeds: int, repeat: int = 3) -> dict:
    """The store on local threads (``run_sweep``: grid, parts, merge, tally) against the
    in-memory ``dytem_fast.sweep`` of the same grid, in this process, best of ``repeat``:
    what the storage layer adds to a small sweep."""
    import dytem_fast
    from dytem_fast import store
    from dytem_fast.config import load_sweep

    folder = Path(tempfile.mkdtemp(prefix="dytem-scale-small-"))
    try:
        path = design_sweep(folder, variants, speeds, settle=20, record=4)
        spec = load_sweep(path)
        dytem_fast.sweep(spec.systems["C"], [8000.0], settle_cycles=1, record_cycles=1)  # JIT cache
        t_mem, t_store = math.inf, math.inf
        for k in range(repeat):
            t0 = time.perf_counter()
            dytem_fast.sweep(spec.systems, spec.rpm, vary=spec.vary, threads=2, **spec.settings)
            t_mem = min(t_mem, time.perf_counter() - t0)
            t0 = time.perf_counter()
            store.run_sweep(spec, folder / f"r{k}.parquet", threads=2)
            t_store = min(t_store, time.perf_counter() - t0)
        return {"points": spec.n_points, "sweep_s": t_mem, "run_sweep_s": t_store,
                "ratio": t_store / t_mem}
    finally:
        shutil.rmtree(folder, ignore_errors=True)


# ------------------------------------------------------------------ the report
def main(quick: bool = False, variants: int | None = None, speeds: int | None = None,
         workers: int | None = None, real: tuple | None = None) -> C.Report:
    rep = C.Report("scale", "Cluster scale: client, scheduler and files per task (issue 17)", quick)
    run_real_part = not quick and (variants is None or real is not None)
    if variants is None:
        variants, speeds, workers = (100, 100, 2) if quick else (100_000, 100, 16)
    speeds = speeds or 100
    workers = workers or (2 if quick else 16)
    dry = run_dry(variants, speeds, workers)
    tasks = dry["tasks"]
    raw_client_ms = 1e3 * dry["loop_cpu_s"] / tasks
    client_ms = 1e3 * max(0.0, dry["loop_cpu_s"] - dry["client_idle_core"] * dry["loop_wall_s"]) / tasks
    closing = dry["client_cpu_s"] - dry["setup_cpu_s"] - dry["loop_cpu_s"]
    rows = [{"points": dry["points"], "variants": variants, "worker processes": workers,
             "tasks": tasks, "parts": dry["parts"], "setup s (to first task)": dry["setup_s"],
             "client CPU ms / task": client_ms, "raw (idle included)": raw_client_ms,
             "client idle cores": dry["client_idle_core"],
             "dask floor ms / task (no-op, at the run's rate)": dry["floor_at_rate"]["ms_per_task"],
             "dask floor ms / task (no-op, at once)": dry["floor"]["ms_per_task"],
             "client merge + tally CPU s": closing,
             "scheduler tasks / CPU s": tasks / max(dry["scheduler_cpu_s"], 1e-9),
             "task kB": dry["task_bytes"] / 1e3,
             "grid spec kB (once a worker)": dry.get("spec_bytes", 0) / 1e3,
             "client.map calls": dry.get("submit_batches", 0),
             "client peak MB, grid ready": dry.get("client_peak_ready", 0) / 1e6,
             "client peak MB": dry["client_peak"] / 1e6, "wall s": dry["wall_s"],
             "on disk MB": dry["bytes_on_disk"] / 1e6, "layout": dry["layout"]}]
    rep.table("Dry run (stub kernel) through dask scheduler + dask worker processes of 1 thread", rows)
    if dry["rows"] != dry["points"]:
        raise RuntimeError(f"the dry run wrote {dry['rows']} rows, not {dry['points']}")

    # the quick mode (CI) runs the same 2000 points, twice (about 3 s): its 200 points of
    # before ran 0.1 s, where the run's fixed cost (the common file, the merge) is most of
    # what run_sweep adds, and read 1.73-2.16x in CI runs where the 2000 points read
    # 1.27-1.32x (four chunks then)
    small = threads_overhead(40, 50, repeat=2 if quick else 3)
    rep.table("The small-grid path: run_sweep on 2 threads (parts, merge, tally) against the "
              "in-memory sweep() of the same grid (System C, 20 + 4 cycles, best of the repetitions)",
              [{"points": small["points"], "sweep() s": small["sweep_s"],
                "run_sweep s": small["run_sweep_s"], "ratio": small["ratio"]}])
    rep.target("small grid: run_sweep / sweep()", small["ratio"], 1.25, higher=False, unit="x",
               gross=3.0)
    rep.data.update(small=small)

    point_cpu = ISSUE_POINT_CPU_S
    if run_real_part:
        rv, rs = real or (1000, 100)
        runs = [run_real(rv, rs, None), run_real(rv, rs, "local:2")]
        same = runs[0]["digest"] == runs[1]["digest"]
        rep.table(f"Real run: System C, {rv * rs} points (50 + 10 cycles), threads against local:2",
                  [{"backend": r["scheduler"], "points": r["points"], "wall s": r["wall_s"],
                    "CPU s": r["cpu_s"], "CPU ms / point": r["point_cpu_ms"], "parts": r["parts"],
                    "all ok": r["ok"], "bit-identical": same} for r in runs])
        point_cpu = runs[0]["point_cpu_ms"] / 1e3
        rep.target("local:2 CPU per point / threads", runs[1]["point_cpu_ms"] / runs[0]["point_cpu_ms"],
                   1.15, higher=False, unit="x")
        rep.require("local:2 rows bit-identical to threads", same)
        rep.data.update(real=runs)
    proj = projection(dry, point_cpu)
    rep.table(f"Projection: {proj['points']:.0e} points, {proj['variants']:.0e} variants on "
              f"100 x 32 cores ({point_cpu * 1e3:.2f} ms CPU per point)",
              [{"chunk points": proj["chunk_points"], "tasks": proj["tasks"],
                "task s": proj["task_s"], "client setup s": proj["setup_s"],
                "compute s": proj["compute_s"], "client s (serial)": proj["client_s"],
                "scheduler s (serial)": proj["scheduler_s"], "wall s": proj["wall_s"],
                "bound by": proj["bound"]}])
    per_variant_kb = dry["task_bytes"] / 1e3
    rep.target("client CPU per task", client_ms, 2.0, higher=False, unit="ms")
    rep.target("task payload", per_variant_kb, 300.0, higher=False, unit="kB",
               gross=50_000.0 if not quick else None)
    if not quick:
        rep.target("grid ready to submit (setup)", dry["setup_s"], 10.0, higher=False, unit="s")
        rep.target("client peak memory, grid ready to submit", dry.get("client_peak_ready", 0) / 1e6,
                   500.0, higher=False, unit="MB")
        rep.target("client peak memory, whole run (merge and tally included)",
                   dry["client_peak"] / 1e6, 500.0, higher=False, unit="MB")
    rep.data.update(dry=dry, projection=proj)
    return rep


if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--variants", type=int)
    ap.add_argument("--speeds", type=int)
    ap.add_argument("--workers", type=int)
    ap.add_argument("--real", type=int, nargs=2, metavar=("VARIANTS", "SPEEDS"))
    a = ap.parse_args()
    print(main(a.quick, a.variants, a.speeds, a.workers, tuple(a.real) if a.real else None).write())
