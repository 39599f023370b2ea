"""The two entry points of the library: :func:`simulate` (one operating point) and
:func:`sweep` (a grid of them). This is the only place that dispatches on ``start``,
``direction`` and ``march``: to the time march (:func:`dytem_fast.simulation.march_point`),
to shooting (:func:`dytem_fast.shooting.simulate_shooting`), to the threaded grid march
(:mod:`dytem_fast.sweeper`), to continuation (:func:`dytem_fast.continuation.continuation_sweep`)
or to a run-up / run-down (:func:`dytem_fast.runup.march_sweep`).

The keyword arguments are the run settings of :data:`dytem_fast.options.RUN_SETTINGS`, with
the same names and defaults (``tests/test_options_schema.py`` checks it); they are spelled
out here so that help() and editors show them.
"""

from __future__ import annotations

from typing import Callable

import pandas as pd

from . import sweeper
from .continuation import continuation_sweep
from .errors import ValidationError
from .options import SETTING_NAMES, SWEEP_ONLY_SETTINGS, Settings
from .runup import march_sweep
from .shooting import simulate_shooting
from .simulation import Response, march_point
from .system import GearSystem


def _run_settings(given: dict, names=SETTING_NAMES) -> dict:
    """The run settings among a function's arguments (``locals()``), by name."""
    return {name: given[name] for name in names if name in given}


#: the run settings that simulate() takes, in order (all but the sweep-only ones)
_SIMULATE_SETTINGS = tuple(n for n in SETTING_NAMES if n not in SWEEP_ONLY_SETTINGS)
#: the validated Settings of recent simulate() calls, by their arguments (:func:`_point_settings`)
_SETTINGS: dict = {}
_SETTINGS_KEPT = 256


def _point_settings(given: dict) -> Settings:
    """``Settings`` of simulate()'s arguments (its ``locals()``), remembered by the
    arguments' types and values: the checks of every run setting cost about 11 us,
    several per cent of a short point, and a loop over speeds repeats the same
    arguments. Settings are frozen, so one instance serves every call with equal
    arguments; the types are part of the key (True is not 1, numpy floats are not
    floats). Arguments that cannot be hashed, and arguments that do not validate (their
    ValidationError is raised each time), are not remembered."""
    values = tuple(map(given.__getitem__, _SIMULATE_SETTINGS))
    try:
        key = (values, tuple(map(type, values)))
        found = _SETTINGS.get(key)
    except TypeError:  # an unhashable value: validate it as given
        return Settings(**_run_settings(given))
    if found is None:
        found = Settings(**_run_settings(given))
        if len(_SETTINGS) >= _SETTINGS_KEPT:
            _SETTINGS.clear()
        _SETTINGS[key] = found
    return found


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
      the mesh, no bearing inertia or damping: :func:`dytem_fast.kernel.rhs.mesh_force`),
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
    shooting: options of the shooting solver (:class:`dytem_fast.options.ShootingOptions`:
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
      docstring of :mod:`dytem_fast.kernel.driver`); on by default.
    history: keep the time history of the recording window.
    orders: the metrics add the DTE and mesh-force amplitudes at the mesh orders 0.5, 1,
      1.5, ..., ``orders`` over the recording window (``dte_order_1``, ``force_order_1_5``,
      ...: :func:`dytem_fast.kernel.pack.order_amplitudes`); 0 for none.
    """
    settings = _point_settings(locals())
    if settings.start == "shooting":  # the periodic steady state by shooting
        return simulate_shooting(system, rpm, settings, history=history, options=shooting)
    return march_point(system, rpm, settings, history=history)


def sweep(systems, rpm, *, vary=None, method="ste", model="dytem", start="steady",
          settle_cycles: int = 100, record_cycles: int = 20, points_per_cycle: int = 50,
          solver: str = "adaptive", rtol: float = 1e-6, atol: float = 1e-12, substeps: int = 8,
          max_step: float = 0.25, max_steps: int | None = None, locate_switches: bool = True,
          breakpoints: bool = True, threads: int | None = None, block_size: int | None = None,
          progress: Callable[[int, int], None] | None = None, direction: str | None = None,
          middle: bool = True, shooting: dict | None = None,
          segments: int | None = None, orders: int = 5, poincare: int = 0,
          max_period: int = 8, march: str | None = None) -> pd.DataFrame:
    """Run a grid of operating points in parallel and return one row per point.

    systems: a :class:`GearSystem` or a mapping name -> system.
    rpm: pinion speeds (rev/min).
    vary: mapping parameter -> values (names of :data:`dytem_fast.system.OVERRIDES`, e.g.
      ``bearing_stiffness``, ``shaft_stiffness_pinion``, ``backlash``,
      ``mesh_damping_ratio``, ``drive_torque``); the grid is the Cartesian product
      systems x vary x rpm, in that order.
    method, model: a string for all systems or a mapping system name -> string
      (``model={"A-DYTE": "dyte"}``); other settings as :func:`simulate`.
    threads: worker threads (default: all cores available to the process).
    progress: callable ``(points_done, points_total)`` called as blocks finish.
    start="shooting" or a ``direction`` ("up", "down", "both", "none"): periodic steady
      states by shooting, continued along speed, with ``middle``, ``segments`` and the
      ``shooting`` options: :func:`dytem_fast.continuation.continuation_sweep` (its columns and rows).
    poincare: Poincare samples kept per point (0: none); adds the columns ``response``,
      ``response_frequency``, ``poincare_dte``, ``poincare_force``
      (:data:`dytem_fast.sweeper.RESPONSE_UNITS`, :mod:`dytem_fast.response`);
      ``max_period``: the longest period-k named.
    march: "up", "down" or "both": time-marched run-up / run-down, each speed started from
      the end state of the one before (:func:`dytem_fast.runup.march_sweep`; a ``branch``
      column says which); rows: every up chain (variant by variant), then every down
      chain, the order ``dytem sweep`` writes them in (:mod:`dytem_fast.runup`).

    Columns: ``system``, ``model``, ``method``, each varied parameter (SI), ``rpm``,
    ``mesh_frequency`` (Hz), every metric of ``simulate`` (same names), the ISO 6336-1
    view ``n_E1``, ``resonance_ratio``, ``kv_iso`` (:data:`dytem_fast.sweeper.ISO_UNITS`),
    ``status`` and ``message``. ``DataFrame.attrs["units"]`` maps every column to its
    unit. A failing point gets its status and message and NaN metrics; the other rows are
    unaffected.
    """
    given = locals()
    by_shooting = start == "shooting" or direction is not None
    if by_shooting and (poincare or march is not None):
        key, val = ("poincare", poincare) if poincare else ("march", march)
        raise ValidationError(key, val, "needs a time-marching sweep (start steady or transient, "
                              "no direction: a sweep by shooting has no Poincare samples)")
    if by_shooting:  # steady states by shooting, continued along speed
        run = _run_settings(given, [n for n in SETTING_NAMES if n not in ("method", "model",
                                    "start", "orders", *SWEEP_ONLY_SETTINGS)])
        return continuation_sweep(
            systems, rpm, vary=vary, direction="none" if direction is None else direction,
            method=method, model=model, middle=middle, shooting=shooting, threads=threads,
            segments=segments, progress=progress, start="shooting" if start == "steady" else start,
            **run)
    settings = Settings(**{**_run_settings(given), "method": "ste", "model": "dytem"})
    if march is not None:  # a run-up / run-down: each speed from the last one's end state
        return march_sweep(systems, rpm, march, vary=vary, settings=settings, method=method,
                           model=model, threads=threads, progress=progress)
    # the threaded grid march, in chunks
    return sweeper.grid_sweep(systems, rpm, settings=settings, vary=vary, method=method,
                              model=model, threads=threads, block_size=block_size,
                              progress=progress)
