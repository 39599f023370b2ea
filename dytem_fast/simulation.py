"""One operating point by time marching (:func:`march_point`), and :class:`Response`, the
result of every operating point: time-marched here, or periodic by shooting
(:func:`dytem_fast.shooting.simulate_shooting`, which adds ``orbit``). The public entry
point, which dispatches on ``start``, is :func:`dytem_fast.api.simulate`.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .interrupt import interruptible
from .kernel import driver, layout as L
from .kernel.pack import (check_quasi_static, check_rpm, order_amplitudes,
                          dyte_nan, initial_state, metrics_from_reductions, params_vector,
                          static_maxima, table_arrays)
from .options import Settings
from .schema import HISTORY_INDEX as _HIST_INDEX, HISTORY_UNITS, METRIC_UNITS, OK
from .schema import STATUS_MESSAGES, STATUS_NAMES
from .system import GearSystem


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
    p = params_vector(system, rpm, settings)
    y0 = initial_state(system, settings)
    km, xs, period, interp, bps, share, s1, s2, eps = table_arrays(system.mesh)
    n_rec = settings.record_cycles * settings.points_per_cycle
    hist = np.zeros((n_rec if history else 0, L.N_HIST))
    red = np.zeros(settings.reduction_size)
    status = interruptible(lambda stop: driver.run_point(
        p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
        settings.settle_cycles, settings.record_cycles,
        settings.points_per_cycle, int(settings.solver == "fixed"),
        settings.substeps, settings.rtol, settings.atol,
        settings.max_step / p[L.P_FMESH], settings.step_budget,
        int(settings.locate_switches), int(settings.breakpoints), red, hist, stop))
    metrics = point_metrics(system, settings, red, status)
    metrics["status"] = STATUS_NAMES[status]
    metrics["message"] = STATUS_MESSAGES[status]
    rows = int(min(n_rec, red[L.R_N])) if status == OK else int(red[L.R_N])
    return Response(system, rpm, settings, metrics, hist[:rows] if history else None)


def point_metrics(system: GearSystem, settings: Settings, red: np.ndarray, status: int) -> dict:
    """The metrics of one run (scalars) from its reductions (``simulate``, shooting)."""
    static = np.array([static_maxima(system.mesh, settings.points_per_cycle)])
    m = metrics_from_reductions(red[None, :], np.array([status]),
                                np.array([system.static_load]), static)
    dyte_nan(m, np.array([settings.model]))
    m.update(order_amplitudes(red[None, :], settings, np.array([system.mesh.period]),
                                  np.array([status])))
    return {k: (v[0].item() if hasattr(v[0], "item") else v[0]) for k, v in m.items()}


def history_frame(hist: np.ndarray, rows: int) -> pd.DataFrame:
    """The first ``rows`` rows of a kernel history array as ``Response.history`` (its own
    copy of the data)."""
    cols = {name: hist[:rows, idx].copy() for name, idx in _HIST_INDEX.items()}
    cols["regime"] = cols["regime"].astype(np.int8)
    frame = pd.DataFrame(cols, copy=False)
    frame.attrs["units"] = dict(HISTORY_UNITS)
    return frame
