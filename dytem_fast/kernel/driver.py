"""The drivers: one operating point integrated over its settling and recording windows
(:func:`run_point_as` around the stepping loop :func:`march`, built from the named parts
of the other kernel modules) and its entry points (:func:`run_point` from Python, one
jitted entry per compiled specialisation). The block drivers that sweep threads call
are in blocks.py.

Kernels are pure functions of float64 arrays and scalars, allocate only once per
trajectory, never raise, and return an integer status (layout.OK, MAX_STEPS,
STEP_UNDERFLOW, NON_FINITE, INTERRUPTED).

Known breakpoints: where the mesh table jumps (``"previous"`` interpolation), steps end
exactly on the jump and restart with a fresh first stage (step.first_segment). Contact
switches with ``locate=1``: events.py; with ``locate=0`` the switch is evaluated at every
stage and the error estimate rejects steps across it. Output points (``ppc`` per mesh
cycle) come from Shampine's free 4th-order dense output in the adaptive driver, and are
step ends in the fixed driver.
"""

from __future__ import annotations

import math

import numpy as np
from numba import literally, njit

from .events import PROBE_SKIP, exit_margin, first_exit, locate_crossing, step_end_force
from .jit import JIT, JIT_ALLOC
from .layout import (INTERRUPTED, MAX_STEPS, METHOD_STE, MODEL_DYTE, MODEL_DYTEM, MODEL_QSB,
                     NON_FINITE, OK, P_FMESH, P_METHOD, P_MODEL, P_W0,
                     STEP_UNDERFLOW, STOP_POLL)
from .output import (engagement_extremes, record, record_inside, reset_reductions,
                     store_counters)
from .rhs import mesh_force, regime_of, rhs_stage
from .step import (choose_step, dense, dp_step_fsal, first_segment, grown_step, initial_step,
                   next_segment, shrunk_step)


@njit(inline="always", **JIT)
def params_tuple(a):
    """The parameter vector as a tuple of N_PARAMS floats, which the driver passes down in
    place of the array. A tuple is a value: LLVM knows that no store into the stages or
    the state can change it, so the parameters stay in registers across the stages of a
    step. Read from an array, every parameter is reloaded after each store into ks or
    ytmp (they might alias). Measured 1.2x faster whole runs, bit-identical (the same
    arithmetic; issue 14, benchmarks/bench_native.py)."""
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11],
            a[12], a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22],
            a[23], a[24], a[25], a[26], a[27], a[28], a[29], a[30], a[31], a[32], a[33])


@njit(inline="always", **JIT)
def params_tuple_dytem_ste(a):
    """:func:`params_tuple` with P_METHOD = METHOD_STE and P_MODEL = MODEL_DYTEM as
    constants (the caller has checked that they are): LLVM folds the method and model
    selects of the right-hand side away (the driver's compile-time specialisation)."""
    return (a[0], a[1], a[2], a[3], a[4], a[5], a[6], a[7], a[8], a[9], a[10], a[11],
            a[12], a[13], a[14], a[15], a[16], a[17], a[18], a[19], a[20], a[21], a[22],
            a[23], a[24], float(METHOD_STE), float(MODEL_DYTEM), a[27], a[28], a[29], a[30],
            a[31], a[32], a[33])


#: the driver's compiled specialisations (:func:`run_point_as`)
SPEC_ANY, SPEC_DYTEM_STE = 0, 1


@njit(inline="always", **JIT)
def accept_state(y, ynew):
    """y = ynew; False when a component is not finite."""
    finite = True
    for i in range(12):
        y[i] = ynew[i]
        if not math.isfinite(y[i]):
            finite = False
    return finite


@njit(inline="always", **JIT)
def regime_after(lock, wd1, wb1):
    """(lock, changed, g_start) at a step end reached in frozen regime ``lock`` with the
    mesh force branches wd1, wb1: the regime there (a restart where it changed) and its
    exit margin, the next step's g_start."""
    reg_now = regime_of(wd1, wb1)
    changed = reg_now != lock
    if changed:
        lock = reg_now
    return lock, changed, exit_margin(lock, wd1, wb1)


@njit(inline="always", **JIT)
def first_stage(restart, t, y, ks, p, mesh, lock):
    """ks[0] = f(t, y) for the next step: evaluated after a restart (a breakpoint, a
    located switch, a new frozen regime), else the FSAL stage ks[6]. Returns the number
    of right-hand-side evaluations (1 or 0)."""
    if restart:
        rhs_stage(t, y, ks, 0, p, mesh, lock)
        return 1
    for i in range(12):
        ks[0, i] = ks[6, i]
    return 0


# ================================================================== the driver
@njit(**JIT_ALLOC)
def run_point_as(spec, params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                 n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps,
                 locate, use_bp, red, hist, stop):
    """Integrate one operating point and reduce its outputs.

    ``spec`` (a compile-time constant: Numba compiles one driver per value) is
    SPEC_DYTEM_STE where ``params`` has the full model and the STE method, else SPEC_ANY.
    ``params`` is the parameter vector (layout ``P_*``), read once into a tuple
    (:func:`params_tuple`).
    The run covers t in [0, (n_settle + n_record) / f_mesh] (whole mesh cycles; the state
    at the end is returned in ``red[R_Y_END:R_Y_END + 12]``). Output points are
    j = 0 .. (n_settle + n_record) * ppc - 1 at t_j = j / (ppc f_mesh);
    points j >= n_settle*ppc form the recording window (reductions, history rows), the
    ``n_record`` cycles before it the comparison window for the settled check.
    ``fixed`` = 1 runs ``substeps`` equal steps per output interval (no rejection, the
    error estimate still computed; its maximum is reported); else adaptive.
    Returns a status code; ``red`` (N_RED) receives the reductions and counters.
    ``stop`` (int64[1], shared with the caller) is read every STOP_POLL attempted steps:
    non-zero ends the run with INTERRUPTED (Ctrl-C inside one long point; issue 15).
    """
    literally(spec)
    # the work arrays, allocated here once per run: march() below is compiled without
    # Numba's reference-counted runtime (jit.JIT), so the tuples of arrays its helpers
    # pass (mesh, eng) cost no reference counting in the stepping loop; measured 1.7x
    # faster whole runs than the same loop in this function (issue 13)
    work = (np.empty((7, 12)), np.empty(12), np.empty(12), np.empty(12), np.empty(12),
            np.empty((6, ppc)))
    table = (km, xs, period, interp, bps, share, s1, s2, eps)
    run = (n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps, locate,
           use_bp)
    return march(spec, params, table, y0, run, red, hist, stop, work)


@njit(**JIT)
def march(spec, params, table, y0, run, red, hist, stop, work):
    """The stepping loop of :func:`run_point_as`: ``table`` = (km, xs, period, interp,
    bps, share, s1, s2, eps), ``run`` = (n_settle, n_record, ppc, fixed, substeps, rtol,
    atol, hmax, max_steps, locate, use_bp), ``work`` = the arrays it writes (stages ks,
    y, ynew, ytmp, f1, engagement extremes ext[6, ppc]); returns the status code."""
    literally(spec)
    if spec == SPEC_DYTEM_STE:
        p = params_tuple_dytem_ste(params)
    else:
        p = params_tuple(params)
    km, xs, period, interp, bps, share, s1, s2, eps = table
    n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps, locate, use_bp = run
    ks, y, ynew, ytmp, f1, ext = work
    n = 12
    engagement_extremes(share, s1, s2, eps, ppc, ext)
    reset_reductions(red)
    # states in the error norm: those that move (the others stay exactly at y0)
    n_active = 4 if p[P_MODEL] == MODEL_DYTE else (8 if p[P_MODEL] == MODEL_QSB else 12)
    fm = p[P_FMESH]
    spacing = 1.0 / (ppc * fm)  # s between output points
    n_out = (n_settle + n_record) * ppc
    n_rec0 = n_settle * ppc
    n_pre0 = max(0, n_settle - n_record) * ppc
    eng = (share, s1, s2, eps, ext)
    window = (n_pre0, n_rec0, float(n_settle))
    t_end = n_out * spacing  # whole mesh cycles: the run ends one spacing after the last output
    tcycle = 1.0 / fm
    hmin = 1e-12 * tcycle

    # the segment [phi_lo, phi_hi] of the table the current step is in
    nbp = bps.size if use_bp else 0
    margin = 1e-6 * period / km.size
    ib, cyc, next_abs, phi_lo, phi_hi, t_bp = first_segment(bps, nbp, period, margin, fm)
    mesh = (km, xs, period, interp, phi_lo, phi_hi)

    for i in range(n):
        y[i] = y0[i]
    t = 0.0
    wd, wb, _, _ = mesh_force(t, y, p, mesh)
    lock = regime_of(wd, wb) if (locate == 1 and fixed == 0) else 0
    rhs_stage(t, y, ks, 0, p, mesh, lock)
    nfev = 1
    prev_reg = record(0, t, y, p, mesh, eng, window, red, hist, 0)
    j_next = 1
    steps = 0
    rejected = 0
    events = 0
    max_err = 0.0
    status = OK

    h_nom = spacing / max(substeps, 1)
    h = h_nom
    if fixed == 0:
        h = initial_step(t, y, ks[0], ytmp, f1, p, mesh, lock, rtol, atol, n_active, hmax)
        nfev += 1
    errold = 1e-4
    last_rejected = False
    g_start = -1.0  # exit margin of the frozen regime at the step start (< 0: unknown)
    wd1 = 0.0  # the mesh force branches at the end of the last accepted step
    wb1 = 0.0
    g_skip = PROBE_SKIP * p[P_W0]
    k_a = math.nan  # the table at the step start, from the step before (NaN: unknown)
    x_a = 0.0

    while t < t_end:
        if steps + rejected >= max_steps:
            status = MAX_STEPS
            break
        if (steps + rejected) % STOP_POLL == 0 and stop[0] != 0:
            status = INTERRUPTED
            break
        h_try, h_unclipped, hit_bp, hit_end = choose_step(t, h, hmax, fixed, h_nom,
                                                          j_next * spacing, t_bp, t_end)
        if h_try < hmin and not hit_bp and not hit_end:
            status = STEP_UNDERFLOW
            break
        err, wd7, wb7, k7, x7 = dp_step_fsal(t, y, h_try, ks, ynew, ytmp, p, mesh, lock, rtol,
                                             atol, n_active)
        nfev += 6
        if not math.isfinite(err):
            if fixed == 1 or h_try <= hmin:
                status = NON_FINITE
                break
            h = 0.2 * h_try
            rejected += 1
            last_rejected = True
            continue
        if fixed == 0 and err > 1.0:
            h = shrunk_step(err, h_try)
            rejected += 1
            last_rejected = True
            continue
        # ---- accepted (or fixed): time of the step end
        if hit_bp:
            t_new = t_bp
        elif hit_end:
            t_new = t_end
        else:
            t_new = t + h_try
        theta_end = 1.0
        new_lock = lock
        if lock != 0:  # did the step leave the frozen regime? (events.py)
            wd1, wb1 = step_end_force(t, h_try, t_new, ynew, p, mesh, wd7, wb7)
            ta, ga, tb, gb, reg1 = first_exit(lock, wd1, wb1, g_start, g_skip, t, h_try, y,
                                              ynew, ks, ytmp, p, mesh, k_a, x_a, k7, x7)
            if tb < 1.0 or reg1 != lock:
                wd0, wb0, _, _ = mesh_force(t, y, p, mesh)
                g0 = exit_margin(lock, wd0, wb0)
                tolw = 1e-8 * p[P_W0]
                if g0 < -tolw:
                    # the start already lies outside the frozen regime: re-freeze, retry
                    lock = regime_of(wd0, wb0)
                    g_start = -1.0
                    rhs_stage(t, y, ks, 0, p, mesh, lock)
                    nfev += 1
                    rejected += 1
                    continue
                ga = max(ga if ta > 0.0 else g0, 0.0)
                theta_end, new_lock = locate_crossing(lock, ta, ga, tb, gb, reg1, t, h_try,
                                                      y, ks, ytmp, p, mesh)
                events += 1
        if theta_end < 1.0:
            t_stop = t + theta_end * h_try
            dense(theta_end, h_try, y, ks, ynew)
        else:
            t_stop = t_new
        # ---- outputs strictly inside the step come from the dense output
        j_next, prev_reg = record_inside(j_next, n_out, spacing, t, t_stop, h_try, fixed, y,
                                         ks, ytmp, p, mesh, eng, window, red, hist, prev_reg)
        # ---- advance
        if not accept_state(y, ynew):
            status = NON_FINITE
            break
        steps += 1
        if err > max_err:
            max_err = err
        restart = False
        if theta_end < 1.0:
            t = t_stop
            lock = new_lock
            restart = True
            g_start = -1.0  # on the switching surface
        else:
            t = t_new
            if hit_bp:
                ib, cyc, next_abs, phi_lo, phi_hi, t_bp = next_segment(
                    ib, cyc, next_abs, bps, nbp, period, margin, fm)
                mesh = (km, xs, period, interp, phi_lo, phi_hi)
                restart = True
            if lock != 0:
                if hit_bp:  # the new segment's side of the table jump
                    wd1, wb1, _, _ = mesh_force(t, y, p, mesh)
                # else wd1, wb1 are those of this point from the step-end test above
                lock, changed, g_start = regime_after(lock, wd1, wb1)
                restart = restart or changed
        nfev += first_stage(restart, t, y, ks, p, mesh, lock)
        # the next step starts at this one's FSAL time t + h_try in this segment (its
        # look-up k7, x7 is the next enclosure's, events.free_flight_clear_at) unless
        # it restarts or was clipped to the end
        k_a = math.nan if restart or hit_end else k7
        x_a = x7
        # ---- output at the step end
        if j_next < n_out and abs(j_next * spacing - t) <= 1e-9 * spacing:
            prev_reg = record(j_next, t, y, p, mesh, eng, window, red, hist, prev_reg)
            j_next += 1
        # ---- next step size
        if fixed == 0:
            h, errold = grown_step(err, errold, h_try, h_unclipped, last_rejected,
                                   hit_bp or hit_end or theta_end < 1.0, hmax)
            last_rejected = False

    store_counters(red, steps, rejected, nfev, max_err, events, t, y)
    return status


# ================================================================== entry points
# Entry points. Each specialisation of the driver (``run_point_as``) takes a minute of cold
# compile, so a process compiles only those it calls: one jitted entry per specialisation,
# and a Python ``run_point`` that picks it (a jitted dispatcher would compile both). The
# Python entries also hand every caller's arrays to the kernel with one set of types
# (tables read-only, scalars int64 / float64): Numba compiles a function again for each
# new combination of array types (read-only or writable, layout) and scalar widths, and
# simulate() (read-only mesh tables) and the block driver (writable concatenated tables)
# compiled both specialisations twice over (issue 13, benchmarks/bench_compile.py).
@njit(**JIT_ALLOC)
def run_point_dytem_ste(params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                        n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps,
                        locate, use_bp, red, hist, stop):
    """:func:`run_point_as` specialised for the full model with the STE method (every
    study's default): measured 3-5 % faster whole runs on the compliant-bearing systems
    than the general driver, bit-identical (issue 14)."""
    return run_point_as(SPEC_DYTEM_STE, params, km, xs, period, interp, bps, share, s1, s2,
                        eps, y0, n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                        max_steps, locate, use_bp, red, hist, stop)


@njit(**JIT_ALLOC)
def run_point_any(params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                  n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps,
                  locate, use_bp, red, hist, stop):
    """:func:`run_point_as`, the general driver (any model and method)."""
    return run_point_as(SPEC_ANY, params, km, xs, period, interp, bps, share, s1, s2, eps,
                        y0, n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                        max_steps, locate, use_bp, red, hist, stop)


@njit(inline="always", **JIT_ALLOC)
def is_dytem_ste(params):
    """The point runs the specialised driver: full model, STE method."""
    return params[P_MODEL] == MODEL_DYTEM and params[P_METHOD] == METHOD_STE


@njit(**JIT_ALLOC)
def run_point_jit(params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                  n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps,
                  locate, use_bp, red, hist, stop):
    """:func:`run_point` for jitted callers whose points may need either driver (both
    are compiled with it): the block driver of a grid that mixes models or methods."""
    if is_dytem_ste(params):
        return run_point_dytem_ste(params, km, xs, period, interp, bps, share, s1, s2, eps,
                                   y0, n_settle, n_record, ppc, fixed, substeps, rtol, atol,
                                   hmax, max_steps, locate, use_bp, red, hist, stop)
    return run_point_any(params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                         n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                         max_steps, locate, use_bp, red, hist, stop)


def readonly(a: np.ndarray) -> np.ndarray:
    """``a`` typed as Numba's read-only array (a view; no copy): the one type of every
    table the kernel reads, whoever calls it (mesh tables are read-only already)."""
    if not a.flags.writeable:
        return a
    v = a.view()
    v.flags.writeable = False
    return v


def run_point(params, km, xs, period, interp, bps, share, s1, s2, eps, y0,
              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax, max_steps,
              locate, use_bp, red, hist, stop):
    """Integrate one operating point and reduce its outputs (:func:`run_point_as`), with
    the driver specialised for the full model and the STE method where ``params`` has
    them, else the general one. Returns the status code.

    Called from Python only (jitted callers: :func:`run_point_jit`): it casts the inputs
    to the kernel's one set of argument types (see the comment above) and compiles
    only the specialisation it runs."""
    params = np.array(params, dtype=np.float64)  # 34 floats: a writable C copy
    entry = run_point_dytem_ste if (params[P_MODEL] == MODEL_DYTEM
                                    and params[P_METHOD] == METHOD_STE) else run_point_any
    return entry(params, readonly(km), readonly(xs), float(period), int(interp), readonly(bps),
                 readonly(share), readonly(s1), readonly(s2), float(eps),
                 np.array(y0, dtype=np.float64), int(n_settle), int(n_record), int(ppc),
                 int(fixed), int(substeps), float(rtol), float(atol), float(hmax),
                 int(max_steps), int(locate), int(use_bp), red, hist, stop)
