"""Parametric sweeps: systems x varied parameters x pinion speeds, in parallel.

The grid is flattened to arrays once (:class:`Grid`), cut into blocks of points, and the
blocks run on a pool of Python threads, each calling the jitted serial driver
``kernel.blocks.run_block`` with the GIL released ("threads over nogil kernels"). Blocks are
handed out dynamically, costliest first, so slow points (low speed, stiff bearings) do
not leave a core idle at the end. Each point writes only its own output rows, so the
results are bit-for-bit identical for any thread count and any blocking. No time history
is stored: every metric is an in-loop reduction of the kernel.

The grid itself (:class:`~dytem_fast.sweeper.grid.Grid` built whole, and the lazy
:class:`~dytem_fast.sweeper.grid.LazyGrid` that :func:`build_grid` returns: the spec and
the variant index, whose chunks build only their own variants) is in
:mod:`dytem_fast.sweeper.grid`.
"""

from __future__ import annotations

import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from ..errors import ValidationError
from ..kernel import layout as L
from ..kernel.blocks import run_block
from ..kernel.layout import GridTables
from ..kernel.pack import (check_quasi_static, check_rpm, initial_state, metrics_from_reductions,
                           order_amplitudes, params_vector, run_controls, static_maxima,
                           table_arrays)
from ..options import Settings
from ..schema import METHODS, MODELS
from ..system import OVERRIDES, GearSystem
from .grid import (MESH_KEYS, Grid, LazyGrid, _concat_tables,  # noqa: F401
                   _labels, _variant, check_poincare_window, excitation_period_cycles)
from ..sweep_table import (GRID_UNITS, ISO_UNITS, LIST_COLUMNS, RESPONSE_UNITS,  # noqa: F401
                           assemble, column_units, iso_columns, response_columns, results_frame)




def _as_systems(systems) -> dict[str, GearSystem]:
    if isinstance(systems, GearSystem):
        return {systems.name or "system": systems}
    if isinstance(systems, Mapping):
        out = {}
        for name, sys_ in systems.items():
            if not isinstance(sys_, GearSystem):
                raise ValidationError(f"systems[{name!r}]", type(sys_).__name__, "must be a GearSystem")
            out[str(name)] = sys_
        if not out:
            raise ValidationError("systems", "{}", "needs at least one system")
        return out
    raise ValidationError("systems", type(systems).__name__, "must be a GearSystem or a mapping name -> GearSystem")


def _per_system(value, names, key: str, allowed) -> dict[str, str]:
    if isinstance(value, str):
        value = {n: value for n in names}
    elif isinstance(value, Mapping):
        unknown = set(value) - set(names)
        if unknown:
            raise ValidationError(key, sorted(unknown)[0], f"names no system of the sweep ({', '.join(names)})")
        value = {n: value.get(n, next(iter(allowed))) for n in names}
    else:
        raise ValidationError(key, value, "must be a string or a mapping system -> string")
    for n, v in value.items():
        if v not in allowed:
            raise ValidationError(key, v, f"must be one of {', '.join(allowed)}")
    return value


def _check_vary(vary) -> list[tuple[tuple[str, ...], list[tuple]]]:
    """Normalise ``vary`` to [(names, [values tuple, ...]), ...].

    A key is one parameter name, or several joined by "+" (or a tuple of names) that are
    varied together: their values are given as a list of tuples of equal length."""
    if vary is None:
        return []
    if not isinstance(vary, Mapping):
        raise ValidationError("vary", vary, "must be a mapping parameter -> list of values")
    out = []
    seen: set[str] = set()
    for key, values in vary.items():
        names = tuple(key) if isinstance(key, tuple) else tuple(str(key).split("+"))
        label = "+".join(names)
        for name in names:
            if name not in OVERRIDES:
                raise ValidationError(f"vary.{label}", values, f"unknown parameter {name!r}; known: {', '.join(sorted(OVERRIDES))}")
            if name in seen:
                raise ValidationError(f"vary.{label}", values, f"{name} is varied twice")
            seen.add(name)
        vals = list(values) if isinstance(values, (list, tuple, np.ndarray)) else [values]
        if not vals:
            raise ValidationError(f"vary.{label}", values, "needs at least one value")
        if len(names) == 1:
            vals = [(v,) for v in vals]
        else:
            for v in vals:
                if not isinstance(v, (list, tuple)) or len(v) != len(names):
                    raise ValidationError(f"vary.{label}", v, f"each value must be a list of {len(names)} values, one per parameter")
            vals = [tuple(v) for v in vals]
        out.append((names, vals))
    return out


#: grids of at most this many system variants are built whole when made (every variant
#: validated before any work, as before issue 17); larger ones stay lazy (:class:`LazyGrid`)
EAGER_VARIANTS = 4096


def build_grid(systems, rpm, *, vary=None, settings: Settings, method="ste", model="dytem",
               eager: bool | None = None) -> "LazyGrid":
    """Validate and return the grid (raises ValidationError before any work).

    The grid is a :class:`LazyGrid`: the sweep's spec and the variant index. Up to
    EAGER_VARIANTS variants (or with ``eager`` True) it is built whole at once, so every
    variant is validated here; above, each varied value is validated on every case here
    and a variant's kernel inputs are built only where they are used (``chunk``: a
    chunk builds only its variants, on a Dask worker too)."""
    systems = _as_systems(systems)
    names = list(systems)
    models = _per_system(model, names, "model", MODELS)
    methods = _per_system(method, names, "method", METHODS)
    rpm_arr = np.atleast_1d(np.asarray(rpm, dtype=float))
    if rpm_arr.size == 0:
        raise ValidationError("rpm", "[]", "needs at least one speed")
    for r in rpm_arr:
        check_rpm(float(r))
    groups = _check_vary(vary)
    grid = LazyGrid(systems, names, models, methods, rpm_arr, groups, settings)
    if eager or (eager is None and grid.n_variants <= EAGER_VARIANTS):
        grid.materialize()
    else:
        grid.validate()
    return grid


def default_threads() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


def blocks_of(grid: Grid, block_size: int | None, threads: int) -> list[np.ndarray]:
    """Blocks of consecutive points, ordered costliest first (dynamic scheduling)."""
    n = grid.size
    if block_size is None:
        block_size = max(1, min(8, math.ceil(n / (32 * threads))))
    blocks = [np.arange(s, min(s + block_size, n), dtype=np.int64) for s in range(0, n, block_size)]
    cost = grid.cost()
    blocks.sort(key=lambda b: -float(cost[b].sum()))
    return blocks


def run_grid(grid: Grid, points: np.ndarray | None = None, *, threads: int | None = None,
             block_size: int | None = None, progress: Callable[[int, int], None] | None = None,
             stop: threading.Event | None = None,
             stop_flag: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Run the grid's points (all, or ``points``); returns (reductions, status) for all
    rows (rows not run hold NaN reductions and status -1).

    stop: blocks not yet started are skipped once it is set. stop_flag: an int64[1]
    array the kernel reads every few hundred steps; the caller sets it to 1 to end the
    points running now too (their status is INTERRUPTED): Ctrl-C within milliseconds
    even inside one long point."""
    s = grid.settings
    if s.start == "shooting":  # the time-marching kernel would silently march instead
        raise ValidationError("start", s.start, "a shooting sweep runs by "
                              "dytem_fast.continuation.continuation_sweep, not run_grid")
    threads = default_threads() if threads is None else int(threads)
    if threads < 1:
        raise ValidationError("threads", threads, "must be >= 1")
    red = np.full((grid.size, s.reduction_size), np.nan)
    status = np.full(grid.size, -1, dtype=np.int64)
    blocks = blocks_of(grid, block_size, threads)
    if points is not None:
        wanted = np.zeros(grid.size, bool)
        wanted[np.asarray(points, dtype=np.int64)] = True
        blocks = [b[wanted[b]] for b in blocks]
        blocks = [b for b in blocks if b.size]
    total = int(sum(b.size for b in blocks))
    tables = GridTables(grid.variant, grid.fmesh, grid.vparams, grid.vy0s, grid.vtable_id,
                        *grid.tables)
    controls = run_controls(s)

    def work(block):
        if stop is not None and stop.is_set():
            return 0
        run_block(block, tables, controls, red, status,
                  L.NO_STOP if stop_flag is None else stop_flag)
        return block.size

    done = 0
    if progress:
        progress(0, total)
    if threads == 1:
        for b in blocks:
            done += work(b)
            if progress:
                progress(done, total)
    else:
        with ThreadPoolExecutor(max_workers=threads) as pool:
            for n in pool.map(work, blocks):
                done += n
                if progress:
                    progress(done, total)
    return red, status


#: Points per chunk of an in-memory sweep (the reductions of one chunk are held at a time).
SWEEP_CHUNK = 8192


def grid_sweep(systems, rpm, *, settings: Settings, vary=None, method="ste", model="dytem",
               threads: int | None = None, block_size: int | None = None,
               progress: Callable[[int, int], None] | None = None) -> pd.DataFrame:
    """The table of a time-marching sweep (every point on its own from ``settings``'
    start), in memory: :func:`dytem_fast.sweep` without shooting or a run-up."""
    grid = build_grid(systems, rpm, vary=vary, settings=settings, method=method, model=model)
    # in chunks, so that the kernel's reductions (0.4 kB a point) are held for one chunk
    # only; the metrics go straight into the table's columns
    cols: dict | None = None
    status_all = np.empty(grid.size, dtype=np.int64)
    for start_row in range(0, grid.size, SWEEP_CHUNK):
        rows = np.arange(start_row, min(start_row + SWEEP_CHUNK, grid.size))
        sub = grid.subset(rows, labels=False)
        tick = None if progress is None else (lambda d, t, o=start_row: progress(o + d, grid.size))
        red, status = run_grid(sub, threads=threads, block_size=block_size, progress=tick)
        m = metrics_from_reductions(red, status, sub.w0, sub.static)
        m.update(order_amplitudes(red, settings, sub.periods, status))
        m.update(iso_columns(grid.viso, sub.variant, grid.labels["rpm"].to_numpy()[rows]))
        m.update(response_columns(red, settings, status, sub.fmesh))
        if cols is None:
            cols = {k: np.empty(grid.size, dtype=v.dtype) for k, v in m.items()}
        for k, v in m.items():
            cols[k][rows] = v
        status_all[rows] = status
        del red, m
    return assemble(grid.labels, cols, status_all, max_period=settings.max_period)

