"""Time-marched run-up and run-down (issue 12): each speed starts from the end state of
the speed before, as on a test rig whose speed is stepped slowly, so that the response
stays on the branch it is on until that branch ends (a jump, a loss of stability) and the
hysteresis of a softening resonance shows in a time-marched sweep.

The kernel's state is the vibration about the nominal rotation (the speed enters only
through the mesh frequency, MODEL.md section 1), so the end state of one speed is a
valid start for the next. A run covers whole mesh cycles; with the total a multiple of
the mesh table's period (checked) the mesh position at the end of one run is that at the
start of the next. A chain is sequential along speed, so the parallelism is over chains:
system variants x directions, each chain on one thread; the results do not depend on the
thread count. A point that fails restarts the chain from the static state at the next
speed.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pandas as pd

from .errors import ValidationError

from .options import MARCHES, check_march  # noqa: F401  (the march directions, defined once)


def march_sweep(systems, rpm, march: str, *, vary=None, settings, method="ste", model="dytem",
                threads: int | None = None, progress=None) -> pd.DataFrame:
    """The sweep's rows for a run-up ("up"), run-down ("down") or both, each speed from
    the previous speed's end state; columns as :func:`dytem_fast.sweep` plus
    ``branch`` (the direction of the row's chain). Rows in chain order."""
    from .kernel import layout as L  # here: loading a sweep file must not import numba
    from .sweeper import build_grid, default_threads, results_frame

    rpm = np.atleast_1d(np.asarray(rpm, dtype=float))
    directions = check_march(march, rpm)
    grid = build_grid(systems, np.sort(rpm), vary=vary, settings=settings, method=method,
                      model=model)
    s = grid.settings
    for period in np.unique(grid.periods):
        n = int(round(period))
        if abs(period - n) > 1e-9 * period or s.total_cycles % max(n, 1):
            raise ValidationError("settle_cycles", s.settle_cycles,
                                  f"+ record_cycles ({s.total_cycles}) must be a multiple of the mesh "
                                  f"table's period ({period:g} mesh cycles) for a run-up / run-down: "
                                  "each run must end where the next one's excitation starts")
    nr = rpm.size
    nv = grid.size // nr
    chains = [(d, np.arange(v * nr, (v + 1) * nr)[::1 if d == "up" else -1])
              for d in directions for v in range(nv)]
    red = np.full((len(chains) * nr, s.reduction_size), np.nan)
    status = np.full(len(chains) * nr, -1, dtype=np.int64)
    done = [0]

    def run_chain(c: int) -> None:
        _, rows = chains[c]
        y0 = None
        for j, i in enumerate(rows):
            r = c * nr + j
            y0 = grid.y0(i) if y0 is None else y0
            status[r] = run_one(grid, int(i), np.ascontiguousarray(y0, dtype=float), red[r])
            y0 = red[r, L.R_Y_END:L.R_Y_END + 12].copy() if status[r] == L.OK else None
            done[0] += 1
            if progress is not None:
                progress(done[0], red.shape[0])

    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValidationError("threads", threads, "must be >= 1")
    if threads == 1 or len(chains) == 1:
        for c in range(len(chains)):
            run_chain(c)
    else:
        with ThreadPoolExecutor(max_workers=min(threads, len(chains))) as pool:
            list(pool.map(run_chain, range(len(chains))))
    order = np.concatenate([rows for _, rows in chains])
    df = results_frame(grid.subset(order), red, status)
    branch = np.repeat([d for d, _ in chains], nr)
    df.insert(df.columns.get_loc("rpm"), "branch", pd.Categorical(branch, categories=list(MARCHES[:2])))
    df.attrs["units"] = {**df.attrs.get("units", {}), "branch": "-"}
    return df


def run_one(grid, i: int, y0: np.ndarray, red: np.ndarray) -> int:
    """Point ``i`` of the grid from state ``y0``, as the block driver runs it; ``red``
    (a row of reduction_size) receives its reductions. Returns the status."""
    from .kernel import driver, layout as L

    s = grid.settings
    km, xs, period, interp, bps, share, s1, s2, eps = grid.table(i)
    fm = float(grid.fmesh[i])
    out = np.empty(red.size)
    st = driver.run_point(grid.point_params(i), km, xs, period, interp, bps, share, s1, s2, eps, y0,
                     s.settle_cycles, s.record_cycles, s.points_per_cycle, int(s.solver == "fixed"),
                     s.substeps, s.rtol, s.atol, s.max_step / fm, s.step_budget,
                     int(s.locate_switches), int(s.breakpoints), out, np.empty((0, L.N_HIST)),
                     L.NO_STOP)
    red[:] = out
    return int(st)
