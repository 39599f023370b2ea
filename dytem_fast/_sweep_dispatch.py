"""The one public sweep: :func:`sweep` dispatches on ``start``, ``direction`` and
``march`` to a time-marching grid (:func:`dytem_fast.sweeper.grid_sweep`), a sweep by
shooting and continuation (:func:`dytem_fast.continuation.continuation_sweep`) or a
run-up / run-down (:func:`dytem_fast.runup.march_sweep`). Above all three, so that
none of them imports another to dispatch (issue 13; ``dytem_fast.api`` takes it over).
"""

from __future__ import annotations

from typing import Callable

import pandas as pd

from .continuation import continuation_sweep
from .errors import ValidationError
from .kernel.pack import Settings
from .runup import march_sweep
from .sweeper import grid_sweep

__all__ = ["sweep"]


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
      (``model={"A-DYTE": "dyte"}``); other settings as :func:`dytem_fast.simulate`.
    threads: worker threads (default: all cores available to the process).
    progress: callable ``(points_done, points_total)`` called as blocks finish.
    start="shooting" or a ``direction`` ("up", "down", "both", "none"): periodic steady
      states by shooting, continued along speed, with ``middle``, ``segments`` and the
      ``shooting`` options: :func:`dytem_fast.continuation.continuation_sweep` (its columns and rows).
    poincare: Poincare samples kept per point (0: none); adds the columns ``response``,
      ``response_frequency``, ``poincare_dte``, ``poincare_force`` (:data:`dytem_fast.sweeper.RESPONSE_UNITS`,
      :mod:`dytem_fast.response`); ``max_period``: the longest period-k named.
    march: "up", "down" or "both": time-marched run-up / run-down, each speed started from
      the end state of the one before (:func:`dytem_fast.runup.march_sweep`; a ``branch``
      column says which).

    Columns: ``system``, ``model``, ``method``, each varied parameter (SI), ``rpm``,
    ``mesh_frequency`` (Hz), every metric of ``simulate`` (same names), the ISO 6336-1
    view ``n_E1``, ``resonance_ratio``, ``kv_iso`` (:data:`dytem_fast.sweeper.ISO_UNITS`), ``status`` and
    ``message``. ``DataFrame.attrs["units"]`` maps every column to its unit. A failing
    point gets its status and message and NaN metrics; the other rows are unaffected.
    """
    if (start == "shooting" or direction is not None) and (poincare or march is not None):
        key, val = ("poincare", poincare) if poincare else ("march", march)
        raise ValidationError(key, val, "needs a time-marching sweep (start steady or transient, "
                              "no direction: a sweep by shooting has no Poincare samples)")
    if start == "shooting" or direction is not None:  # steady states by shooting: continuation.py
        return continuation_sweep(
            systems, rpm, vary=vary, direction="none" if direction is None else direction,
            method=method, model=model, middle=middle, shooting=shooting, threads=threads,
            segments=segments, progress=progress, start="shooting" if start == "steady" else start,
            settle_cycles=settle_cycles, record_cycles=record_cycles,
            points_per_cycle=points_per_cycle, solver=solver, rtol=rtol, atol=atol,
            substeps=substeps, max_step=max_step, max_steps=max_steps,
            locate_switches=locate_switches, breakpoints=breakpoints)
    settings = Settings(method="ste", model="dytem", start=start, settle_cycles=settle_cycles,
                        record_cycles=record_cycles, points_per_cycle=points_per_cycle,
                        solver=solver, rtol=rtol, atol=atol, substeps=substeps,
                        max_step=max_step, max_steps=max_steps,
                        locate_switches=locate_switches, breakpoints=breakpoints,
                        orders=orders, poincare=poincare, max_period=max_period)
    if march is not None:  # a run-up / run-down: each speed from the last one's end state
        return march_sweep(systems, rpm, march, vary=vary, settings=settings, method=method,
                           model=model, threads=threads, progress=progress)
    return grid_sweep(systems, rpm, settings=settings, vary=vary, method=method, model=model,
                      threads=threads, block_size=block_size, progress=progress)
