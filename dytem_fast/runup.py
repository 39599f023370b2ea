"""Time-marched run-up and run-down (issue 12): each speed starts from the end state of
the speed before, as on a test rig whose speed is stepped slowly, so that the response
stays on the branch it is on until that branch ends (a jump, a loss of stability) and the
hysteresis of a softening resonance shows in a time-marched sweep.

The kernel's state is the vibration about the nominal rotation (the speed enters only
through the mesh frequency, MODEL.md section 1), so the end state of one speed is a
valid start for the next. A run covers whole mesh cycles; with the total a multiple of
the mesh table's period (checked) the mesh position at the end of one run is that at the
start of the next. A *chain* is one system variant swept along all its speeds in one
direction; it is sequential along speed, so the parallelism is over chains, each on one
thread; the results do not depend on the thread count. A point that fails restarts the
chain from the static state at the next speed.

The rows of a run-up / run-down are its chains one after the other, each in the order it
ran: every "up" chain (variant by variant, in grid order), then every "down" chain.
:func:`plan_march` lays them out as a grid whose point j is row j (a "both" sweep visits
every speed twice), so that the store runs it like any grid: its chunks are whole chains
(:class:`dytem_fast.backends.jobs.MarchJob`), and every chain gives the same rows
whichever chunk, thread or Dask worker runs it.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import ValidationError
from .kernel.layout import NO_STOP, N_HIST, OK, R_Y_END
from .options import MARCHES, check_march

#: categories of the ``branch`` column: the direction of the row's chain
BRANCHES = MARCHES[:2]


@dataclass(frozen=True)
class Chains:
    """How the rows of a run-up / run-down are laid out: ``directions`` ("up", "down" or
    both), each over ``variants`` system variants of ``n_rpm`` speeds; chain c (rows
    [c * n_rpm, (c + 1) * n_rpm)) runs in direction ``directions[c // variants]``."""

    directions: tuple[str, ...]
    variants: int
    n_rpm: int

    @property
    def count(self) -> int:
        return len(self.directions) * self.variants

    @property
    def rows(self) -> int:
        return self.count * self.n_rpm

    def grid_rows(self) -> np.ndarray:
        """The speed grid's row of every row of the run (the chains' order)."""
        return np.concatenate([np.arange(v * self.n_rpm, (v + 1) * self.n_rpm)[::1 if d == "up" else -1]
                               for d in self.directions for v in range(self.variants)])

    def branch(self, rows: np.ndarray) -> np.ndarray:
        """The direction of the chain of each of the run's ``rows``."""
        chain = np.asarray(rows, dtype=np.int64) // self.n_rpm
        return np.asarray(self.directions, dtype=object)[chain // self.variants]


def plan_march(systems, rpm, march: str, *, vary=None, settings, method="ste",
               model="dytem"):
    """(the run's grid, its :class:`Chains`): point j of the grid is row j of the
    run-up / run-down ``march`` over the speeds ``rpm`` (validates everything, runs
    nothing)."""
    from .sweeper import build_grid

    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    directions = check_march(march, rpm)
    grid = build_grid(systems, np.sort(rpm), vary=vary, settings=settings, method=method,
                      model=model)
    _check_whole_periods(grid)
    chains = Chains(tuple(directions), grid.size // rpm.size, int(rpm.size))
    return grid.subset(chains.grid_rows()), chains


def _check_whole_periods(grid) -> None:
    """Each run must end where the next one's excitation starts: the cycles of a run a
    multiple of every mesh table's period."""
    s = grid.settings
    for period in np.unique(grid.periods):
        n = int(round(period))
        if abs(period - n) > 1e-9 * period or s.total_cycles % max(n, 1):
            raise ValidationError("settle_cycles", s.settle_cycles,
                                  f"+ record_cycles ({s.total_cycles}) must be a multiple of the mesh "
                                  f"table's period ({period:g} mesh cycles) for a run-up / run-down: "
                                  "each run must end where the next one's excitation starts")


def march_sweep(systems, rpm, march: str, *, vary=None, settings, method="ste", model="dytem",
                threads: int | None = None, progress=None) -> pd.DataFrame:
    """The sweep's rows for a run-up ("up"), run-down ("down") or both, each speed from
    the previous speed's end state; columns as :func:`dytem_fast.sweep` plus
    ``branch`` (the direction of the row's chain). Rows in chain order (module
    docstring)."""
    grid, chains = plan_march(systems, rpm, march, vary=vary, settings=settings,
                              method=method, model=model)
    red, status = run_chains(grid, chains.n_rpm, threads=threads, progress=progress)
    return march_frame(grid, red, status, chains.branch(np.arange(grid.size)))


def run_chains(grid, n_rpm: int, *, threads: int | None = None, progress=None,
               stop: threading.Event | None = None, stop_flag: np.ndarray | None = None):
    """(reductions, status) of the points of ``grid``, a run of whole chains of ``n_rpm``
    consecutive points, each chain on one thread (at most ``threads``). ``stop`` set:
    no further point starts (those not run keep status -1); ``stop_flag`` (int64[1],
    read by the kernel) ends the points running. ``progress(done, total)``: per point."""
    from .sweeper import default_threads

    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValidationError("threads", threads, "must be >= 1")
    red = np.full((grid.size, grid.settings.reduction_size), np.nan)
    status = np.full(grid.size, -1, dtype=np.int64)
    flag = NO_STOP if stop_flag is None else stop_flag
    lock, done = threading.Lock(), [0]

    def run_chain(c: int) -> None:
        y0 = None
        for i in range(c * n_rpm, (c + 1) * n_rpm):
            if stop is not None and stop.is_set():
                return
            y0 = grid.y0(i) if y0 is None else y0  # the static state after a failure
            status[i] = run_one(grid, i, np.ascontiguousarray(y0, dtype=float), red[i], flag)
            y0 = red[i, R_Y_END:R_Y_END + 12].copy() if status[i] == OK else None
            if progress is not None:
                with lock:
                    done[0] += 1
                    progress(done[0], grid.size)

    count = grid.size // n_rpm
    if threads == 1 or count == 1:
        for c in range(count):
            run_chain(c)
    else:
        with ThreadPoolExecutor(max_workers=min(threads, count)) as pool:
            list(pool.map(run_chain, range(count)))
    return red, status


def march_frame(grid, red: np.ndarray, status: np.ndarray, branch: np.ndarray) -> pd.DataFrame:
    """The rows of the run's points (:func:`dytem_fast.sweeper.results_frame`) with the
    ``branch`` column of each before ``rpm``."""
    from .sweeper import results_frame

    df = results_frame(grid, red, status)
    df.insert(df.columns.get_loc("rpm"), "branch",
              pd.Categorical(np.asarray(branch)[status >= 0], categories=list(BRANCHES)))
    df.attrs["units"] = {**df.attrs.get("units", {}), "branch": "-"}
    return df


def run_one(grid, i: int, y0: np.ndarray, red: np.ndarray, stop: np.ndarray = NO_STOP) -> int:
    """Point ``i`` of the grid from state ``y0``, as the block driver runs it; ``red``
    (a row of reduction_size) receives its reductions; ``stop``: the kernel's stop flag.
    Returns the status."""
    from .kernel.driver import run_point  # here: loading a sweep file must not import numba

    s = grid.settings
    km, xs, period, interp, bps, share, s1, s2, eps = grid.table(i)
    fm = float(grid.fmesh[i])
    out = np.empty(red.size)
    st = run_point(grid.point_params(i), km, xs, period, interp, bps, share, s1, s2, eps, y0,
                   s.settle_cycles, s.record_cycles, s.points_per_cycle, int(s.solver == "fixed"),
                   s.substeps, s.rtol, s.atol, s.max_step / fm, s.step_budget,
                   int(s.locate_switches), int(s.breakpoints), out, np.empty((0, N_HIST)), stop)
    red[:] = out
    return int(st)
