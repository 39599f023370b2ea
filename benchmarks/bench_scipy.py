"""Issue 5, part 1: the kernel against scipy.integrate.solve_ivp on identical work.

A user without dytem_fast writes the 12-state equations of /work/shared/MODEL.md
(sections 2-5) for ``solve_ivp``, once as a plain Python right-hand side and once as a
Numba-jitted one. This module is that user's code: it is written from MODEL.md, shares
no code with the kernel, and reads only the *data* of the mesh table (its k_m and x_s
samples, period, interpolation and engagement curves) and the system's physical fields.

Fairness (same work, same accuracy target):

* same equations, same mesh table, same steady initial state (MODEL.md section 5),
  same rtol/atol on all 12 states (scipy's RMS norm is the kernel's), same maximum step
  (0.25 mesh cycle), same output grid (``ppc`` = 50 points per mesh cycle, via
  ``t_eval``, which scipy fills from its dense output, as the kernel does);
* the same benefit of the table's breakpoints: scipy integrates segment by segment
  between the rectangular wave's jumps (a fresh first stage at every jump, like the
  kernel), evaluating the table on the segment's own side of each jump, and carries its
  last step-size proposal into the next segment (``first_step``) so it does not pay a new
  initial-step search at each jump;
* the contact switch is evaluated at every RHS call (the natural user code); the kernel is
  timed both with its default switch location and with ``locate_switches=False`` (the
  same treatment as scipy);
* the kernel is timed end to end through :func:`dytem_fast.simulate` (Python set-up,
  history kept as the kernel's array), and again with the history's pandas table built
  (``Response.history``); simulate()'s fixed cost (the call less its kernel call) is
  tabled apart, for repeated calls and for the first call of a system; its JIT compile /
  cache load is excluded here and reported separately (and by ``bench_startup``), as is
  the compile time of the user's jitted RHS.

Accuracy: both against a tight reference (scipy DOP853 with the jitted RHS at
rtol 1e-10, atol 1e-15, same segmentation): error of the maximum mesh force (/ W0) and of
the force-based dynamic factor. Cross-check: the kernel at the reference tolerance against
the same reference, point by point over the recording window.
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from numba import njit
from scipy.integrate import DOP853, LSODA, RK45, solve_ivp

import _common as C
from dytem_fast import api, simulate
from dytem_fast.presets import ozguven1991

REF_RTOL, REF_ATOL = 1e-10, 1e-15
#: every timing of this benchmark, both sides: CPU seconds of the process (the kernel's
#: worker thread included, where simulate() uses one), so that the time a run waits for a
#: core on a shared machine counts for neither side; on a quiet machine it is the wall
#: time. Wall time (before issue 14's last pass) slowed the Python side more than the
#: kernel under load and inflated every ratio.
CLOCK = time.process_time


# ===================================================================== user-side model
def constants(system, rpm: float) -> dict:
    """The model's constants from the system's physical data (MODEL.md sections 2-4)."""
    s = system
    ie1 = s.inertia_drive * s.inertia_pinion / (s.inertia_drive + s.inertia_pinion)
    ie2 = s.inertia_load * s.inertia_gear / (s.inertia_load + s.inertia_gear)
    ct1 = s.shaft_damping_pinion
    ct2 = s.shaft_damping_gear
    if ct1 is None:
        ct1 = 2 * s.shaft_damping_ratio * math.sqrt(s.shaft_stiffness_pinion * ie1)
    if ct2 is None:
        ct2 = 2 * s.shaft_damping_ratio * math.sqrt(s.shaft_stiffness_gear * ie2)
    i1, i2, r1, r2 = s.inertia_pinion, s.inertia_gear, s.base_radius_pinion, s.base_radius_gear
    me = i1 * i2 / (i1 * r2 ** 2 + i2 * r1 ** 2)
    td = s.drive_torque
    tl = s.load_torque if s.load_torque is not None else td * r2 / r1
    return dict(ID=s.inertia_drive, I1=i1, I2=i2, IL=s.inertia_load, m1=s.mass_pinion,
                m2=s.mass_gear, R1=r1, R2=r2, kt1=s.shaft_stiffness_pinion,
                kt2=s.shaft_stiffness_gear, ct1=ct1, ct2=ct2, k1=s.bearing_stiffness_pinion,
                k2=s.bearing_stiffness_gear, c1=s.bearing_damping_pinion,
                c2=s.bearing_damping_gear, TD=td, TL=tl, W0=td / r1, b=s.backlash,
                cm_coef=2 * s.mesh_damping_ratio * math.sqrt(me),
                cm_const=-1.0 if s.mesh_damping is None else s.mesh_damping,
                fm=s.teeth_pinion * rpm / 60.0)


PARAM_ORDER = ("ID", "I1", "I2", "IL", "m1", "m2", "R1", "R2", "kt1", "kt2", "ct1", "ct2",
               "k1", "k2", "c1", "c2", "TD", "TL", "W0", "b", "cm_coef", "cm_const", "fm")


def make_rhs_python(c: dict, mesh):
    """Plain Python f(t, y, lo, hi): MODEL.md eq. 1-6 with the switch of section 3.

    ``lo``/``hi`` (mesh cycles) keep the table look-up on the current segment's side of
    a jump (the user's version of "stop at breakpoints")."""
    ID, I1, I2, IL, m1, m2, R1, R2 = (c[k] for k in PARAM_ORDER[:8])
    kt1, kt2, ct1, ct2, k1, k2, c1, c2, TD, TL, W0, b, cmk, cm0, fm = (c[k] for k in PARAM_ORDER[8:])
    km = mesh.mesh_stiffness.tolist()
    xs = mesh.static_te.tolist()
    n = len(km)
    period = float(mesh.period)
    linear = mesh.interpolation == "linear"
    floor, sqrt = math.floor, math.sqrt

    def rhs(t, y, lo, hi):
        thD, wD, th1, w1, th2, w2, thL, wL, y1, v1, y2, v2 = y.tolist()
        phi = fm * t
        if phi < lo:
            phi = lo
        elif phi > hi:
            phi = hi
        u = phi / period
        u = (u - floor(u)) * n
        i = int(u)
        if i >= n:
            i -= n
        if linear:
            j = i + 1 if i + 1 < n else 0
            f = u - i
            k = km[i] + f * (km[j] - km[i])
            x = xs[i] + f * (xs[j] - xs[i])
        else:
            k = km[i]
            x = xs[i]
        cm = cm0 if cm0 >= 0 else cmk * sqrt(k)
        delta = R1 * th1 - R2 * th2 + y2 - y1
        ddelta = R1 * w1 - R2 * w2 + v2 - v1
        w_drive = W0 + k * (delta - x) + cm * ddelta
        if w_drive >= 0:
            W = w_drive
        else:
            w_back = w_drive + k * b
            W = w_back if w_back < 0 else 0.0
        tq1 = kt1 * (thD - th1) + ct1 * (wD - w1)
        tq2 = kt2 * (th2 - thL) + ct2 * (w2 - wL)
        return [wD, (TD - tq1) / ID, w1, (tq1 - W * R1) / I1, w2, (W * R2 - tq2) / I2,
                wL, (tq2 - TL) / IL, v1, (W - c1 * v1 - k1 * y1) / m1,
                v2, (-W - c2 * v2 - k2 * y2) / m2]

    return rhs


@njit(cache=True)
def _rhs_numba(t, y, p, km, xs, period, linear, lo, hi):
    ID, I1, I2, IL, m1, m2, R1, R2 = p[0], p[1], p[2], p[3], p[4], p[5], p[6], p[7]
    kt1, kt2, ct1, ct2, k1, k2, c1, c2 = p[8], p[9], p[10], p[11], p[12], p[13], p[14], p[15]
    TD, TL, W0, b, cmk, cm0, fm = p[16], p[17], p[18], p[19], p[20], p[21], p[22]
    n = km.size
    phi = min(max(fm * t, lo), hi)
    u = phi / period
    u = (u - math.floor(u)) * n
    i = int(u)
    if i >= n:
        i -= n
    if linear:
        j = i + 1 if i + 1 < n else 0
        f = u - i
        k = km[i] + f * (km[j] - km[i])
        x = xs[i] + f * (xs[j] - xs[i])
    else:
        k = km[i]
        x = xs[i]
    cm = cm0 if cm0 >= 0 else cmk * math.sqrt(k)
    delta = R1 * y[2] - R2 * y[4] + y[10] - y[8]
    ddelta = R1 * y[3] - R2 * y[5] + y[11] - y[9]
    w_drive = W0 + k * (delta - x) + cm * ddelta
    if w_drive >= 0:
        W = w_drive
    else:
        w_back = w_drive + k * b
        W = w_back if w_back < 0 else 0.0
    tq1 = kt1 * (y[0] - y[2]) + ct1 * (y[1] - y[3])
    tq2 = kt2 * (y[4] - y[6]) + ct2 * (y[5] - y[7])
    dy = np.empty(12)
    dy[0] = y[1]
    dy[1] = (TD - tq1) / ID
    dy[2] = y[3]
    dy[3] = (tq1 - W * R1) / I1
    dy[4] = y[5]
    dy[5] = (W * R2 - tq2) / I2
    dy[6] = y[7]
    dy[7] = (tq2 - TL) / IL
    dy[8] = y[9]
    dy[9] = (W - c1 * y[9] - k1 * y[8]) / m1
    dy[10] = y[11]
    dy[11] = (-W - c2 * y[11] - k2 * y[10]) / m2
    return dy


def make_rhs_numba(c: dict, mesh):
    p = np.array([c[k] for k in PARAM_ORDER])
    km = np.ascontiguousarray(mesh.mesh_stiffness, dtype=float)
    xs = np.ascontiguousarray(mesh.static_te, dtype=float)
    period = float(mesh.period)
    linear = mesh.interpolation == "linear"

    def rhs(t, y, lo, hi):
        return _rhs_numba(t, y, p, km, xs, period, linear, lo, hi)

    return rhs


def steady_state(c: dict, mesh) -> np.ndarray:
    """MODEL.md section 5 (steady): static deflections, zero velocities, th2 = 0,
    delta = x_s(phi = 0)."""
    xs0 = float(mesh.static_te[0]) if mesh.interpolation == "previous" else float(mesh.static_te[0])
    y = np.zeros(12)
    y1 = c["W0"] / c["k1"]
    y2 = -c["W0"] / c["k2"]
    th2 = 0.0
    th1 = (xs0 + y1 - y2 + c["R2"] * th2) / c["R1"]
    y[0] = th1 + c["TD"] / c["kt1"]
    y[2], y[4] = th1, th2
    y[6] = th2 - c["TL"] / c["kt2"]
    y[8], y[10] = y1, y2
    return y


def jumps(mesh) -> np.ndarray:
    """Positions (mesh cycles, within one period) where a step table changes value."""
    if mesh.interpolation != "previous":
        return np.zeros(0)
    k, x = np.asarray(mesh.mesh_stiffness), np.asarray(mesh.static_te)
    idx = np.nonzero((k != np.roll(k, 1)) | (x != np.roll(x, 1)))[0]
    return idx * mesh.period / k.size


_STATS = {"steps": 0, "dense": 0, "h": None}


def counting(base):
    """``base`` solver that counts accepted steps and dense-output builds, and remembers
    its step-size proposal (to carry it across segments)."""

    class Counting(base):
        def _step_impl(self):
            ok, msg = super()._step_impl()
            _STATS["steps"] += 1
            _STATS["h"] = getattr(self, "h_abs", None)
            return ok, msg

        def _dense_output_impl(self):
            _STATS["dense"] += 1
            return super()._dense_output_impl()

    Counting.__name__ = f"Counting{base.__name__}"
    return Counting


SOLVERS = {"RK45": counting(RK45), "DOP853": counting(DOP853), "LSODA": counting(LSODA)}
STAGES = {"RK45": 6, "DOP853": 12}  # RHS evaluations per attempted step
DENSE_EXTRA = {"RK45": 0, "DOP853": 3}  # extra evaluations per dense-output build


def integrate(system, rpm: float, *, rhs_kind: str, method: str, settle: int, record: int,
              ppc: int = 50, rtol: float = 1e-6, atol: float = 1e-12, max_step_cycles=0.25):
    """The user's run: steady start, segment-by-segment solve_ivp between the table's
    jumps, outputs at ``ppc`` points per mesh cycle. Returns timings, counters and the
    outputs of the recording window."""
    mesh = system.mesh
    c = constants(system, rpm)
    rhs = make_rhs_python(c, mesh) if rhs_kind == "python" else make_rhs_numba(c, mesh)
    fm = c["fm"]
    n_out = (settle + record) * ppc
    phi_end = (n_out - 1) / ppc
    period = float(mesh.period)
    jp = jumps(mesh)
    bounds = [0.0]
    ncyc = int(math.ceil(phi_end / period)) + 1
    for cyc in range(ncyc):
        for q in jp:
            ph = cyc * period + q
            if 1e-12 < ph < phi_end - 1e-12:
                bounds.append(ph)
    bounds.append(phi_end)
    bounds = np.array(sorted(bounds))
    margin = 1e-6 * period / mesh.samples
    # output j (phi_j = j/ppc) belongs to segment s with bounds[s] <= phi_j < bounds[s+1]
    phi_out = np.arange(n_out) / ppc
    seg_of = np.searchsorted(bounds, phi_out + 1e-9 / ppc, side="right") - 1
    seg_of = np.minimum(seg_of, bounds.size - 2)
    y = steady_state(c, mesh)
    out = np.empty((n_out, 12))
    _STATS.update(steps=0, dense=0, h=None)
    nfev = 0
    init_evals = 0
    solver = SOLVERS[method]
    hmax = max_step_cycles / fm
    ok = True
    t0 = CLOCK()
    for s in range(bounds.size - 1):
        ta, tb = bounds[s] / fm, bounds[s + 1] / fm
        lo, hi = bounds[s] + margin, bounds[s + 1] - margin
        js = np.nonzero(seg_of == s)[0]
        te = np.clip(js / (ppc * fm), ta, tb)
        last = s == bounds.size - 2
        if not last:
            te = np.append(te, tb)
        first = _STATS["h"] if method != "LSODA" else None
        first = None if first is None else min(first, tb - ta)
        sol = solve_ivp(rhs, (ta, tb), y, method=solver, t_eval=te, rtol=rtol, atol=atol,
                        max_step=hmax, first_step=first, args=(lo, hi))
        if not sol.success:
            ok = False
            break
        nfev += sol.nfev
        init_evals += 1 if first is not None else 2
        out[js] = sol.y[:, :js.size].T
        y = sol.y[:, -1].copy()
    wall = CLOCK() - t0
    steps = _STATS["steps"]
    if method in STAGES:
        attempts = (nfev - init_evals - DENSE_EXTRA[method] * _STATS["dense"]) / STAGES[method]
        rejected = int(round(attempts - steps))
    else:
        rejected = None
    rec = slice(settle * ppc, n_out)
    w = mesh_force(c, mesh, phi_out[rec], seg_of[rec], bounds, margin, out[rec])
    return dict(ok=ok, wall=wall, steps=steps, rejected=rejected, nfev=nfev, w=w,
                max_w=float(np.max(w)) if ok else math.nan,
                df_force=dynamic_factor(c, mesh, phi_out[rec], w, ppc) if ok else math.nan)


def mesh_force(c, mesh, phi, seg, bounds, margin, Y) -> np.ndarray:
    """W at the output points (vectorised MODEL.md section 3)."""
    ph = np.clip(phi, bounds[seg] + margin, bounds[seg + 1] - margin)
    n = mesh.samples
    u = np.mod(ph, mesh.period) * (n / mesh.period)
    i = np.minimum(np.floor(u).astype(int), n - 1)
    if mesh.interpolation == "linear":
        j = (i + 1) % n
        f = u - i
        k = mesh.mesh_stiffness[i] + f * (mesh.mesh_stiffness[j] - mesh.mesh_stiffness[i])
        x = mesh.static_te[i] + f * (mesh.static_te[j] - mesh.static_te[i])
    else:
        k, x = mesh.mesh_stiffness[i], mesh.static_te[i]
    cm = c["cm_const"] if c["cm_const"] >= 0 else c["cm_coef"] * np.sqrt(k)
    delta = c["R1"] * Y[:, 2] - c["R2"] * Y[:, 4] + Y[:, 10] - Y[:, 8]
    ddelta = c["R1"] * Y[:, 3] - c["R2"] * Y[:, 5] + Y[:, 11] - Y[:, 9]
    wd = c["W0"] + k * (delta - x) + cm * ddelta
    wb = wd + k * c["b"]
    return np.where(wd >= 0, wd, np.where(wb < 0, wb, 0.0))


def dynamic_factor(c, mesh, phi, w, ppc) -> float:
    """Force-based dynamic factor (MODEL.md section 7): max tooth-pair force W s(xi) over
    the pairs in contact / the same maximum in the static case (W = W0)."""
    eps = mesh.contact_ratio
    grid = np.linspace(0.0, eps, mesh.load_share.size)
    frac = np.round(np.mod(phi, 1.0) * ppc) / ppc % 1.0

    def share(xi):
        return np.where((xi >= 0) & (xi < eps), np.interp(xi, grid, mesh.load_share), 0.0)

    pairs = range(int(math.ceil(eps)) + 1)
    dyn = max(float(np.max(w * share(frac + q))) for q in pairs)
    frac0 = np.arange(ppc) / ppc
    static = max(float(np.max(share(frac0 + q))) for q in pairs)
    return dyn / (c["W0"] * static)


# ===================================================================== the benchmark
def kernel_run(system, rpm, settle, record, rtol, atol, locate=True, repeat=3):
    """simulate() end to end with its history kept (best of ``repeat``), the same with
    the history's pandas table built (``Response.history`` is built on first access), and
    the kernel call inside it."""
    best_wall = best_table = best_kernel = math.inf
    for _ in range(max(1, repeat)):
        with C.KernelTimer(CLOCK) as kt:
            t0 = CLOCK()
            r = simulate(system, rpm, settle_cycles=settle, record_cycles=record, rtol=rtol,
                         atol=atol, locate_switches=locate, history=True)
            wall = CLOCK() - t0
            r.history
            table = CLOCK() - t0
        best_wall = min(best_wall, wall)
        best_table = min(best_table, table)
        best_kernel = min(best_kernel, kt.seconds)
    m = r.metrics
    return dict(wall=best_wall, wall_table=best_table, kernel=best_kernel, steps=m["steps"],
                rejected=m["rejected_steps"], nfev=m["rhs_evals"], max_w=m["max_mesh_force"],
                df_force=m["df_force"], ok=r.ok, w=r.history_column("mesh_force"),
                events=m["located_switches"])


def fixed_cost(system, rpm, settle, record, rtol, atol, repeat=5) -> dict:
    """simulate()'s fixed cost: the call less its kernel call (``KernelTimer``), CPU
    seconds, best of ``repeat``. ``again``: the same system and arguments as the call
    before, as in :func:`kernel_run` and in a loop over speeds (nothing simulate()
    remembers depends on the speed). ``first``: a new system object (``dataclasses.replace``,
    the same mesh table) and simulate()'s memo of validated settings emptied, so the call
    validates its arguments and packs the system again. ``table``: building
    ``Response.history`` afterwards."""
    best = dict(first=math.inf, again=math.inf, table=math.inf)
    for _ in range(max(1, repeat)):
        fresh = dataclasses.replace(system)
        api._SETTINGS.clear()
        for label in ("first", "again"):
            with C.KernelTimer(CLOCK) as kt:
                t0 = CLOCK()
                r = simulate(fresh, rpm, settle_cycles=settle, record_cycles=record, rtol=rtol,
                             atol=atol, history=True)
                t1 = CLOCK()
            best[label] = min(best[label], t1 - t0 - kt.seconds)
        t0 = CLOCK()
        r.history
        best["table"] = min(best["table"], CLOCK() - t0)
    return best


def fixed_cost_parts(name, rpm, settle, record, loops=2000) -> list[dict]:
    """simulate()'s fixed cost by part: each part of a call, called ``loops`` times in a
    loop (CPU per call, best of 3), with what it stands in for where simulate() remembers
    something (the validation, the packing) and the dict-of-columns history table that
    ``Response.history`` replaced. In a loop the parts run with warm caches; inside a
    call, after the kernel, they cost more (compare the fixed-cost table)."""
    from dytem_fast.kernel import driver
    from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
    from dytem_fast.options import Settings
    from dytem_fast.simulation import (Response, history_frame, history_frame_by_columns,
                                       point_inputs, point_metrics)

    system = ozguven1991(name)
    given = dict(zip(api._SIMULATE_SETTINGS, (None,) * len(api._SIMULATE_SETTINGS)))
    given.update({k: v for k, v in simulate.__kwdefaults__.items() if k in given},
                 settle_cycles=settle, record_cycles=record)
    kept = {}
    orig = driver.run_point

    def keep(*args):
        kept["status"] = orig(*args)
        kept["red"], kept["hist"] = args[-3], args[-2]
        return kept["status"]

    driver.run_point = keep
    try:
        r = simulate(system, rpm, settle_cycles=settle, record_cycles=record)
    finally:
        driver.run_point = orig
    st, red, status, hist = r.settings, kept["red"], kept["status"], r.history_array
    parts = [
        ("settings, remembered (api._point_settings)", lambda: api._point_settings(given)),
        ("... validated (Settings(**args)), what it stands in for", lambda: Settings(**api._run_settings(given))),
        ("kernel inputs, remembered (simulation.point_inputs)", lambda: point_inputs(system, st)),
        ("... packed (params_vector, initial_state, table_arrays)",
         lambda: (params_vector(system, rpm, st), initial_state(system, st), table_arrays(system.mesh))),
        ("metrics (simulation.point_metrics)", lambda: point_metrics(system, st, red, status)),
        ("Response", lambda: Response(system, rpm, st, r.metrics, hist)),
        ("history table from its blocks (Response.history)", lambda: history_frame(hist, hist.shape[0])),
        ("... by the dict-of-columns constructor", lambda: history_frame_by_columns(hist, hist.shape[0])),
    ]
    rows = []
    for label, fn in parts:
        best = math.inf
        for _ in range(3):
            t0 = CLOCK()
            for _ in range(loops):
                fn()
            best = min(best, (CLOCK() - t0) / loops)
        rows.append({"system": name, "rpm": rpm, "part": label, "us a call": best * 1e6})
    return rows


def main(quick: bool = False) -> C.Report:
    rep = C.Report("scipy", "Kernel vs scipy.integrate.solve_ivp (same equations, same work)", quick)
    if quick:
        cases = [("A", 8000), ("C", 8000)]
        settle, record, repeat = 2, 1, 2
        methods = ["RK45"]
    else:
        cases = [(s, r) for s in "AC" for r in (4000, 8000, 12000, 16000)]
        settle, record, repeat = 5, 3, 3
        methods = ["RK45", "DOP853", "LSODA"]
    rtol, atol = 1e-6, 1e-12
    rep.data.update(settle_cycles=settle, record_cycles=record, points_per_cycle=50, rtol=rtol,
                    atol=atol, reference=dict(method="DOP853", rhs="numba", rtol=REF_RTOL,
                                              atol=REF_ATOL))

    # --- compile times, reported, never hidden in a timing
    sysC = ozguven1991("C")
    t0 = time.perf_counter()
    simulate(sysC, 8000, settle_cycles=1, record_cycles=1)
    kernel_first = time.perf_counter() - t0
    t0 = time.perf_counter()
    integrate(sysC, 8000, rhs_kind="numba", method="RK45", settle=0, record=1)
    numba_first = time.perf_counter() - t0
    rep.data.update(kernel_first_call_s=kernel_first, user_numba_rhs_first_call_s=numba_first)

    rows, acc_rows, xcheck_rows, fixed_rows = [], [], [], []
    sp_py, sp_nb, sp_e2e, sp_table, acc_ok = [], [], [], [], []
    for name, rpm in cases:
        system = ozguven1991(name)
        w0 = system.static_load
        ref = integrate(system, rpm, rhs_kind="numba", method="DOP853", settle=settle,
                        record=record, rtol=REF_RTOL, atol=REF_ATOL)
        ker = kernel_run(system, rpm, settle, record, rtol, atol, repeat=repeat + 2)
        ker_nl = kernel_run(system, rpm, settle, record, rtol, atol, locate=False, repeat=repeat + 2)
        ker_ref = kernel_run(system, rpm, settle, record, REF_RTOL, REF_ATOL, repeat=1)
        runs = {"kernel (run_point)": dict(ker, wall=ker["kernel"]),
                "kernel via simulate()": ker,
                "kernel, no switch location": dict(ker_nl, wall=ker_nl["kernel"])}
        for meth in methods:
            for kind in ("python", "numba"):
                if meth == "LSODA" and kind == "python" and name == "A":
                    continue  # LSODA's finite-difference Jacobians: slow in plain Python
                best = None
                for _ in range(repeat):
                    r = integrate(system, rpm, rhs_kind=kind, method=meth, settle=settle,
                                  record=record, rtol=rtol, atol=atol)
                    if best is None or r["wall"] < best["wall"]:
                        best = r
                runs[f"scipy {meth} {kind}"] = best
        kt = ker["kernel"]
        for label, r in runs.items():
            rows.append({
                "system": name, "rpm": rpm, "run": label, "ok": bool(r["ok"]),
                "ms": r["wall"] * 1e3, "steps": r["steps"], "rejected": r["rejected"],
                "rhs evals": r["nfev"], "ns / eval": r["wall"] / r["nfev"] * 1e9,
                "/ kernel": r["wall"] / kt,
                "err max W / W0": abs(r["max_w"] - ref["max_w"]) / w0,
                "err DF": abs(r["df_force"] - ref["df_force"]),
            })
        # speed-ups and accuracy at equal tolerance
        py, nb = runs["scipy RK45 python"]["wall"], runs["scipy RK45 numba"]["wall"]
        sp_py.append(py / kt)
        sp_nb.append(nb / kt)
        sp_e2e.append(py / ker["wall"])
        sp_table.append(py / ker["wall_table"])

        def err(r):
            return max(abs(r["max_w"] - ref["max_w"]) / w0, abs(r["df_force"] - ref["df_force"]))

        e_k, e_s = err(ker), err(runs["scipy RK45 numba"])
        ok = e_k <= e_s or e_k <= 10 * rtol
        acc_ok.append(ok)
        row = {"system": name, "rpm": rpm, "vs RK45 python": py / kt,
               "vs RK45 numba": nb / kt, "vs RK45 python, simulate() e2e": py / ker["wall"],
               "... and history table built": py / ker["wall_table"],
               "vs RK45 numba, simulate() e2e": nb / ker["wall"]}
        if "scipy DOP853 numba" in runs:
            row["vs DOP853 python"] = runs["scipy DOP853 python"]["wall"] / kt
            row["vs DOP853 numba"] = runs["scipy DOP853 numba"]["wall"] / kt
        row.update({"kernel err": e_k, "RK45 err": e_s, "acc. equal or better": ok,
                    "kernel rejected %": 100 * ker["rejected"] / (ker["steps"] + ker["rejected"]),
                    "RK45 rejected %": 100 * runs["scipy RK45 numba"]["rejected"]
                    / (runs["scipy RK45 numba"]["steps"] + runs["scipy RK45 numba"]["rejected"])})
        acc_rows.append(row)
        fc = fixed_cost(system, rpm, settle, record, rtol, atol, repeat=repeat + 2)
        fixed_rows.append({"system": name, "rpm": rpm, "kernel call ms": kt * 1e3,
                           "fixed cost us, again": fc["again"] * 1e6,
                           "... first call of a system": fc["first"] * 1e6,
                           "history table us": fc["table"] * 1e6,
                           "scipy RK45 python ms": py * 1e3})
        # cross-check: independent RHS vs kernel at the reference tolerance
        same = ker_ref["w"].size == ref["w"].size
        dw = float(np.max(np.abs(ker_ref["w"] - ref["w"])) / w0) if same else math.nan
        xcheck_rows.append({"system": name, "rpm": rpm,
                            "max |W_kernel - W_scipy| / W0 (all outputs)": dw,
                            "max W kernel / W0": ker_ref["max_w"] / w0,
                            "max W scipy / W0": ref["max_w"] / w0,
                            "DF kernel": ker_ref["df_force"], "DF scipy": ref["df_force"],
                            "kernel steps": ker_ref["steps"], "scipy DOP853 steps": ref["steps"]})

    rep.table(f"Per point: {settle} settle + {record} record mesh cycles, 50 outputs/cycle, "
              f"rtol {rtol:g}, atol {atol:g}; times = process CPU seconds (both sides), best of repeats ('wall' in the data: the same); speed-up = run time / kernel time; "
              f"errors against scipy DOP853 at rtol {REF_RTOL:g}", rows)
    rep.table("Speed-up of the kernel (run_point; and simulate() end to end) and accuracy at equal tolerance "
              "(err = max(|d max W|/W0, |d DF|) against the tight reference)", acc_rows)
    rep.table("simulate()'s fixed cost: the call less its kernel call (CPU, best of repeats); "
              "'again': the same system and arguments as the call before (the timed runs above, "
              "a loop over speeds); 'first call': a new system object (same mesh table) with "
              "the memo of validated settings emptied; the history's pandas table built after",
              fixed_rows)
    parts = fixed_cost_parts("C", 8000, settle, record,
                             loops=500 if quick else 2000)
    rep.table(f"simulate()'s fixed cost by part (C at 8000 rpm, {settle} + {record} cycles): "
              "each part called in a loop, CPU per call, best of 3", parts)
    rep.table("Cross-check of the independent user-side RHS against the kernel (both at rtol "
              f"{REF_RTOL:g}, atol {REF_ATOL:g}): mesh force at every output of the recording window",
              xcheck_rows)
    rep.note(f"JIT: first simulate() call in this process {kernel_first:.2f} s (cache load or compile; "
             f"cold compile in bench_startup); user's numba RHS first call {numba_first:.2f} s. "
             "Neither is inside a timed run.")
    rep.note("scipy runs segment by segment between the mesh table's jumps (fresh first stage at "
             "each jump, table read on the segment's side, step proposal carried over as "
             "first_step), t_eval at the same 50 outputs per mesh cycle; the switch is evaluated in "
             "every RHS call. LSODA (not the same algorithm family) is shown for information; its "
             "plain-Python run on system A is skipped (finite-difference Jacobians of a stiff "
             "system take minutes).")
    rep.note("Rejected steps of scipy are derived exactly from nfev (RK45: 6 evaluations per "
             "attempt; DOP853: 12 per attempt + 3 per dense-output build) and the counted accepted "
             "steps.")
    gm = {k: math.exp(np.mean(np.log(v))) for k, v in
          (("python", sp_py), ("numba", sp_nb), ("python_e2e", sp_e2e), ("table", sp_table))}
    rep.data.update(geomean_speedup=gm)
    rep.target("speed-up vs scipy RK45 plain Python (kernel, min over points)", min(sp_py), 200.0,
               unit="x", gross=20.0, detail=f"geometric mean {gm['python']:.0f}x")
    rep.target("speed-up vs scipy RK45 numba RHS (kernel, min over points)", min(sp_nb), 100.0,
               unit="x", gross=10.0, detail=f"geometric mean {gm['numba']:.0f}x")
    rep.target("speed-up vs scipy RK45 plain Python (simulate() end to end, min)", min(sp_e2e),
               200.0, unit="x", detail=f"geometric mean {gm['python_e2e']:.0f}x; includes "
               "simulate()'s fixed Python cost (set-up, history kept)")
    rep.target("speed-up vs scipy RK45 plain Python (simulate() with its history, geometric "
               "mean)", gm["python_e2e"], 250.0, unit="x",
               detail=f"{gm['table']:.0f}x with the history's pandas table built as well")
    rep.target("points where kernel accuracy is equal or better than scipy RK45", float(sum(acc_ok)),
               float(len(acc_ok)), detail=f"kernel err <= scipy err, or kernel err <= 10 rtol; "
                                          f"of {len(acc_ok)} points")
    # np.max, not max(): a NaN (outputs of different lengths) must fail the check
    worst_x = float(np.max([r["max |W_kernel - W_scipy| / W0 (all outputs)"] for r in xcheck_rows]))
    rep.target("cross-check: max |W_kernel - W_scipy| / W0 at rtol 1e-10", worst_x, 1e-6,
               higher=False, gross=1e-3)
    return rep


if __name__ == "__main__":
    C.standalone(main)
