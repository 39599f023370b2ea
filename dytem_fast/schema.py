"""Names, units and meanings of everything a run reports: status codes and their messages,
metric, history and grid columns, the method and model names.

Plain Python data (no numba), so that configuration, tables and plots can use it without
compiling anything. The integer codes and array sizes are the kernel's, defined once in
:mod:`dytem_fast.kernel.layout` (plain Python too: importing it compiles nothing) and
named here.
"""

from __future__ import annotations

# the kernel's codes and sizes, by name (status codes, method and model codes, the fixed
# reductions' length, the Poincare block)
from .kernel.layout import (INTERRUPTED, MAX_STEPS, METHOD_APPROX, METHOD_STE,  # noqa: F401
                            MODEL_DYTE, MODEL_DYTEM, MODEL_QSB, N_RED, NON_FINITE, OK,
                            PC_HEAD, PC_UNIT, PC_VALUES, STEP_UNDERFLOW)

#: method name -> kernel code (MODEL.md eq. 14 "ste"; eq. 22-24 "approximate")
METHODS = {"ste": METHOD_STE, "approximate": METHOD_APPROX}
#: model name -> kernel code ("dytem-qs": DYTEM with quasi-static bearings)
MODELS = {"dytem": MODEL_DYTEM, "dyte": MODEL_DYTE, "dytem-qs": MODEL_QSB}
#: how an operating point starts ("shooting": the periodic steady state, dytem_fast.shooting)
STARTS = ("steady", "transient", "shooting")
SOLVERS = ("adaptive", "fixed")

# --------------------------------------------------------- status names, metrics
STATUS_NAMES = {OK: "ok", MAX_STEPS: "max_steps", STEP_UNDERFLOW: "step_underflow",
                NON_FINITE: "non_finite", INTERRUPTED: "interrupted"}
STATUS_MESSAGES = {
    OK: "",
    MAX_STEPS: "maximum number of steps reached before the end of the run; raise max_steps "
                 "or loosen rtol/atol",
    STEP_UNDERFLOW: "step size fell below 1e-12 mesh periods; the response is too violent "
                      "for the tolerances (check the inputs, or loosen rtol/atol)",
    NON_FINITE: "the state became non-finite (inf or NaN); the system is unstable at this "
                  "point or the fixed step is too large (use more substeps or the adaptive solver)",
    INTERRUPTED: "stopped by Ctrl-C before the end of the run (never written as a result)",
}

#: Metric name -> unit. Every simulate() metric and every sweep result column has one.
METRIC_UNITS = {
    "df_pinion": "-", "df_gear": "-", "df_force": "-",
    "max_mesh_force": "N", "min_mesh_force": "N", "mean_mesh_force": "N",
    "dte_pp": "m", "dte_rms": "m",
    "max_bearing_force_pinion": "N", "max_bearing_force_gear": "N",
    "max_shaft_torque_pinion": "N*m", "max_shaft_torque_gear": "N*m",
    "separation_fraction": "-", "backside_fraction": "-", "regime_switches": "-",
    "settled": "-", "settle_change": "-",
    "steps": "-", "rejected_steps": "-", "rhs_evals": "-", "max_error_estimate": "-",
    "located_switches": "-", "status": "-",
    # --- start = "shooting" (dytem_fast/shooting.py, dytem_fast/continuation.py)
    "converged": "-", "newton_iterations": "-", "shooting_residual": "-", "floquet_max": "-",
    "stable": "-", "orbit_cycles": "mesh cycles", "response": "-",
    "branch": "-", "coexisting": "-", "jump": "-", "branch_end": "-", "branch_end_rpm": "rev/min",
}

METRIC_DOC = {
    "df_pinion": "stress-based dynamic factor of the pinion: max dynamic / max static root stress",
    "df_gear": "stress-based dynamic factor of the gear",
    "df_force": "force-based dynamic factor: max dynamic / max static tooth-pair force",
    "max_mesh_force": "maximum mesh force W over the recording window",
    "min_mesh_force": "minimum mesh force (negative: back-side contact)",
    "mean_mesh_force": "mean mesh force (equals W0 in a settled steady state)",
    "dte_pp": "peak-to-peak dynamic transmission error x = R1 th1 - R2 th2",
    "dte_rms": "RMS of the DTE about its mean",
    "max_bearing_force_pinion": "maximum |k1 y1 + c1 y1'|",
    "max_bearing_force_gear": "maximum |k2 y2 + c2 y2'|",
    "max_shaft_torque_pinion": "maximum |kt1 (thD - th1) + ct1 (thD' - th1')| (NaN for DYTE)",
    "max_shaft_torque_gear": "maximum |kt2 (th2 - thL) + ct2 (th2' - thL')| (NaN for DYTE)",
    "separation_fraction": "share of output points in separation (regime 2)",
    "backside_fraction": "share of output points in back-side contact (regime 3)",
    "regime_switches": "regime changes between successive output points in the window",
    "settled": "max and min mesh force of the window within 1 % of W0 of the window before "
               "(a slowly decaying transient can pass: it does not bound the distance from "
               "the steady state)",
    "settle_change": "largest change of max/min mesh force between the two windows, / W0",
    "steps": "accepted steps (whole run)", "rejected_steps": "rejected steps (whole run)",
    "rhs_evals": "right-hand-side evaluations (whole run)",
    "max_error_estimate": "largest embedded error norm of an accepted step (<= 1 adaptive)",
    "located_switches": "contact switches located on the dense output (whole run)",
    "status": "ok, max_steps, step_underflow or non_finite",
    # --- start = "shooting" (dytem_fast/shooting.py, dytem_fast/continuation.py)
    "converged": "Newton found the periodic orbit (else the row is the time-marched fallback)",
    "newton_iterations": "Newton iterations (Jacobian solves), all attempts of the point",
    "shooting_residual": "closure error |z(T) - z(0)| in the energy norm: sqrt(E / E_st), "
                         "E_st = W0^2 / (2 k) the static mesh strain energy",
    "floquet_max": "largest modulus of the Floquet multipliers (rigid-body pair excluded)",
    "stable": "floquet_max < 1 (NA where no orbit was found)",
    "orbit_cycles": "period of the orbit found, in mesh cycles (0: none, time-marched)",
    "branch": "continuation direction of the row: up, down (or middle: unstable orbit)",
    "coexisting": "the up and down branches give different steady states at this speed",
    "response": "shooting rows: period-k (a converged orbit of k table periods) or failed "
                "(no orbit found: the row is time-marched)",
    "jump": "the last point before the amplitude jumps: the next speed lands on another "
            "solution of a different amplitude",
    "branch_end": "continuation: the last orbit of a branch of periodic orbits, and how the "
                  "branch ends: fold (multiplier +1), period-doubling (-1), neimark-sacker "
                  "(complex pair), or ended (none of these located)",
    "branch_end_rpm": "the speed of the branch end, located on the multiplier crossing",
}

#: History column -> unit (``Response.history``), in the kernel's history column order.
HISTORY_UNITS = {
    "time": "s", "position": "mesh cycles", "mesh_force": "N", "tooth_force": "N",
    "root_stress_pinion": "Pa", "root_stress_gear": "Pa", "dte": "m",
    "y_pinion": "m", "y_gear": "m", "bearing_force_pinion": "N", "bearing_force_gear": "N",
    "shaft_torque_pinion": "N*m", "shaft_torque_gear": "N*m", "regime": "-",
    "mesh_stiffness": "N/m", "static_te": "m",
}
#: History column -> its column in the kernel's history array (kernel.layout.H_TIME ...)
HISTORY_INDEX = {name: i for i, name in enumerate(HISTORY_UNITS)}
N_HIST = len(HISTORY_UNITS)

# ------------------------------------------------------------------ grid columns
#: the columns that say which point a row is (not results); plots and summaries group by them
GRID_COLUMNS = ("system", "model", "method", "rpm", "mesh_frequency", "branch")


def varied_columns(df) -> list[str]:
    """The varied-parameter columns of a sweep result (a DataFrame; between ``method`` and
    ``rpm``)."""
    cols = list(df.columns)
    if "method" in cols and "rpm" in cols:
        return [c for c in cols[cols.index("method") + 1: cols.index("rpm")] if c not in GRID_COLUMNS]
    return []
