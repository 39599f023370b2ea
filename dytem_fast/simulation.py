"""One operating point by time marching (:func:`march_point`), and :class:`Response`, the
result of every operating point: time-marched here, or periodic by shooting
(:func:`dytem_fast.shooting.simulate_shooting`, which adds ``orbit``). The public entry
point, which dispatches on ``start``, is :func:`dytem_fast.api.simulate`.
"""

from __future__ import annotations

import functools
import math
import weakref
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .interrupt import interruptible_run
from .kernel import driver, layout as L
from .kernel.pack import (check_quasi_static, check_rpm, dyte_nan, initial_state,
                          metrics_from_reductions, order_amplitudes, order_columns, order_slot,
                          params_vector, static_maxima, table_arrays, whole_periods)
from .options import SETTLED_TOLERANCE, Settings
from .schema import HISTORY_INDEX as _HIST_INDEX, HISTORY_UNITS, METRIC_UNITS, OK
from .schema import STATUS_MESSAGES, STATUS_NAMES
from .system import GearSystem

try:  # pandas >= 3.0: a frame from its blocks, no inference (history_frame)
    from pandas.api.internals import create_dataframe_from_blocks as _from_blocks
except ImportError:  # older pandas: the dict-of-columns constructor
    _from_blocks = None


@dataclass
class Response:
    """Result of one operating point.

    ``metrics``: the dynamic factors and other reductions over the recording window
    (names and units in :data:`dytem_fast.schema.METRIC_UNITS`), plus ``status``
    and ``message``. ``history``: one row per output point of the recording window
    (units in :data:`HISTORY_UNITS`), or None when not kept. ``tooth_force`` and the root
    stresses of the history belong to one tracked tooth pair: the pair that enters
    contact at the start of the recording window (zero outside its engagement).

    The history is kept as the kernel wrote it, ``history_array`` (rows x 16, the columns
    of :data:`HISTORY_UNITS` in that order), and the pandas table ``history`` is built
    from it on first access (a DataFrame costs about 1-2 ms, more than the kernel at many
    points); :meth:`history_column` reads one column as a numpy view without pandas.
    """

    system: GearSystem
    rpm: float
    settings: Settings
    metrics: dict
    history_array: np.ndarray | None = None
    units: dict = field(default_factory=lambda: dict(METRIC_UNITS))
    #: start="shooting": the periodic orbit (dytem_fast.shooting.Orbit; None where none was
    #: found, and for a time-marched point)
    orbit: object | None = None

    @functools.cached_property
    def history(self) -> pd.DataFrame | None:
        """The history table (built once, on first access), or None when not kept."""
        if self.history_array is None:
            return None
        return history_frame(self.history_array, self.history_array.shape[0])

    def history_column(self, name: str) -> np.ndarray:
        """One history column (a name of :data:`HISTORY_UNITS`) as a read-only numpy view."""
        if self.history_array is None:
            raise ValueError("no history was kept (simulate(..., history=False))")
        if name not in _HIST_INDEX:
            raise KeyError(f"{name!r}: not a history column; known: {', '.join(_HIST_INDEX)}")
        col = self.history_array[:, _HIST_INDEX[name]]
        col.flags.writeable = False
        return col

    @property
    def ok(self) -> bool:
        return self.metrics["status"] == "ok"


def march_point(system: GearSystem, rpm: float, settings: Settings, *,
                history: bool = True) -> Response:
    """One operating point by time marching from the ``settings.start`` state (steady or
    transient): ``settle_cycles`` run, ``record_cycles`` recorded (arguments as
    :func:`dytem_fast.api.simulate`)."""
    rpm = check_rpm(rpm)
    check_quasi_static(system, rpm, settings)
    base, y0, tables = point_inputs(system, settings)
    p = base.copy()
    p[L.P_FMESH] = system.mesh_frequency(rpm)  # the one entry that depends on the speed
    km, xs, period, interp, bps, share, s1, s2, eps = tables
    n_rec = settings.record_cycles * settings.points_per_cycle
    hist = np.zeros((n_rec if history else 0, L.N_HIST))
    red = np.zeros(settings.reduction_size)
    def call(stop):
        return driver.run_point(
            p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
            settings.settle_cycles, settings.record_cycles,
            settings.points_per_cycle, int(settings.solver == "fixed"),
            settings.substeps, settings.rtol, settings.atol,
            settings.max_step / p[L.P_FMESH], settings.step_budget,
            int(settings.locate_switches), int(settings.breakpoints), red, hist, stop)

    status = interruptible_run(call, settings.step_budget)
    metrics = point_metrics(system, settings, red, status)
    metrics["status"] = STATUS_NAMES[status]
    metrics["message"] = STATUS_MESSAGES[status]
    rows = int(min(n_rec, red[L.R_N])) if status == OK else int(red[L.R_N])
    return Response(system, rpm, settings, metrics, hist[:rows] if history else None)


#: system -> {(method, model, start): (parameter vector less its speed, y0, tables)}, the
#: kernel inputs of :func:`point_inputs`; weak keys, so a system dropped by the caller
#: is dropped here too
_INPUTS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def point_inputs(system: GearSystem, settings: Settings) -> tuple:
    """(parameter vector with the mesh frequency of 1 rpm, initial state, mesh tables) of
    ``system`` under ``settings`` (:func:`~dytem_fast.kernel.pack.params_vector`,
    :func:`~dytem_fast.kernel.pack.initial_state`, :func:`~dytem_fast.kernel.pack.table_arrays`),
    read-only. Only the mesh frequency of the parameter vector depends on the speed, so the
    caller copies the vector and sets ``P_FMESH``.

    Cached per system (a frozen :class:`GearSystem` with a frozen mesh table: its
    identity fixes its content) and per method, model and start, the only settings these
    inputs read: they cost about 17 us a call of numpy on 12- and 34-element arrays,
    several per cent of a short point. Other system types are not cached."""
    key = (settings.method, settings.model, settings.start)
    cacheable = type(system) is GearSystem
    if cacheable:
        found = _INPUTS.get(system)
        if found is not None and key in found:
            return found[key]
    p = params_vector(system, 1.0, settings)
    y0 = initial_state(system, settings)
    p.flags.writeable = False
    y0.flags.writeable = False
    inputs = (p, y0, table_arrays(system.mesh))
    if cacheable:
        _INPUTS.setdefault(system, {})[key] = inputs
    return inputs


def point_metrics(system: GearSystem, settings: Settings, red: np.ndarray, status: int) -> dict:
    """The metrics of one run (scalars) from its reductions (``simulate``, shooting).

    A run that ended OK with output points takes :func:`_ok_point_metrics`, the one-row
    reading of the vectorised reductions without numpy's per-call overhead on 1-element
    arrays (they cost 0.4 ms a point: more than the kernel on the compliant-bearing
    systems; bit-identical, tests/test_point_metrics.py); any other the vectorised path."""
    if status == OK and red[L.R_N] > 0:
        return _ok_point_metrics(system, settings, red)
    return _vector_point_metrics(system, settings, red, status)


def _vector_point_metrics(system: GearSystem, settings: Settings, red: np.ndarray,
                          status: int) -> dict:
    """:func:`point_metrics` by the sweep's vectorised reductions on one row."""
    static = np.array([static_maxima(system.mesh, settings.points_per_cycle)])
    m = metrics_from_reductions(red[None, :], np.array([status]),
                                np.array([system.static_load]), static)
    dyte_nan(m, np.array([settings.model]))
    m.update(order_amplitudes(red[None, :], settings, np.array([system.mesh.period]),
                                  np.array([status])))
    return {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in m.items()}


def _np_max(a: float, b: float) -> float:
    """np.maximum of two floats: NaN propagates, and a tie returns ``b`` (its zero sign:
    np.maximum(-0.0, 0.0) is 0.0, np.maximum(0.0, -0.0) is -0.0)."""
    return a if (a > b or a != a) else b


def _ok_point_metrics(system: GearSystem, settings: Settings, red: np.ndarray) -> dict:
    """:func:`_vector_point_metrics` of a run with status OK and output points, in
    Python floats: the same IEEE operations in the same order, key for key (the
    formulas are those of :func:`dytem_fast.kernel.pack.metrics_from_reductions` and
    :func:`~dytem_fast.kernel.pack.order_amplitudes`)."""
    r = red.tolist()
    w0 = float(system.static_load)
    s_pair, s_1, s_2 = static_maxima(system.mesh, settings.points_per_cycle)
    n = r[L.R_N]
    mean_x = r[L.R_SUM_X] / n
    var = _np_max(r[L.R_SUM_X2] / n - mean_x * mean_x, 0.0)  # numpy squares by x * x
    change = _np_max(abs(r[L.R_MAX_W] - r[L.R_PRE_MAX_W]),
                     abs(r[L.R_MIN_W] - r[L.R_PRE_MIN_W])) / w0
    dyte = settings.model == "dyte"
    pre = r[L.R_PRE_N] > 0
    m = {
        "df_pinion": r[L.R_MAX_S1] / (w0 * s_1),
        "df_gear": r[L.R_MAX_S2] / (w0 * s_2),
        "df_force": r[L.R_MAX_PAIR] / (w0 * s_pair),
        "max_mesh_force": r[L.R_MAX_W],
        "min_mesh_force": r[L.R_MIN_W],
        "mean_mesh_force": r[L.R_SUM_W] / n,
        "dte_pp": r[L.R_MAX_X] - r[L.R_MIN_X],
        "dte_rms": math.sqrt(var),
        "max_bearing_force_pinion": r[L.R_MAX_FB1],
        "max_bearing_force_gear": r[L.R_MAX_FB2],
        "max_shaft_torque_pinion": math.nan if dyte else r[L.R_MAX_T1],
        "max_shaft_torque_gear": math.nan if dyte else r[L.R_MAX_T2],
        "separation_fraction": r[L.R_N_SEP] / n,
        "backside_fraction": r[L.R_N_BACK] / n,
        "regime_switches": int(r[L.R_SWITCHES]),
        "settled": bool(pre and change <= SETTLED_TOLERANCE),
        "settle_change": change if pre else math.nan,
        "steps": int(r[L.R_STEPS]),
        "rejected_steps": int(r[L.R_REJECTED]),
        "rhs_evals": int(r[L.R_NFEV]),
        "max_error_estimate": r[L.R_MAX_ERR],
        "located_switches": int(r[L.R_EVENTS]),
    }
    if settings.orders == 0 or red.size < settings.reduction_size:
        return m  # no order sums
    orders, ppc = settings.orders, settings.points_per_cycle
    names, keep = _order_keep(orders, ppc, round(n / ppc), system.mesh.period)
    # the order sums: per half order DTE re, im, force re, im (order_slot); |.| in one
    # numpy call, in that order: DTE of the half order, its force, the next half order...
    sums = red[L.R_ORD0:L.R_ORD0 + 8 * orders]
    mag = np.hypot(sums[0::2], sums[1::2]).tolist()
    scale = 2.0 / n  # numpy's 2.0 / n * hypot: the same product, element by element
    amp = mag[0::2] + mag[1::2]  # the columns' order: every DTE order, then every force order
    m.update(zip(names, [scale * a if k else math.nan for a, k in zip(amp, keep)]))
    return m


@functools.lru_cache(maxsize=32)
def _order_layout(orders: int, ppc: int):
    """(names, index of the real sums, of the imaginary sums, half order, order below the
    Nyquist order ppc / 2) of the order-amplitude columns, in their order
    (:func:`dytem_fast.kernel.pack.order_columns`)."""
    names, ia, half, below = [], [], [], []
    for col, _, order in order_columns(orders):
        h = int(round(2 * order))
        names.append(col)
        ia.append(order_slot(col, order))
        half.append(h % 2 == 1)
        below.append(order < ppc / 2)
    ia = np.array(ia)
    return tuple(names), ia, ia + 1, np.array(half), np.array(below)


@functools.lru_cache(maxsize=256)
def _order_keep(orders: int, ppc: int, window_cycles: int, period: float) -> tuple:
    """(names, keep) of the order-amplitude columns, in :func:`_order_layout`'s order:
    whether each has a value, i.e. its order is below the Nyquist order and the window
    holds a whole number of its periods (:func:`dytem_fast.kernel.pack.whole_periods`).
    Cached: a point's window and its table's period repeat from call to call, and numpy
    on scalars costs more than the rest of the metrics."""
    names, ia, ib, half, below = _order_layout(orders, ppc)
    # the order sums' layout that _ok_point_metrics reads by slices
    assert ia.tolist() == [L.R_ORD0 + 4 * (i % (2 * orders)) + 2 * (i >= 2 * orders)
                           for i in range(4 * orders)]
    keep = {h: bool(whole_periods(np.int64(window_cycles), np.array([float(period)]), h)[0])
            for h in (False, True)}
    return names, tuple(bool(b) and keep[bool(h)] for h, b in zip(half, below))


_REGIME_COL = _HIST_INDEX["regime"]
_FLOAT_COLS = np.array([i for i in range(len(_HIST_INDEX)) if i != _REGIME_COL])


def history_frame(hist: np.ndarray, rows: int) -> pd.DataFrame:
    """The first ``rows`` rows of a kernel history array as ``Response.history`` (its own
    copy of the data): float64 columns, ``regime`` as int8, columns in
    :data:`HISTORY_UNITS` order, a RangeIndex, the units in ``attrs["units"]``.

    Built from its two blocks where pandas has ``pandas.api.internals.create_dataframe_from_blocks``
    (pandas >= 3.0): the dict-of-columns constructor spends about 0.27 ms a table on
    type inference, per-column checks and block consolidation, the blocks 0.03 ms
    (``benchmarks/bench_scipy.py``, its fixed cost by part);
    tests/test_simulation_fixed_cost.py checks that both give the same frame."""
    if _from_blocks is None:
        return history_frame_by_columns(hist, rows)
    data = hist[:rows]
    floats = np.ascontiguousarray(data.T[_FLOAT_COLS])  # (columns, rows): a copy, by column
    regime = data[:, _REGIME_COL].astype(np.int8)[None, :]
    frame = _from_blocks([(floats, _FLOAT_COLS), (regime, np.array([_REGIME_COL]))],
                         index=pd.RangeIndex(rows), columns=_history_columns().view())
    frame.attrs["units"] = dict(HISTORY_UNITS)
    return frame


@functools.cache
def _history_columns() -> pd.Index:
    """The history's column labels as pandas infers them from the names (built once: the
    inference costs about 0.1 ms; each table gets its own view of it, so a table's
    ``columns.name`` set by a user stays that table's)."""
    return pd.Index(list(_HIST_INDEX))


def history_frame_by_columns(hist: np.ndarray, rows: int) -> pd.DataFrame:
    """:func:`history_frame` by pandas' dict-of-columns constructor (any pandas)."""
    cols = {name: hist[:rows, idx].copy() for name, idx in _HIST_INDEX.items()}
    cols["regime"] = cols["regime"].astype(np.int8)
    frame = pd.DataFrame(cols, copy=False)
    frame.attrs["units"] = dict(HISTORY_UNITS)
    return frame
