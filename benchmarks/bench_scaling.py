"""Issue 5, part 2: sweep throughput against threads, and cost as the work grows.

* Threads: ``dytem_fast.sweep`` over systems A and C at 1, 2, ... available threads
  (points/s, speed-up and parallel efficiency over one thread; same grid, same run).
* Work growth, each a ratio to a base sweep at all threads: doubling the recorded cycles,
  doubling the grid (twice the speeds over the same range), doubling the speed range
  (same number of speeds over twice the range, toward higher speeds). The expected ratio
  is printed beside each: the kernel's cost is about proportional to the simulated time,
  i.e. to cycles / rpm summed over the points (stiff system A is stability-limited).
"""

from __future__ import annotations

import math
import time

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
from numba import njit

import _common as C
from dytem_fast.presets import ozguven1991


def _sweep(rpm, *, settle, record, threads, systems=("A", "C")):
    import dytem_fast

    sy = {f"ozguven1991-{s}": ozguven1991(s) for s in systems}
    t0 = time.perf_counter()
    df = dytem_fast.sweep(sy, rpm, settle_cycles=settle, record_cycles=record, threads=threads)
    wall = time.perf_counter() - t0
    assert (df["status"] == "ok").all(), df["status"].value_counts()
    return wall, df


@njit(nogil=True)
def _spin(n):
    """Pure arithmetic, no memory traffic: the machine's own parallel ceiling."""
    x = 0.0
    for i in range(n):
        x = x * 0.999999 + math.sqrt(i + 1.0)
    return x


def ceiling(threads: int, n: int = 20_000_000) -> float:
    """Speed-up of ``threads`` copies of _spin on a thread pool over one copy."""
    _spin(10)
    t1, _ = C.best_of(lambda: _spin(n), repeat=3)
    with ThreadPoolExecutor(threads) as pool:
        tn, _ = C.best_of(lambda: list(pool.map(_spin, [n] * threads)), repeat=3)
    return threads * t1 / tn


def main(quick: bool = False) -> C.Report:
    rep = C.Report("scaling", "Sweep throughput and scaling", quick)
    cores = C.available_cores()
    if quick:  # a run of about 0.1 s at 2 threads: 12 speeds of 10 + 4 cycles ran for 40 ms,
        # too short to show the scaling (1.6-1.8x on a quiet machine that scales 1.93x)
        n, settle, record, repeat = 24, 20, 4, 2
    else:
        n, settle, record, repeat = 24, 50, 10, 3
    _sweep([8000.0], settle=1, record=1, threads=1)  # load the JIT cache
    rpm = np.linspace(4000.0, 16000.0, n)
    rows = []
    walls = {}
    for th in range(1, cores + 1):
        best, cpu = math.inf, math.nan
        for _ in range(repeat):
            c0 = os.times()
            wall = _sweep(rpm, settle=settle, record=record, threads=th)[0]
            c1 = os.times()
            if wall < best:
                best, cpu = wall, (c1.user - c0.user + c1.system - c0.system) / wall
        walls[th] = best
        pts = 2 * n
        ceil = ceiling(th) if th > 1 else 1.0
        rows.append({"threads": th, "points": pts, "wall s": best, "points / s": pts / best,
                     "speed-up": walls[1] / best, "efficiency %": 100 * walls[1] / best / th,
                     "process CPU / wall": cpu, "machine ceiling (spin loop)": ceil,
                     "speed-up / ceiling %": 100 * walls[1] / best / ceil})
    rep.table(f"Throughput: systems A and C x {n} speeds 4000-16000 rpm, {settle} settle + "
              f"{record} record cycles (best of {repeat})", rows)
    if cores >= 2:
        sp2 = walls[1] / walls[2]
        ceil2 = rows[1]["machine ceiling (spin loop)"]
        rep.target("parallel speed-up at 2 threads", sp2, 1.8, unit="x",
                   detail=f"machine ceiling measured with a pure-arithmetic loop: {ceil2:.2f}x")
        # gross regression only relative to what the (possibly shared) machine delivered
        rep.target("parallel speed-up at 2 threads / machine ceiling", sp2 / ceil2, 0.9,
                   unit="x", gross=0.6)
        rep.note(f"2 threads: {sp2:.2f}x; the same machine gives {ceil2:.2f}x on a pure-arithmetic "
                 "jitted loop (no memory traffic, no shared data) in the same run, so "
                 f"{100 * sp2 / ceil2:.0f} % of what the machine offers is used; process CPU / wall "
                 "shows whether the threads were busy.")
    else:
        rep.note("one core available: no parallel measurement")

    # ---- cost as the work grows (all threads)
    th = cores
    lo, hi = 4000.0, 10000.0
    base_rpm = np.linspace(lo, hi, n)
    cases = {
        "base": (base_rpm, record),
        "record cycles x2": (base_rpm, 2 * record),
        "grid x2 (speeds)": (np.linspace(lo, hi, 2 * n), record),
        "speed range x2": (np.linspace(lo, lo + 2 * (hi - lo), n), record),
    }

    def simulated(rpm_, rec):  # proportional to the simulated time
        return float(np.sum((settle + rec) / np.asarray(rpm_)))

    grow = []
    base = None
    for label, (r, rec) in cases.items():
        runs = [_sweep(r, settle=settle, record=rec, threads=th) for _ in range(repeat)]
        best = min(w for w, _ in runs)
        evals = float(runs[0][1]["rhs_evals"].sum())
        if base is None:
            base = (best, evals, simulated(r, rec))
        grow.append({"case": label, "points": 2 * len(r), "record cycles": rec,
                     "speeds rpm": f"{r[0]:.0f}-{r[-1]:.0f}", "wall s": best,
                     "cost ratio": best / base[0], "rhs evals ratio": evals / base[1],
                     "simulated time ratio": simulated(r, rec) / base[2],
                     "ns / eval (wall x threads)": best * th / evals * 1e9,
                     "points / s": 2 * len(r) / best})
    rep.table(f"Cost as the work grows ({th} threads, {settle} settle cycles): cost ratio against "
              "the ratio of RHS evaluations done (the work) and of simulated time", grow)
    for g in grow[1:]:
        rep.target(f"cost ratio / work ratio, '{g['case']}'", g["cost ratio"] / g["rhs evals ratio"],
                   1.25, higher=False, unit="x", gross=3.0)
    rep.data.update(walls=walls)
    return rep


if __name__ == "__main__":
    C.standalone(main)
