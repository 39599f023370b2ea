"""Parametric sweeps: systems x varied parameters x pinion speeds, in parallel.

The grid is flattened to arrays once (:class:`Grid`), cut into blocks of points, and the
blocks run on a pool of Python threads, each calling the jitted serial driver
``kernel.blocks.run_block`` with the GIL released ("threads over nogil kernels"). Blocks are
handed out dynamically, costliest first, so slow points (low speed, stiff bearings) do
not leave a core idle at the end. Each point writes only its own output rows, so the
results are bit-for-bit identical for any thread count and any blocking. No time history
is stored: every metric is an in-loop reduction of the kernel.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np
import pandas as pd

from .errors import ValidationError
from .modes import natural_frequencies
from .kernel import layout as L
from .kernel.blocks import run_block
from .kernel.layout import GridTables
from .kernel.pack import (check_quasi_static, check_rpm, initial_state, metrics_from_reductions,
                          order_amplitudes, params_vector, run_controls, static_maxima,
                          table_arrays)
from .options import Settings
from .schema import METHODS, MODELS
from .system import OVERRIDES, GearSystem, field_unit
from .sweep_table import (GRID_UNITS, ISO_UNITS, LIST_COLUMNS, RESPONSE_UNITS,  # noqa: F401
                          assemble, column_units, iso_columns, response_columns, results_frame)


@dataclass
class Grid:
    """The flattened grid, compact: the kernel's inputs once per system *variant* (one
    system and one combination of the varied parameters), and per point only the
    variant's index, the mesh frequency and the row labels. Per-point parameter rows are
    made inside the kernel's block driver, so the grid costs about 16 B a point plus its
    labels, whatever the size of the parameter vector.
    """

    labels: pd.DataFrame  # system, model, method, varied parameters, rpm, mesh_frequency
    variant: np.ndarray  # (n,) int64: the point's row in the v* arrays
    fmesh: np.ndarray  # (n,) mesh frequency (Hz): the only kernel input that varies with speed
    vparams: np.ndarray  # (nv, N_PARAMS), P_FMESH = that of the variant's first speed
    vy0s: np.ndarray  # (nv, 12) initial states
    vtable_id: np.ndarray  # (nv,) mesh table of the variant
    vw0: np.ndarray  # (nv,) static loads (N)
    vstatic: np.ndarray  # (nv, 3) static maxima per unit load
    vomega: np.ndarray  # (nv,) highest natural frequency of the variant (rad/s)
    tables: tuple  # concatenated mesh tables for run_block
    settings: Settings
    viso: tuple = ()  # (nv,) dytem_fast.iso6336.IsoView of each variant, or None

    @property
    def size(self) -> int:
        return int(self.variant.shape[0])

    def point_params(self, i: int) -> np.ndarray:
        """The kernel's parameter vector of point ``i`` (a new array)."""
        p = self.vparams[self.variant[i]].copy()
        p[L.P_FMESH] = self.fmesh[i]
        return p

    def y0(self, i: int) -> np.ndarray:
        return self.vy0s[self.variant[i]]

    def table_of(self, i: int) -> int:
        return int(self.vtable_id[self.variant[i]])

    def table(self, i: int) -> tuple:
        """The :func:`~dytem_fast.kernel.pack.table_arrays` tuple of point ``i``'s mesh,
        sliced from the concatenated tables (as the kernel's block driver does)."""
        (km_all, xs_all, tab_off, tab_n, periods, interps, bp_all, bp_off, bp_n, eng_all,
         eng_off, eng_n, eps_all) = self.tables
        tb = self.table_of(i)
        o, nt = tab_off[tb], tab_n[tb]
        bo, eo, ne = bp_off[tb], eng_off[tb], eng_n[tb]
        return (km_all[o:o + nt], xs_all[o:o + nt], float(periods[tb]), int(interps[tb]),
                bp_all[bo:bo + bp_n[tb]], eng_all[0, eo:eo + ne], eng_all[1, eo:eo + ne],
                eng_all[2, eo:eo + ne], float(eps_all[tb]))

    @property
    def w0(self) -> np.ndarray:
        """(n,) static load of every point (N)."""
        return self.vw0[self.variant]

    @property
    def static(self) -> np.ndarray:
        """(n, 3) static maxima per unit load of every point."""
        return self.vstatic[self.variant]

    @property
    def periods(self) -> np.ndarray:
        """(n,) period of every point's mesh table (mesh cycles)."""
        return np.asarray(self.tables[4], dtype=float)[self.vtable_id[self.variant]]

    def subset(self, rows, labels: bool = True) -> "Grid":
        """The grid restricted to ``rows``: point j is this grid's point rows[j], with the
        same variants, tables and settings (the kernel sees identical inputs). ``labels``
        False leaves the row labels out (enough for :func:`run_grid`)."""
        rows = np.asarray(rows, dtype=np.int64)
        keep = labels and self.labels is not None
        labels = self.labels.iloc[rows].reset_index(drop=True) if keep else None
        return dataclasses.replace(self, labels=labels, variant=self.variant[rows],
                                   fmesh=self.fmesh[rows])

    def chunk(self, rows, labels: bool = True) -> "Grid":
        """The grid of ``rows`` with only the variants those rows use (renumbered in
        order), for a task's payload: its size follows the chunk, not the grid (a chunk
        of 1000 points of a 1e5-variant grid carries about 10 variants, not 1e5). The
        mesh tables and their numbering are kept whole (they travel once per worker),
        and the kernel reads every point's inputs by its variant index, so it sees the
        same bytes as in the whole grid (results equal bit for bit). ``labels`` False
        leaves the row labels out."""
        rows = np.asarray(rows, dtype=np.int64)
        used, local = np.unique(self.variant[rows], return_inverse=True)
        keep = labels and self.labels is not None
        labels = self.labels.iloc[rows].reset_index(drop=True) if keep else None
        return dataclasses.replace(
            self, labels=labels, variant=local.astype(np.int64).reshape(-1), fmesh=self.fmesh[rows],
            vparams=self.vparams[used], vy0s=self.vy0s[used], vtable_id=self.vtable_id[used],
            vw0=self.vw0[used], vstatic=self.vstatic[used], vomega=self.vomega[used],
            viso=tuple(self.viso[v] for v in used) if len(self.viso) else ())

    def cost(self) -> np.ndarray:
        """Relative cost estimate per point, for scheduling only: the simulated time span
        (1/f_mesh per cycle) times omega_max^0.7 (an explicit solver's steps grow with
        the stiffest mode; the exponent fits the measured step counts of systems A-E)."""
        return self.vomega[self.variant] ** 0.7 / self.fmesh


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


def build_grid(systems, rpm, *, vary=None, settings: Settings, method="ste", model="dytem") -> Grid:
    """Validate everything and flatten the grid (raises ValidationError before any work)."""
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
    from .units import to_si

    combos = list(itertools.product(*(vals for _, vals in groups))) or [()]
    # One kernel input row per system variant; per point only its variant and speed.
    nr = rpm_arr.size
    from .iso6336 import iso_view

    fmesh, vparams, vy0s, vtable, vw0, vstatic, vomega, viso = ([] for _ in range(8))
    vsystem, vsi = [], []  # per variant: the case name and the varied values (SI)
    tables: list = []
    table_index: dict[int, int] = {}
    for name in names:
        base = systems[name]
        run_set = Settings(**{**settings.__dict__, "model": models[name], "method": methods[name]})
        rebuilt: dict = {}  # this case's systems by their mesh-rebuilding values: each mesh once
        for combo in combos:
            changes = {n: v for (names_, _), vals in zip(groups, combo) for n, v in zip(names_, vals)}
            sys_ = _variant(base, changes, rebuilt)
            si_values = {k: to_si(v, field_unit(k), f"vary.{k}") for k, v in changes.items()}
            mesh = sys_.mesh
            if id(mesh) not in table_index:
                table_index[id(mesh)] = len(tables)
                tables.append(mesh)
            if run_set.model == "dyte":
                vomega.append(math.sqrt(sys_.mesh.mean_stiffness / sys_.mesh_mass))
            else:
                vomega.append(float(natural_frequencies(sys_)[-1]))
            check_quasi_static(sys_, float(rpm_arr.max()), run_set)
            vparams.append(params_vector(sys_, float(rpm_arr[0]), run_set))
            vy0s.append(initial_state(sys_, run_set))
            vtable.append(table_index[id(mesh)])
            vw0.append(sys_.static_load)
            vstatic.append(static_maxima(mesh, settings.points_per_cycle))
            check_poincare_window(mesh.period, settings)
            viso.append(iso_view(sys_))
            f = sys_.teeth_pinion * rpm_arr / 60.0  # GearSystem.mesh_frequency, vectorised
            fmesh.append(f)
            vsystem.append(name)
            vsi.append(si_values)
    nv = len(vparams)
    labels = _labels(vsystem, vsi, models, methods, rpm_arr, fmesh)
    return Grid(labels, np.repeat(np.arange(nv, dtype=np.int64), nr), np.concatenate(fmesh),
                np.array(vparams), np.array(vy0s), np.array(vtable, dtype=np.int64),
                np.array(vw0), np.array(vstatic, dtype=float), np.array(vomega),
                _concat_tables(tables), settings, tuple(viso))


def excitation_period_cycles(period: float) -> int:
    """The Poincare sampling interval of a mesh table of ``period`` mesh cycles: the
    table period where it is a whole number of cycles (the hunting period), else one
    mesh cycle (the rule of output.sample_poincare)."""
    from .shooting import table_period_cycles

    return table_period_cycles(period) or 1


def check_poincare_window(period: float, settings: Settings) -> None:
    """The recording window must hold ``poincare`` excitation periods."""
    n = excitation_period_cycles(period)
    if settings.poincare * n > settings.record_cycles:
        raise ValidationError("poincare", settings.poincare, f"x the excitation period ({n} mesh "
                              f"cycles: the mesh table's period) must be <= record_cycles "
                              f"({settings.record_cycles})")


#: varied keys that rebuild the mesh table (GearSystem.replace): the variants of a case
#: that agree on these share one mesh, built once
MESH_KEYS = ("drive_torque", "load_torque", "base_radius_pinion", "mesh_stiffness", "tip_relief",
             "tip_relief_pinion", "tip_relief_gear")


def _variant(base: GearSystem, changes: dict, rebuilt: dict) -> GearSystem:
    """``base.replace(**changes)``, with the mesh-rebuilding changes (MESH_KEYS) applied
    first and memoised in ``rebuilt``: a mesh rebuild (7 ms at a new drive torque) is
    made once per distinct set of those values, not once per variant. The same fields
    and the same mesh table as one ``replace`` call: the other keys leave the mesh as it
    is (GearSystem.replace rebuilds it only for these)."""
    if not changes:
        return base
    first = {k: v for k, v in changes.items() if k in MESH_KEYS}
    rest = {k: v for k, v in changes.items() if k not in MESH_KEYS}
    if not first:
        return base.replace(**rest)
    key = tuple(sorted((k, repr(v)) for k, v in first.items()))
    mid = rebuilt.get(key)
    if mid is None:
        mid = rebuilt[key] = base.replace(**first)
    return mid.replace(**rest) if rest else mid


def _labels(vsystem: list, vsi: list, models: dict, methods: dict, rpm: np.ndarray,
            fmesh: list) -> pd.DataFrame:
    """The row labels of the grid, built column by column once (one small DataFrame per
    variant cost 4 ms of pandas construction each): system, model, method, the varied
    values (SI), rpm, mesh frequency; the same columns and dtypes as a concat of the
    per-variant frames."""
    nr = rpm.size
    systems = np.repeat(np.array(vsystem, dtype=object), nr)
    cols: dict = {"system": pd.array(systems, dtype="str"),
                  "model": pd.array(np.array([models[n] for n in systems[::nr]], dtype=object).repeat(nr), dtype="str"),
                  "method": pd.array(np.array([methods[n] for n in systems[::nr]], dtype=object).repeat(nr), dtype="str")}
    for key in (vsi[0] if vsi else {}):
        cols[key] = np.repeat(np.array([v[key] for v in vsi]), nr)
    cols["rpm"] = np.tile(rpm, len(vsystem))
    cols["mesh_frequency"] = np.concatenate(fmesh) if fmesh else np.zeros(0)
    return pd.DataFrame(cols)


def _concat_tables(tables):
    km, xs, bp, eng = [], [], [], []
    tab_off, tab_n, periods, interps, bp_off, bp_n, eng_off, eng_n, eps = ([] for _ in range(9))
    o = bo = eo = 0
    for mesh in tables:
        k, x, period, interp, bps, share, s1, s2, e = table_arrays(mesh)
        km.append(k); xs.append(x); bp.append(bps); eng.append(np.vstack([share, s1, s2]))
        tab_off.append(o); tab_n.append(k.size); o += k.size
        bp_off.append(bo); bp_n.append(bps.size); bo += bps.size
        eng_off.append(eo); eng_n.append(share.size); eo += share.size
        periods.append(period); interps.append(interp); eps.append(e)
    i64 = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
    return (np.concatenate(km), np.concatenate(xs), i64(tab_off), i64(tab_n), np.array(periods),
            i64(interps), np.concatenate(bp) if bp else np.zeros(0), i64(bp_off), i64(bp_n),
            np.ascontiguousarray(np.hstack(eng)), i64(eng_off), i64(eng_n), np.array(eps))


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

