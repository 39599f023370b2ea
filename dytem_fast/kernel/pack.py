"""The kernel boundary: systems and settings flattened to float64 arrays, and the
kernel's raw reductions turned into named metrics with units.

This is the only place that knows the kernel's array layouts (besides the kernel).
Both :func:`dytem_fast.simulate` and :func:`dytem_fast.sweep` go through it, so a sweep
row and a ``simulate`` call give the same metrics by construction.
"""

from __future__ import annotations

import functools
import math
from typing import NamedTuple

import numpy as np

from ..errors import ValidationError
from ..mesh.table import MeshTable
from ..system import GearSystem
from ..options import QS_BEARING_RATIO, SETTLED_TOLERANCE, Settings
from ..schema import METHODS, MODELS
from . import layout as L  # the kernel's codes and offsets by name (imports no numba)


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
    """The kernel's parameter vector (layout ``layout.P_*``), SI units."""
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


def run_controls(settings: Settings) -> L.RunControls:
    """The run settings as the block driver takes them (kernel/blocks.py): the step cap
    in mesh cycles (each point divides it by its own mesh frequency)."""
    s = settings
    return L.RunControls(s.settle_cycles, s.record_cycles, s.points_per_cycle,
                         int(s.solver == "fixed"), s.substeps, s.rtol, s.atol, s.max_step,
                         s.step_budget, int(s.locate_switches), int(s.breakpoints))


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


def order_slot(col: str, order: float) -> int:
    """The reduction slot of an order-amplitude column's real sum (its imaginary sum is
    the next slot): per half order h/2 four slots, DTE re, im, then mesh force re, im."""
    h = int(round(2 * order))
    return L.R_ORD0 + 4 * (h - 1) + (0 if col.startswith("dte") else 2)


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
        o = order_slot(col, order)
        with np.errstate(invalid="ignore", divide="ignore"):
            amp = 2.0 / n * np.hypot(red[:, o], red[:, o + 1])
        keep = (keep_half if h % 2 else keep_whole) & (order < settings.points_per_cycle / 2)
        out[col] = np.where(keep, amp, np.nan)
    return out
