"""One operating point: :func:`simulate` runs the kernel and returns a :class:`Response`."""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .interrupt import interruptible
from .kernel import dopri5 as K
from .kernel.pack import (METRIC_UNITS, STATUS_MESSAGES, STATUS_NAMES, Settings,
                          check_quasi_static, check_rpm, order_amplitudes,
                          dyte_nan, initial_state, metrics_from_reductions, params_vector,
                          static_maxima, table_arrays)
from .system import GearSystem

#: History column -> unit (``Response.history``).
HISTORY_UNITS = {
    "time": "s", "position": "mesh cycles", "mesh_force": "N", "tooth_force": "N",
    "root_stress_pinion": "Pa", "root_stress_gear": "Pa", "dte": "m",
    "y_pinion": "m", "y_gear": "m", "bearing_force_pinion": "N", "bearing_force_gear": "N",
    "shaft_torque_pinion": "N*m", "shaft_torque_gear": "N*m", "regime": "-",
    "mesh_stiffness": "N/m", "static_te": "m",
}
_HIST_INDEX = {
    "time": K.H_TIME, "position": K.H_POS, "mesh_force": K.H_W, "tooth_force": K.H_TOOTH,
    "root_stress_pinion": K.H_S1, "root_stress_gear": K.H_S2, "dte": K.H_DTE,
    "y_pinion": K.H_Y1, "y_gear": K.H_Y2, "bearing_force_pinion": K.H_FB1,
    "bearing_force_gear": K.H_FB2, "shaft_torque_pinion": K.H_T1, "shaft_torque_gear": K.H_T2,
    "regime": K.H_REGIME, "mesh_stiffness": K.H_KM, "static_te": K.H_XS,
}


@dataclass
class Response:
    """Result of one operating point.

    ``metrics``: the dynamic factors and other reductions over the recording window
    (names and units in :data:`dytem_fast.kernel.pack.METRIC_UNITS`), plus ``status``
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
    #: start="shooting": the periodic orbit (dytem_fast.shooting.Orbit) or None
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

    def plot(self, axes=None, *, x: str = "cycles"):
        """The recording window: mesh force, DTE, bearing forces, shaft torques, contact
        regime shaded (:func:`dytem_fast.plots.plot_history`); returns the Figure."""
        from .plots import plot_history

        return plot_history(self, axes=axes, x=x)


def simulate(system: GearSystem, rpm: float, *, method: str = "ste", model: str = "dytem",
             start: str = "steady", settle_cycles: int = 100, record_cycles: int = 20,
             points_per_cycle: int = 50, solver: str = "adaptive", rtol: float = 1e-6,
             atol: float = 1e-12, substeps: int = 8, max_step: float = 0.25,
             max_steps: int | None = None, locate_switches: bool = True,
             breakpoints: bool = True, history: bool = True,
             shooting: dict | None = None, orders: int = 5) -> Response:
    """Simulate the gear system at pinion speed ``rpm`` (rev/min).

    method: ``"ste"`` (time-varying k_m and c_m, MODEL.md eq. 14) or ``"approximate"``
      (constant k = 1/mean(1/k_m), eq. 22-24).
    model: ``"dytem"`` (6 DOF) or ``"dyte"`` (gear pair only, MODEL.md section 10), or
      ``"dytem-qs"``: DYTEM with quasi-static bearings (their deflection W/k in series with
      the mesh, no bearing inertia or damping: :func:`dytem_fast.kernel.dopri5.mesh_force`),
      for bearings far stiffer than the excitation (natural frequencies >= 20x the mesh
      frequency, else a ValidationError): it removes the step-size limit of the stiff
      bearing modes (systems A, B: about 10x faster, dynamic factors within 0.1 %,
      ``benchmarks/bench_stiff.py``); bearing forces are then W itself.
    start: ``"steady"`` (static deflections, zero velocities), ``"transient"`` (all zero,
      torques applied as steps at t = 0) or ``"shooting"`` (the periodic steady state by
      Newton's method on the period map, its Floquet multipliers, and a time-marching
      fallback: :mod:`dytem_fast.shooting`; ``settle_cycles`` are then used only by the
      fallback, the history covers ``record_cycles`` from the orbit (without a history,
      the metrics come from one orbit period: the response repeats), and the metrics add
      ``converged``, ``newton_iterations``, ``shooting_residual``, ``floquet_max``,
      ``stable``, ``orbit_cycles``; ``Response.orbit`` holds the orbit).
    shooting: options of the shooting solver (:class:`dytem_fast.shooting.ShootingOptions`:
      tol, max_iterations, fd_step, trust_radius, floquet_refresh, subharmonic, max_period, fallback,
      record_window).
    settle_cycles, record_cycles: mesh cycles run before recording, and recorded.
    points_per_cycle: output points per mesh cycle (the paper's 50 "contact points").
    solver: ``"adaptive"`` (error control with rtol/atol, dense output at the output
      points) or ``"fixed"`` (``substeps`` equal steps per output interval; the embedded
      error estimate is still computed, its maximum reported as ``max_error_estimate``).
    max_step: largest step, in mesh cycles. max_steps: attempted-step budget (default
      20000 per mesh cycle); a run that exhausts it ends with status ``max_steps``.
    locate_switches, breakpoints: the discontinuity handling of the kernel (module
      docstring of :mod:`dytem_fast.kernel.dopri5`); on by default.
    history: keep the time history of the recording window.
    orders: the metrics add the DTE and mesh-force amplitudes at the mesh orders 0.5, 1,
      1.5, ..., ``orders`` over the recording window (``dte_order_1``, ``force_order_1_5``,
      ...: :func:`dytem_fast.kernel.pack.order_amplitudes`); 0 for none.
    """
    settings = Settings(method=method, model=model, start=start, settle_cycles=settle_cycles,
                        record_cycles=record_cycles, points_per_cycle=points_per_cycle,
                        solver=solver, rtol=rtol, atol=atol, substeps=substeps,
                        max_step=max_step, max_steps=max_steps,
                        locate_switches=locate_switches, breakpoints=breakpoints,
                        orders=orders)
    if settings.start == "shooting":  # periodic steady state by shooting (shooting.py)
        from .shooting import simulate_shooting

        return simulate_shooting(system, rpm, settings, history=history, options=shooting)
    rpm = check_rpm(rpm)
    check_quasi_static(system, rpm, settings)
    p = params_vector(system, rpm, settings)
    y0 = initial_state(system, settings)
    km, xs, period, interp, bps, share, s1, s2, eps = table_arrays(system.mesh)
    n_rec = settings.record_cycles * settings.points_per_cycle
    hist = np.zeros((n_rec if history else 0, K.N_HIST))
    red = np.zeros(settings.reduction_size)
    status = interruptible(lambda stop: K.run_point(
        p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
        settings.settle_cycles, settings.record_cycles,
        settings.points_per_cycle, int(settings.solver == "fixed"),
        settings.substeps, settings.rtol, settings.atol,
        settings.max_step / p[K.P_FMESH], settings.step_budget,
        int(settings.locate_switches), int(settings.breakpoints), red, hist, stop))
    metrics = point_metrics(system, settings, red, status)
    metrics["status"] = STATUS_NAMES[status]
    metrics["message"] = STATUS_MESSAGES[status]
    rows = int(min(n_rec, red[K.R_N])) if status == K.OK else int(red[K.R_N])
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
