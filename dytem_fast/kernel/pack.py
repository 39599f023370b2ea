"""The kernel boundary: systems and settings flattened to float64 arrays, and the
kernel's raw reductions turned into named metrics with units.

This is the only place that knows the kernel's array layouts (besides the kernel).
Both :func:`dytem_fast.simulate` and :func:`dytem_fast.sweep` go through it, so a sweep
row and a ``simulate`` call give the same metrics by construction.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ..errors import ValidationError
from ..mesh.table import MeshTable
from ..system import GearSystem
from . import dopri5 as K

METHODS = {"ste": K.METHOD_STE, "approximate": K.METHOD_APPROX}
MODELS = {"dytem": K.MODEL_DYTEM, "dyte": K.MODEL_DYTE, "dytem-qs": K.MODEL_QSB}
#: model "dytem-qs" (quasi-static bearings, dopri5.mesh_force) is accepted where both bearing
#: natural frequencies sqrt(k/m) are at least this multiple of the mesh frequency (rad/s):
#: their dynamic amplification of a mesh harmonic n is 1 / (1 - (n w_m / w_b)^2), and
#: the bearing deflection enters the mesh force only as q k_m / (1 + q k_m)
QS_BEARING_RATIO = 20.0
STARTS = ("steady", "transient", "shooting")  # shooting: dytem_fast/shooting.py
SOLVERS = ("adaptive", "fixed")

STATUS_NAMES = {K.OK: "ok", K.MAX_STEPS: "max_steps", K.STEP_UNDERFLOW: "step_underflow",
                K.NON_FINITE: "non_finite", K.INTERRUPTED: "interrupted"}
STATUS_MESSAGES = {
    K.OK: "",
    K.MAX_STEPS: "maximum number of steps reached before the end of the run; raise max_steps "
                 "or loosen rtol/atol",
    K.STEP_UNDERFLOW: "step size fell below 1e-12 mesh periods; the response is too violent "
                      "for the tolerances (check the inputs, or loosen rtol/atol)",
    K.NON_FINITE: "the state became non-finite (inf or NaN); the system is unstable at this "
                  "point or the fixed step is too large (use more substeps or the adaptive solver)",
    K.INTERRUPTED: "stopped by Ctrl-C before the end of the run (never written as a result)",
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

SETTLED_TOLERANCE = 0.01  # of W0
#: largest ``orders`` setting (mesh orders recorded per point; 2 columns per half order)
MAX_ORDERS = 20
#: largest ``poincare`` and ``max_period`` settings (issue 12)
MAX_POINCARE = 100_000
MAX_PERIOD = 64


#: cost limits of one operating point (issue 15): far above any study (the paper runs
#: 100 + 20 cycles at 50 points), low enough that a slip (1e9) is an error, not a job
#: that fills the memory (the kernel holds 6 x points_per_cycle floats per thread, a
#: history 16 floats per output point) or runs for weeks
SETTINGS_MAX = {"settle_cycles": 100_000, "record_cycles": 10_000, "points_per_cycle": 10_000,
                "substeps": 10_000}
MAX_RECORD_POINTS = 2_000_000
MAX_STEPS_LIMIT = 10**12


@dataclass(frozen=True)
class Settings:
    """Run settings of one operating point (validated)."""

    method: str = "ste"
    model: str = "dytem"
    start: str = "steady"
    settle_cycles: int = 100
    record_cycles: int = 20
    points_per_cycle: int = 50
    solver: str = "adaptive"
    rtol: float = 1e-6
    atol: float = 1e-12
    substeps: int = 8
    max_step: float = 0.25
    max_steps: int | None = None
    locate_switches: bool = True
    breakpoints: bool = True
    orders: int = 5
    #: Poincare samples kept per point (issue 12; 0: none, the kernel does no extra work)
    poincare: int = 0
    #: the longest period (in excitation periods) the response classifier names period-k
    max_period: int = 8

    def __post_init__(self):
        for key, allowed in (("method", METHODS), ("model", MODELS), ("start", STARTS),
                             ("solver", SOLVERS)):
            if getattr(self, key) not in allowed:
                raise ValidationError(key, getattr(self, key), f"must be one of {', '.join(allowed)}")
        for key, lo in (("settle_cycles", 0), ("record_cycles", 1), ("points_per_cycle", 2),
                        ("substeps", 1), ("orders", 0)):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < lo:
                raise ValidationError(key, val, f"must be a whole number >= {lo}")
            if key in SETTINGS_MAX and val > SETTINGS_MAX[key]:  # orders: MAX_ORDERS below
                raise ValidationError(key, val, f"must be <= {SETTINGS_MAX[key]:.0e} (a cost limit: "
                                      "split the run, or use start = \"shooting\" for steady states)")
        if self.record_cycles * self.points_per_cycle > MAX_RECORD_POINTS:
            raise ValidationError("record_cycles", self.record_cycles, f"x points_per_cycle "
                                  f"({self.points_per_cycle}) must be <= {MAX_RECORD_POINTS:.0e} "
                                  "output points (the history's memory)")
        for key in ("rtol", "atol", "max_step"):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0:
                raise ValidationError(key, val, "must be a finite number > 0")
        if self.orders > MAX_ORDERS:
            raise ValidationError("orders", self.orders, f"must be <= {MAX_ORDERS} (mesh orders "
                                  "recorded per point)")
        self._check_poincare()
        if self.rtol < 1e-13:
            raise ValidationError("rtol", self.rtol, "must be >= 1e-13 (double precision)")
        if self.max_steps is not None and (isinstance(self.max_steps, bool) or not isinstance(
                self.max_steps, (int, np.integer)) or not 1 <= self.max_steps <= MAX_STEPS_LIMIT):
            raise ValidationError("max_steps", self.max_steps, f"must be a whole number from 1 to {MAX_STEPS_LIMIT:.0e}")
        for key in ("locate_switches", "breakpoints"):
            if not isinstance(getattr(self, key), (bool, np.bool_)):
                raise ValidationError(key, getattr(self, key), "must be true or false")
        if self.model == "dytem-qs" and self.start == "shooting":
            raise ValidationError("model", self.model, "quasi-static bearings are not available "
                                  "with start = 'shooting' (use dytem)")

    def _check_poincare(self) -> None:
        for key, lo, hi in (("poincare", 0, MAX_POINCARE), ("max_period", 1, MAX_PERIOD)):
            val = getattr(self, key)
            if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or not lo <= val <= hi:
                raise ValidationError(key, val, f"must be a whole number from {lo} to {hi}")
        if 0 < self.poincare < 4:
            raise ValidationError("poincare", self.poincare, "must be 0 (off) or >= 4 (period-k is "
                                  "named from its repetition over four periods: k <= poincare / 4)")
        if self.poincare > self.record_cycles:
            raise ValidationError("poincare", self.poincare, f"must be <= record_cycles "
                                  f"({self.record_cycles}): one sample per mesh cycle (per table "
                                  "period) of the recording window")

    @property
    def total_cycles(self) -> int:
        return self.settle_cycles + self.record_cycles

    @property
    def reduction_size(self) -> int:
        """Length of the kernel's reduction array: the fixed reductions plus the four
        order sums of each half order 0.5, 1, ..., ``orders`` (dopri5.accumulate_orders)."""
        return K.N_RED + 4 * 2 * self.orders + self.poincare_block

    @property
    def poincare_block(self) -> int:
        """Length of the kernel's Poincare block (dopri5.sample_poincare): 0 when off, else
        room for ``poincare`` samples rounded up to a multiple of dopri5.PC_UNIT."""
        if self.poincare == 0:
            return 0
        need = K.PC_HEAD + K.PC_VALUES * self.poincare
        return K.PC_UNIT * -(-need // K.PC_UNIT)

    @property
    def step_budget(self) -> int:
        """max_steps, or 20000 attempted steps per mesh cycle."""
        if self.max_steps is not None:
            return int(self.max_steps)
        return 20000 * self.total_cycles


# the kernel's codes and offsets by name (layout.py imports no numba); this part of the
# module reads them from there, not through dopri5
from . import layout as L  # noqa: E402


def check_rpm(rpm) -> float:
    if isinstance(rpm, bool) or not isinstance(rpm, (int, float, np.integer, np.floating)):
        raise ValidationError("rpm", rpm, "must be a number (pinion speed, rev/min)")
    rpm = float(rpm)
    if not math.isfinite(rpm) or rpm <= 0:
        raise ValidationError("rpm", rpm, "must be a finite number > 0 (rev/min)")
    return rpm


def check_quasi_static(system: GearSystem, rpm_max: float, settings: Settings) -> None:
    """Model "dytem-qs" only where the bearings are far stiffer than the excitation:
    sqrt(k/m) of both bearings >= QS_BEARING_RATIO x the mesh frequency at ``rpm_max``."""
    if settings.model != "dytem-qs":
        return
    s = system
    w_mesh = 2.0 * math.pi * s.mesh_frequency(rpm_max)
    w_b = min(math.sqrt(s.bearing_stiffness_pinion / s.mass_pinion),
              math.sqrt(s.bearing_stiffness_gear / s.mass_gear))
    if w_b < QS_BEARING_RATIO * w_mesh:
        raise ValidationError("model", settings.model,
                              f"quasi-static bearings need bearing natural frequencies >= "
                              f"{QS_BEARING_RATIO:g} x the mesh frequency; here {w_b:.4g} rad/s "
                              f"against {w_mesh:.4g} rad/s at {rpm_max:g} rpm (use dytem)")


def params_vector(system: GearSystem, rpm: float, settings: Settings) -> np.ndarray:
    """The kernel's parameter vector (layout ``dopri5.P_*``), SI units."""
    s = system
    p = np.zeros(L.N_PARAMS)
    p[L.P_ID], p[L.P_I1], p[L.P_I2], p[L.P_IL] = (s.inertia_drive, s.inertia_pinion,
                                                  s.inertia_gear, s.inertia_load)
    p[L.P_M1], p[L.P_M2] = s.mass_pinion, s.mass_gear
    p[L.P_R1], p[L.P_R2] = s.base_radius_pinion, s.base_radius_gear
    p[L.P_KT1], p[L.P_KT2] = s.shaft_stiffness_pinion, s.shaft_stiffness_gear
    p[L.P_CT1], p[L.P_CT2] = s.shaft_damping_values
    p[L.P_K1], p[L.P_K2] = s.bearing_stiffness_pinion, s.bearing_stiffness_gear
    p[L.P_C1], p[L.P_C2] = s.bearing_damping_pinion, s.bearing_damping_gear
    p[L.P_TD], p[L.P_TL] = s.drive_torque, s.load_torque_value
    p[L.P_W0] = s.static_load
    p[L.P_B] = s.backlash
    me = s.mesh_mass
    p[L.P_CM_COEF] = 2.0 * s.mesh_damping_ratio * math.sqrt(me)
    p[L.P_CM_CONST] = -1.0 if s.mesh_damping is None else s.mesh_damping
    kbar = s.mesh.mean_compliance_stiffness
    p[L.P_KBAR] = kbar
    p[L.P_CBAR] = s.mesh_damping if s.mesh_damping is not None else 2.0 * s.mesh_damping_ratio * math.sqrt(me * kbar)
    p[L.P_FMESH] = s.mesh_frequency(rpm)
    p[L.P_METHOD] = METHODS[settings.method]
    p[L.P_MODEL] = MODELS[settings.model]
    for j, i in ((L.P_JD, L.P_ID), (L.P_J1, L.P_I1), (L.P_J2, L.P_I2), (L.P_JL, L.P_IL),
                 (L.P_N1, L.P_M1), (L.P_N2, L.P_M2)):
        p[j] = 1.0 / p[i]
    if settings.model == "dytem-qs":
        p[L.P_QB] = 1.0 / s.bearing_stiffness_pinion + 1.0 / s.bearing_stiffness_gear
    return p


def initial_state(system: GearSystem, settings: Settings) -> np.ndarray:
    """y(0): ``steady`` is the static deflection under the nominal torques with
    delta = x_s(0) and theta_gear = 0 (MODEL.md section 5); ``transient`` is all zeros."""
    y = np.zeros(12)
    if settings.start == "transient":
        return y
    s = system
    xs0 = float(s.mesh.evaluate(0.0)[1])
    w0 = s.static_load
    if settings.model == "dyte":
        y[2] = xs0 / s.base_radius_pinion
        return y
    y1 = w0 / s.bearing_stiffness_pinion
    y2 = -w0 / s.bearing_stiffness_gear
    th2 = 0.0
    th1 = (xs0 + y1 - y2 + s.base_radius_gear * th2) / s.base_radius_pinion
    y[0] = th1 + s.drive_torque / s.shaft_stiffness_pinion
    y[2] = th1
    y[4] = th2
    y[6] = th2 - s.load_torque_value / s.shaft_stiffness_gear
    if settings.model != "dytem-qs":  # quasi-static: the deflections are not states
        y[8] = y1
        y[10] = y2
    return y


class PointTables(NamedTuple):
    """A mesh table as the kernel's driver takes it (:func:`table_arrays`): a tuple, so
    ``run_point(p, *tables, y0, ...)`` passes it as it always did."""

    km: np.ndarray  #: mesh stiffness samples over one table period (N/m)
    xs: np.ndarray  #: loaded static transmission error samples (m)
    period: float  #: table period (mesh cycles)
    interp: int  #: 0 linear, 1 previous-sample
    bps: np.ndarray  #: positions of the table's jumps within a period (mesh cycles)
    share: np.ndarray  #: load share of one tooth pair over its engagement [0, eps)
    s1: np.ndarray  #: pinion root stress per unit load over the engagement (Pa/N)
    s2: np.ndarray  #: gear root stress per unit load over the engagement (Pa/N)
    eps: float  #: contact ratio (length of the engagement, mesh cycles)

    def mesh(self, phi_lo: float = -math.inf, phi_hi: float = math.inf) -> tuple:
        """The ``mesh`` tuple of the stepper's parts (kernel/rhs.py): the table read in
        the breakpoint segment [phi_lo, phi_hi] (default: unclamped)."""
        return (self.km, self.xs, self.period, self.interp, float(phi_lo), float(phi_hi))

    def engagement(self, ext: np.ndarray) -> tuple:
        """The ``eng`` tuple of kernel/output.py with the extremes array ``ext``."""
        return (self.share, self.s1, self.s2, self.eps, ext)


def table_arrays(mesh: MeshTable) -> PointTables:
    """(km, xs, period, interp code, breakpoints, share, sigma1, sigma2, eps) for the kernel."""
    return PointTables(mesh.mesh_stiffness, mesh.static_te, float(mesh.period),
                       0 if mesh.interpolation == "linear" else 1,
                       np.asarray(mesh.breakpoints, float), mesh.load_share, mesh.stress_pinion,
                       mesh.stress_gear, float(mesh.contact_ratio))


@functools.lru_cache(maxsize=64)  # tables are immutable and hash by identity
def static_maxima(mesh: MeshTable, points_per_cycle: int) -> tuple[float, float, float]:
    """Max static tooth-pair force per unit W0 and max static root stress per unit W0
    (pinion, gear), over the pairs in contact at the same output positions the kernel
    samples, so that a system at rest has dynamic factors of exactly 1."""
    frac = np.arange(points_per_cycle) / points_per_cycle
    pair = s1 = s2 = 0.0
    for q in range(int(math.ceil(mesh.contact_ratio)) + 1):
        share, sig1, sig2 = mesh.engagement(frac + q)
        pair = max(pair, float(np.max(share)))
        s1 = max(s1, float(np.max(share * sig1)))
        s2 = max(s2, float(np.max(share * sig2)))
    return pair, s1, s2


def metrics_from_reductions(red: np.ndarray, status: np.ndarray, w0: np.ndarray,
                            static: np.ndarray) -> dict[str, np.ndarray]:
    """Vectorised over rows: ``red`` (n, N_RED), ``status`` (n,), ``w0`` (n,) in N,
    ``static`` (n, 3) from :func:`static_maxima`. Failed points get NaN metrics."""
    red = np.atleast_2d(red)
    n = red[:, L.R_N]
    ok = np.asarray(status) == L.OK
    with np.errstate(invalid="ignore", divide="ignore"):
        mean_x = red[:, L.R_SUM_X] / n
        var = np.maximum(red[:, L.R_SUM_X2] / n - mean_x ** 2, 0.0)
        change = np.maximum(np.abs(red[:, L.R_MAX_W] - red[:, L.R_PRE_MAX_W]),
                            np.abs(red[:, L.R_MIN_W] - red[:, L.R_PRE_MIN_W])) / w0
        out = {
            "df_pinion": red[:, L.R_MAX_S1] / (w0 * static[:, 1]),
            "df_gear": red[:, L.R_MAX_S2] / (w0 * static[:, 2]),
            "df_force": red[:, L.R_MAX_PAIR] / (w0 * static[:, 0]),
            "max_mesh_force": red[:, L.R_MAX_W].copy(),
            "min_mesh_force": red[:, L.R_MIN_W].copy(),
            "mean_mesh_force": red[:, L.R_SUM_W] / n,
            "dte_pp": red[:, L.R_MAX_X] - red[:, L.R_MIN_X],
            "dte_rms": np.sqrt(var),
            "max_bearing_force_pinion": red[:, L.R_MAX_FB1].copy(),
            "max_bearing_force_gear": red[:, L.R_MAX_FB2].copy(),
            "max_shaft_torque_pinion": red[:, L.R_MAX_T1].copy(),
            "max_shaft_torque_gear": red[:, L.R_MAX_T2].copy(),
            "separation_fraction": red[:, L.R_N_SEP] / n,
            "backside_fraction": red[:, L.R_N_BACK] / n,
            "regime_switches": red[:, L.R_SWITCHES].astype(np.int64),
        }
    settled = (red[:, L.R_PRE_N] > 0) & (change <= SETTLED_TOLERANCE) & ok
    for key in out:
        if out[key].dtype.kind == "f":
            out[key][~ok] = np.nan
    out["settled"] = settled
    out["settle_change"] = np.where(red[:, L.R_PRE_N] > 0, change, np.nan)
    out["steps"] = red[:, L.R_STEPS].astype(np.int64)
    out["rejected_steps"] = red[:, L.R_REJECTED].astype(np.int64)
    out["rhs_evals"] = red[:, L.R_NFEV].astype(np.int64)
    out["max_error_estimate"] = red[:, L.R_MAX_ERR].copy()
    out["located_switches"] = red[:, L.R_EVENTS].astype(np.int64)
    return out


def dyte_nan(metrics: dict, model: np.ndarray) -> None:
    """Shaft torques do not exist in the DYTE model: NaN there (in place)."""
    is_dyte = np.asarray(model) == "dyte"
    for key in ("max_shaft_torque_pinion", "max_shaft_torque_gear"):
        metrics[key] = np.where(is_dyte, np.nan, metrics[key])


# ------------------------------------------------------------- order amplitudes (issue 11)
def order_label(h: int) -> str:
    """Column suffix of half order h/2: 1 -> ``0_5``, 2 -> ``1``, 3 -> ``1_5``."""
    return str(h // 2) if h % 2 == 0 else f"{h // 2}_5"


def order_columns(orders: int) -> list[tuple[str, str, float]]:
    """(column, unit, order) of the order-amplitude columns for ``orders``: for every half
    order 0.5, 1, ..., orders the DTE amplitude ``dte_order_<k>`` (m) and the mesh-force
    amplitude ``force_order_<k>`` (N); half orders as ``0_5``, ``1_5``, ..."""
    cols = []
    for sig, unit in (("dte", "m"), ("force", "N")):
        cols += [(f"{sig}_order_{order_label(h)}", unit, h / 2) for h in range(1, 2 * orders + 1)]
    return cols


def order_units(orders: int) -> dict[str, str]:
    return {name: unit for name, unit, _ in order_columns(orders)}


def whole_periods(window_cycles: int, period: np.ndarray, half: bool) -> np.ndarray:
    """Whether a window of ``window_cycles`` mesh cycles holds a whole number of periods of
    a response whose excitation repeats every ``period`` mesh cycles (per row): the
    window must be a multiple of the period, and for the half orders (a response that
    repeats every two excitation periods, the subharmonic) of twice a period that is
    an odd number of cycles. Otherwise a DFT bin leaks and the column is NaN."""
    period = np.asarray(period, dtype=float)
    whole = np.abs(period - np.round(period)) < 1e-9
    p = np.where(whole, np.round(period), 1.0).astype(np.int64)
    if half:
        p = np.where(p % 2 == 1, 2 * p, p)
    return whole & (window_cycles % p == 0)


def order_amplitudes(red: np.ndarray, settings: "Settings", period: np.ndarray,
                     status: np.ndarray) -> dict[str, np.ndarray]:
    """The order-amplitude columns from the kernel's order sums (rows of ``red``, of
    length Settings.reduction_size): amplitude of half order h/2 =
    2/N |sum x_r exp(-i pi h r / ppc)| over the N output points of the window (the
    one-sided DFT amplitude; exact for a signal periodic in the window, e.g.
    A cos(2 pi k f_mesh t + p) gives A at order k). NaN for failed points and where
    the window is not a whole number of periods (:func:`whole_periods`) or the order is
    at or above the Nyquist order ``points_per_cycle / 2`` of the output points."""
    red = np.atleast_2d(red)
    orders = settings.orders
    out = {}
    if orders == 0 or red.shape[1] < settings.reduction_size:
        return out  # no order sums (a kernel run of N_RED reductions)
    n = red[:, L.R_N]
    ok = (np.asarray(status) == L.OK) & (n > 0)
    # the window of each row, in mesh cycles, from its output points: record_cycles for a
    # time march; for a shooting row the orbit's period or the recorded cycles
    window_cycles = np.where(ok, np.round(np.where(ok, n, 0.0) / settings.points_per_cycle),
                             0.0).astype(np.int64)
    keep_whole = ok & whole_periods(window_cycles, period, half=False)
    keep_half = ok & whole_periods(window_cycles, period, half=True)
    for col, _, order in order_columns(orders):
        h = int(round(2 * order))
        o = L.R_ORD0 + 4 * (h - 1) + (0 if col.startswith("dte") else 2)
        with np.errstate(invalid="ignore", divide="ignore"):
            amp = 2.0 / n * np.hypot(red[:, o], red[:, o + 1])
        keep = (keep_half if h % 2 else keep_whole) & (order < settings.points_per_cycle / 2)
        out[col] = np.where(keep, amp, np.nan)
    return out
