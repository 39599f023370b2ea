"""The Numba kernel: gear-model right-hand side, mesh switch, Dormand-Prince 5(4) stepper,
adaptive and fixed drivers, in-loop reductions, and the block driver that sweep threads call.

Everything jitted lives in this one module on purpose: Numba's on-disk cache does not see
edits to functions defined in other modules (NUMERICS.md), so the right-hand side and the
drivers are kept together. Kernels are pure functions of float64 arrays and scalars,
allocate only once per trajectory, never raise, and return an integer status
(:data:`OK`, :data:`MAX_STEPS`, :data:`STEP_UNDERFLOW`, :data:`NON_FINITE`).

State vector (MODEL.md section 1): y = (thD, thD', th1, th1', th2, th2', thL, thL',
y1, y1', y2, y2'), SI units (rad, rad/s, m, m/s).

Numerical choices, each measurable by the benchmarks (``benchmarks/``):

* Step control as Hairer's DOPRI5 (safety 0.9, factor limits 0.2 and 10, PI term
  beta = 0.04, no growth right after a rejection), RMS error norm over the active states,
  initial step by Hairer's HINIT.
* Known breakpoints: where the mesh table jumps (``"previous"`` interpolation), steps end
  exactly on the jump and restart with a fresh first stage; table look-ups inside a step
  are clamped to the step's segment so round-off never reads the far side of a jump.
* Contact switches: the mesh force is continuous across the switch (both branches vanish
  on the switching surface) but has a kink there. With ``locate=1`` each step is taken with
  the regime of its start frozen (the smooth extension of that branch); when the regime at
  the end differs, the crossing is located on the dense output (Illinois iteration) and
  the integration restarts there in the new regime (Shampine & Thompson event location).
  With ``locate=0`` the switch is evaluated at every stage and the error estimate rejects
  steps across it.
* Output points (``ppc`` per mesh cycle) come from Shampine's free 4th-order dense output
  in the adaptive driver, and are step ends in the fixed driver.
"""

from __future__ import annotations

import math
import os

import numpy as np
from numba import literally, njit

from .tableau import A, C, E, P

# fastmath off: it drops NaN checks. error_model="numpy": a division by zero gives inf/nan
# (caught as status NON_FINITE) instead of raising, as a kernel must, and lets LLVM inline
# the small helpers (measured 2.1-2.3x faster whole runs, bit-identical results).
# The drivers that allocate (run_point, run_block) use JIT_ALLOC, Numba's reference-counted
# runtime (NRT). Every other kernel function only reads and writes arrays it is given, so
# it is compiled without NRT (Numba's internal flag ``_nrt``): no atomic reference-count
# increments and decrements around array arguments, views and calls, about 40 a step
# before (issue 14). Measured 1.6-1.7x faster whole runs than the same source with NRT in
# every function, bit-identical results (benchmarks/bench_kernel.py, full mode, what-if
# "NRT everywhere"). A function compiled so cannot allocate: Numba refuses to compile
# np.empty & co. there, so the rule is checked at compile time.
JIT_ALLOC = dict(cache=True, fastmath=False, nogil=True, error_model="numpy")
JIT = dict(JIT_ALLOC, _nrt=False)
#: DYTEM_BOUNDSCHECK=1: every array index checked (an IndexError instead of silent heap
#: corruption; the CI runs the kernel tests so, .ci/run). Numba's on-disk cache does not
#: key on the flag, so the checked kernel is never cached: it cannot be loaded by, or
#: replace, the unchecked one.
BOUNDSCHECK = os.environ.get("DYTEM_BOUNDSCHECK", "") == "1"
if BOUNDSCHECK:
    JIT_ALLOC.update(cache=False, boundscheck=True)
    JIT.update(cache=False, boundscheck=True)

# ---------------------------------------------------------------------- status codes
OK = 0
MAX_STEPS = 1
STEP_UNDERFLOW = 2
NON_FINITE = 3
INTERRUPTED = 4  # the caller set stop[0] (Ctrl-C): the point is unfinished, never a result
#: the ``stop`` argument of callers that never interrupt (nothing ever writes it)
NO_STOP = np.zeros(1, np.int64)
#: attempted steps between two looks at ``stop`` (about 0.1-1 ms of kernel time)
STOP_POLL = 256

# ------------------------------------------------------------ parameter vector layout
P_ID, P_I1, P_I2, P_IL, P_M1, P_M2, P_R1, P_R2 = 0, 1, 2, 3, 4, 5, 6, 7
P_KT1, P_KT2, P_CT1, P_CT2, P_K1, P_K2, P_C1, P_C2 = 8, 9, 10, 11, 12, 13, 14, 15
P_TD, P_TL, P_W0, P_B = 16, 17, 18, 19
P_CM_COEF = 20  # c_m = coef * sqrt(k_m): 2 zeta sqrt(m_e)
P_CM_CONST = 21  # constant c_m (N s/m) when >= 0
P_KBAR, P_CBAR = 22, 23  # approximate method: constant stiffness and damping
P_FMESH = 24  # mesh frequency (Hz): phi = f t
P_METHOD = 25  # 0 STE method, 1 approximate method
P_MODEL = 26  # 0 DYTEM (6 DOF), 1 DYTE (gear pair only), 2 DYTEM, quasi-static bearings
#: reciprocals 1/ID, 1/I1, 1/I2, 1/IL, 1/m1, 1/m2 (the rhs multiplies: no divisions)
P_JD, P_J1, P_J2, P_JL, P_N1, P_N2 = 27, 28, 29, 30, 31, 32
P_QB = 33  # quasi-static bearings: the bearings' compliance in series, 1/k1 + 1/k2 (m/N)
N_PARAMS = 34

METHOD_STE, METHOD_APPROX = 0, 1
MODEL_DYTEM, MODEL_DYTE, MODEL_QSB = 0, 1, 2

# --------------------------------------------------------------- reductions layout
R_MAX_W, R_MIN_W, R_SUM_W = 0, 1, 2
R_SUM_X, R_SUM_X2, R_MAX_X, R_MIN_X, R_X_REF = 3, 4, 5, 6, 7
R_MAX_FB1, R_MAX_FB2, R_MAX_T1, R_MAX_T2 = 8, 9, 10, 11
R_N_SEP, R_N_BACK, R_N = 12, 13, 14
R_MAX_PAIR, R_MAX_S1, R_MAX_S2 = 15, 16, 17
R_PRE_MAX_W, R_PRE_MIN_W, R_PRE_N = 18, 19, 20
R_STEPS, R_REJECTED, R_NFEV, R_MAX_ERR, R_EVENTS, R_SWITCHES = 21, 22, 23, 24, 25, 26
R_T_END = 27
R_Y_END = 28  # 12 entries: the state at the end of the run (shooting, continuation)
N_RED = 40
#: Optional order sums after the fixed reductions (issue 11): a reduction array longer than
#: N_RED holds, for half orders h/2, h = 1 .. (size - N_RED) // 4, the four running sums
#: sum(x cos), sum(x sin), sum(w cos), sum(w sin) over the recording window
#: (:func:`accumulate_orders`); the length of the array is the only switch.
R_ORD0 = N_RED
#: Optional Poincare samples after the order sums (issue 12): a block whose length is a
#: multiple of PC_UNIT, which is larger than the order sums of MAX_ORDERS (8 x 20 = 160), so
#: the length of the array still says everything: order sums (size - R_ORD0) % PC_UNIT,
#: Poincare block the rest (:func:`sample_poincare`). Block layout: [count, 3 spare,
#: PC_VALUES values of sample 0, of sample 1, ...], a ring of (length - PC_HEAD) //
#: PC_VALUES samples.
PC_UNIT = 256
PC_HEAD = 4
PC_VALUES = 4  # DTE (m), its rate (m/s), mesh force (N), pinion shaft torque (N m)

# ------------------------------------------------------------------ history layout
H_TIME, H_POS, H_W, H_TOOTH, H_S1, H_S2, H_DTE = 0, 1, 2, 3, 4, 5, 6
H_Y1, H_Y2, H_FB1, H_FB2, H_T1, H_T2, H_REGIME, H_KM, H_XS = 7, 8, 9, 10, 11, 12, 13, 14, 15
N_HIST = 16

# ---------------------------------------------------------------- step control
SAFE = 0.9
FAC_MIN = 0.2
FAC_MAX = 10.0
BETA = 0.04
EXPO1 = 0.2 - 0.75 * BETA

# tableau as module constants (frozen by Numba)
A21 = A[1][0]
A31, A32 = A[2]
A41, A42, A43 = A[3]
A51, A52, A53, A54 = A[4]
A61, A62, A63, A64, A65 = A[5]
A71, A72, A73, A74, A75, A76 = A[6]
C2, C3, C4, C5 = C[1], C[2], C[3], C[4]
E1, E3, E4, E5, E6, E7 = E[0], E[2], E[3], E[4], E[5], E[6]


# ================================================================== mesh table
@njit(**JIT)
def lookup(phi, km, xs, period, interp):
    """k_m and x_s at mesh position phi (cycles); interp 0 linear, 1 previous-sample.

    A sample boundary hit to within 1e-9 of a sample spacing counts as the right-hand
    sample (the table is right-continuous), so round-off in phi = f t never reads the
    value before a jump that an output point sits on."""
    n = km.size
    u = phi / period
    u = (u - math.floor(u)) * n
    i = int(math.floor(u + 1e-9))
    f = u - i  # in [-1e-9, 1): computed before i wraps
    if f < 0.0:
        f = 0.0
    if i >= n:
        i -= n
    if interp == 1:
        return km[i], xs[i]
    j = i + 1
    if j == n:
        j = 0
    return km[i] + f * (km[j] - km[i]), xs[i] + f * (xs[j] - xs[i])


@njit(**JIT)
def engagement(xi, tab, eps):
    """Linear interpolation of an engagement curve sampled on [0, eps]; 0 outside [0, eps)."""
    if xi < 0.0 or xi >= eps:
        return 0.0
    m = tab.size
    u = xi / eps * (m - 1)
    i = int(u)
    if i >= m - 1:
        return tab[m - 1]
    f = u - i
    return tab[i] + f * (tab[i + 1] - tab[i])


# ============================================================ right-hand side
@njit(**JIT)
def mesh_force(t, y, p, km, xs, period, interp, phi_lo, phi_hi):
    """(W_drive, W_back, k, x_s) at (t, y): MODEL.md section 3, before the switch.

    Quasi-static bearings (model MODEL_QSB): the bearing states stay at zero and the
    bearings deflect statically under the mesh force, y1 = W / k1, y2 = -W / k2 (eq. 5-6
    without inertia and damping), so delta = delta_r - W q (q = 1/k1 + 1/k2, delta_r
    the rigid-bearing deflection R1 th1 - R2 th2) and, neglecting the bearings' rate in
    the mesh damping term (c W' q), W = W0 + k (delta_r - W q - x_s) + c delta_r' solves
    to W = (W0 + k (delta_r - x_s) + c delta_r') / (1 + k q): the mesh spring in series
    with the bearings. The division by 1 + k q > 0 keeps the sign of both branches, so
    the switch, the event functions and the free-flight enclosure are unchanged."""
    k, x, c = mesh_coeffs(t, p, km, xs, period, interp, phi_lo, phi_hi)
    return force_of(k, x, c, y, p)


@njit(**JIT)
def mesh_coeffs(t, p, km, xs, period, interp, phi_lo, phi_hi):
    """(k, x_s, c_m) at time t: the mesh table read at phi = f t, clamped to the current
    breakpoint segment [phi_lo, phi_hi]; the part of the mesh force that depends on
    time alone (:func:`mesh_force`)."""
    phi = p[P_FMESH] * t
    if phi < phi_lo:
        phi = phi_lo
    elif phi > phi_hi:
        phi = phi_hi
    k, x = lookup(phi, km, xs, period, interp)
    if p[P_METHOD] == METHOD_APPROX:
        k = p[P_KBAR]
        c = p[P_CBAR]
    elif p[P_CM_CONST] >= 0.0:
        c = p[P_CM_CONST]
    else:
        c = p[P_CM_COEF] * math.sqrt(k)
    return k, x, c


@njit(**JIT)
def force_of(k, x, c, y, p):
    """(W_drive, W_back, k, x_s) from the mesh coefficients and the state
    (:func:`mesh_force`)."""
    delta = p[P_R1] * y[2] - p[P_R2] * y[4] + y[10] - y[8]
    ddelta = p[P_R1] * y[3] - p[P_R2] * y[5] + y[11] - y[9]
    wd = p[P_W0] + k * (delta - x) + c * ddelta
    wb = wd + k * p[P_B]
    if p[P_MODEL] == MODEL_QSB:
        g = 1.0 + k * p[P_QB]
        wd = wd / g
        wb = wb / g
    return wd, wb, k, x


@njit(**JIT)
def regime_of(wd, wb):
    """The switch: 1 contact (W_drive >= 0), 3 back-side contact (W_back < 0), else 2."""
    if wd >= 0.0:
        return 1
    if wb < 0.0:
        return 3
    return 2


@njit(**JIT)
def branch(reg, wd, wb):
    """Mesh force of regime ``reg``."""
    if reg == 1:
        return wd
    if reg == 3:
        return wb
    return 0.0


@njit(inline="always", **JIT)
def rates(t, y, p, km, xs, period, interp, phi_lo, phi_hi, lock):
    """(w, dy0 .. dy11) at (t, y): :func:`rates_of` with the mesh coefficients at t."""
    k, x, c = mesh_coeffs(t, p, km, xs, period, interp, phi_lo, phi_hi)
    _, _, w, d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11 = rates_of(k, x, c, y, p, lock)
    return w, d0, d1, d2, d3, d4, d5, d6, d7, d8, d9, d10, d11


@njit(inline="always", **JIT)
def rates_of(k, x, c, y, p, lock):
    """(W_drive, W_back, w, dy0 .. dy11): the branches of the mesh force
    (:func:`force_of` of the mesh coefficients k, x_s, c_m at t), the mesh force w and
    f(t, y) for MODEL.md eq. 1-6 (DYTEM) or
    section 10 (DYTE), as values; with quasi-static bearings (MODEL_QSB) eq. 1-4, the
    bearing states held at zero (their deflection is in :func:`mesh_force`).

    ``lock`` 0 applies the switch; 1, 2, 3 force that regime's branch (event location).
    The two models differ only by value selects, not by a branch with array stores: a
    branch that stores made Numba keep reference-count operations on the output array
    and kept this function from inlining into the stepper (issue 14 measured 16-19 %)."""
    wd, wb, _, _ = force_of(k, x, c, y, p)
    reg = regime_of(wd, wb) if lock == 0 else lock
    w = branch(reg, wd, wb)
    dyte = p[P_MODEL] == MODEL_DYTE
    # DYTE and quasi-static bearings: the bearing states do not move
    still = dyte or p[P_MODEL] == MODEL_QSB
    tw1 = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
    tw2 = p[P_KT2] * (y[4] - y[6]) + p[P_CT2] * (y[5] - y[7])
    # DYTE: rigid shafts and bearings, the torques act on the pair directly
    q1 = p[P_TD] if dyte else tw1
    q2 = p[P_TL] if dyte else tw2
    d0 = 0.0 if dyte else y[1]
    d1 = 0.0 if dyte else (p[P_TD] - tw1) * p[P_JD]
    d3 = (q1 - w * p[P_R1]) * p[P_J1]
    d5 = (w * p[P_R2] - q2) * p[P_J2]
    d6 = 0.0 if dyte else y[7]
    d7 = 0.0 if dyte else (tw2 - p[P_TL]) * p[P_JL]
    d8 = 0.0 if still else y[9]
    d9 = 0.0 if still else (w - p[P_C1] * y[9] - p[P_K1] * y[8]) * p[P_N1]
    d10 = 0.0 if still else y[11]
    d11 = 0.0 if still else (-w - p[P_C2] * y[11] - p[P_K2] * y[10]) * p[P_N2]
    return wd, wb, w, d0, d1, y[3], d3, y[5], d5, d6, d7, d8, d9, d10, d11


@njit(inline="always", **JIT)
def rhs(t, y, dy, p, km, xs, period, interp, phi_lo, phi_hi, lock):
    """dy = f(t, y) (:func:`rates`); returns the mesh force."""
    (w, dy[0], dy[1], dy[2], dy[3], dy[4], dy[5], dy[6], dy[7], dy[8], dy[9], dy[10],
     dy[11]) = rates(t, y, p, km, xs, period, interp, phi_lo, phi_hi, lock)
    return w


@njit(inline="always", **JIT)
def stage_of(k, x, c, y, K, s, p, lock):
    """K[s] = f(t, y) from the mesh coefficients at t (:func:`rates_of`), by index;
    returns the branches (W_drive, W_back) of the mesh force there."""
    (wd, wb, _, K[s, 0], K[s, 1], K[s, 2], K[s, 3], K[s, 4], K[s, 5], K[s, 6], K[s, 7],
     K[s, 8], K[s, 9], K[s, 10], K[s, 11]) = rates_of(k, x, c, y, p, lock)
    return wd, wb


@njit(inline="always", **JIT)
def rhs_stage(t, y, K, s, p, km, xs, period, interp, phi_lo, phi_hi, lock):
    """K[s] = f(t, y) (:func:`rates`), by index: a row view K[s] passed to :func:`rhs`
    costs an atomic reference-count increment and decrement per call."""
    (w, K[s, 0], K[s, 1], K[s, 2], K[s, 3], K[s, 4], K[s, 5], K[s, 6], K[s, 7], K[s, 8],
     K[s, 9], K[s, 10], K[s, 11]) = rates(t, y, p, km, xs, period, interp, phi_lo, phi_hi, lock)
    return w


# =========================================================== one Dormand-Prince step
# inlined at Numba IR level into the driver (one call site there): measured 5-9 % faster
# whole runs than a call, bit-identical (issue 14, what-if timing against bench_native)
@njit(inline="always", **JIT)
def dp_step(t, y, h, K, ynew, ytmp, p, km, xs, period, interp, phi_lo, phi_hi, lock,
            rtol, atol, n_active):
    """One DP5(4) step from (t, y) with K[0] = f(t, y) given. Writes the 5th-order
    solution to ``ynew`` and f(t+h, ynew) to K[6] (FSAL); returns the RMS error norm
    sqrt(sum((err_i / sk_i)^2) / n_active), sk_i = atol + rtol max(|y_i|, |ynew_i|)."""
    err, _, _ = dp_step_fsal(t, y, h, K, ynew, ytmp, p, km, xs, period, interp, phi_lo,
                             phi_hi, lock, rtol, atol, n_active)
    return err


@njit(inline="always", **JIT)
def dp_step_fsal(t, y, h, K, ynew, ytmp, p, km, xs, period, interp, phi_lo, phi_hi, lock,
                 rtol, atol, n_active):
    """:func:`dp_step`, returning also the branches (W_drive, W_back) of the mesh force at
    (t + h, ynew) from the FSAL stage: the switch test at the step end reuses them."""
    n = 12  # a compile-time constant: the stage loops unroll and vectorise
    # the mesh coefficients of the stages first: they depend on time alone, and read here
    # (independent chains) their latency overlaps instead of adding to each stage's
    k2, x2, c2 = mesh_coeffs(t + C2 * h, p, km, xs, period, interp, phi_lo, phi_hi)
    k3, x3, c3 = mesh_coeffs(t + C3 * h, p, km, xs, period, interp, phi_lo, phi_hi)
    k4, x4, c4 = mesh_coeffs(t + C4 * h, p, km, xs, period, interp, phi_lo, phi_hi)
    k5, x5, c5 = mesh_coeffs(t + C5 * h, p, km, xs, period, interp, phi_lo, phi_hi)
    k6, x6, c6 = mesh_coeffs(t + h, p, km, xs, period, interp, phi_lo, phi_hi)  # also FSAL's
    for i in range(n):
        ytmp[i] = y[i] + h * A21 * K[0, i]
    stage_of(k2, x2, c2, ytmp, K, 1, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A31 * K[0, i] + A32 * K[1, i])
    stage_of(k3, x3, c3, ytmp, K, 2, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A41 * K[0, i] + A42 * K[1, i] + A43 * K[2, i])
    stage_of(k4, x4, c4, ytmp, K, 3, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A51 * K[0, i] + A52 * K[1, i] + A53 * K[2, i] + A54 * K[3, i])
    stage_of(k5, x5, c5, ytmp, K, 4, p, lock)
    for i in range(n):
        ytmp[i] = y[i] + h * (A61 * K[0, i] + A62 * K[1, i] + A63 * K[2, i] + A64 * K[3, i]
                              + A65 * K[4, i])
    stage_of(k6, x6, c6, ytmp, K, 5, p, lock)
    for i in range(n):
        ynew[i] = y[i] + h * (A71 * K[0, i] + A73 * K[2, i] + A74 * K[3, i] + A75 * K[4, i]
                              + A76 * K[5, i])
    wd7, wb7 = stage_of(k6, x6, c6, ynew, K, 6, p, lock)
    acc = 0.0
    for i in range(n):
        err = h * (E1 * K[0, i] + E3 * K[2, i] + E4 * K[3, i] + E5 * K[4, i] + E6 * K[5, i]
                   + E7 * K[6, i])
        sk = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        acc += (err / sk) ** 2
    return math.sqrt(acc / n_active), wd7, wb7


@njit(**JIT)
def dense(theta, h, y, K, out):
    """Shampine's 4th-order continuous extension: out = y(t + theta h). The stage weights
    b_s(theta) = sum_q P[s][q] theta^(q+1) are formed once, then out = y + h sum_s b_s K_s."""
    t1 = theta
    t2 = t1 * theta
    t3 = t2 * theta
    t4 = t3 * theta
    b0 = h * (P[0][0] * t1 + P[0][1] * t2 + P[0][2] * t3 + P[0][3] * t4)
    b1 = h * (P[1][0] * t1 + P[1][1] * t2 + P[1][2] * t3 + P[1][3] * t4)
    b2 = h * (P[2][0] * t1 + P[2][1] * t2 + P[2][2] * t3 + P[2][3] * t4)
    b3 = h * (P[3][0] * t1 + P[3][1] * t2 + P[3][2] * t3 + P[3][3] * t4)
    b4 = h * (P[4][0] * t1 + P[4][1] * t2 + P[4][2] * t3 + P[4][3] * t4)
    b5 = h * (P[5][0] * t1 + P[5][1] * t2 + P[5][2] * t3 + P[5][3] * t4)
    b6 = h * (P[6][0] * t1 + P[6][1] * t2 + P[6][2] * t3 + P[6][3] * t4)
    for i in range(12):
        out[i] = y[i] + (b0 * K[0, i] + b1 * K[1, i] + b2 * K[2, i] + b3 * K[3, i]
                         + b4 * K[4, i] + b5 * K[5, i] + b6 * K[6, i])


@njit(**JIT)
def initial_step(t, y, f0, ytmp, f1, p, km, xs, period, interp, phi_lo, phi_hi, lock,
                 rtol, atol, n_active, hmax):
    """Hairer's HINIT (DOPRI5): h0 = 0.01 |y|/|f|, one explicit Euler step to estimate the
    second derivative, h = min(100 h0, (0.01 / max(|f'|, |f|))^(1/5), hmax)."""
    dnf = 0.0
    dny = 0.0
    for i in range(y.size):
        sk = atol + rtol * abs(y[i])
        dnf += (f0[i] / sk) ** 2
        dny += (y[i] / sk) ** 2
    dnf /= n_active
    dny /= n_active
    if dnf <= 1e-10 or dny <= 1e-10:
        h = 1e-6
    else:
        h = 0.01 * math.sqrt(dny / dnf)
    h = min(h, hmax)
    for i in range(y.size):
        ytmp[i] = y[i] + h * f0[i]
    rhs(t + h, ytmp, f1, p, km, xs, period, interp, phi_lo, phi_hi, lock)
    der2 = 0.0
    for i in range(y.size):
        sk = atol + rtol * abs(y[i])
        der2 += ((f1[i] - f0[i]) / sk) ** 2
    der2 = math.sqrt(der2 / n_active) / h
    der12 = max(abs(der2), math.sqrt(dnf))
    if der12 <= 1e-15:
        h1 = max(1e-6, h * 1e-3)
    else:
        h1 = (0.01 / der12) ** 0.2
    return min(100.0 * h, h1, hmax)


# ========================================================== output reductions
@njit(**JIT)
def engagement_extremes(share, s1, s2, eps, ppc, ext):
    """ext[0..2, m]: max over the pairs in contact at output phase m / ppc (mesh cycles) of
    the load share s, s sigma1 and s sigma2; ext[3..5, m]: their minima. The output points
    sit at these phases in every cycle, so ``record`` needs no engagement look-ups (the
    same phases as :func:`dytem_fast.kernel.pack.static_maxima`)."""
    npair = int(math.ceil(eps)) + 1
    for m in range(ppc):
        frac = m / ppc
        for r in range(3):
            ext[r, m] = -math.inf
            ext[r + 3, m] = math.inf
        for q in range(npair):
            xi = frac + q
            sq = engagement(xi, share, eps)
            if sq > 0.0:
                a1 = sq * engagement(xi, s1, eps)
                a2 = sq * engagement(xi, s2, eps)
                ext[0, m] = max(ext[0, m], sq)
                ext[1, m] = max(ext[1, m], a1)
                ext[2, m] = max(ext[2, m], a2)
                ext[3, m] = min(ext[3, m], sq)
                ext[4, m] = min(ext[4, m], a1)
                ext[5, m] = min(ext[5, m], a2)


@njit(**JIT)
def accumulate_orders(red, r, ppc, dx, dw):
    """Fold output point ``r`` of the recording window (``ppc`` points per mesh cycle,
    uniform in time) into the discrete Fourier sums at the half orders h/2 of the mesh
    frequency, h = 1 .. (red.size - R_ORD0) // 4: phase theta_h = pi h r / ppc. The DTE
    ``dx`` and mesh force ``dw`` come relative to a constant (which a whole number of
    periods cancels) to keep the sums' round-off small. The harmonics' cos/sin are built by
    rotation from one cos/sin pair (no trig per order); r is reduced modulo the 2-cycle
    period of the half order so the angle stays small."""
    n_h = ((red.size - R_ORD0) % PC_UNIT) // 4
    if n_h <= 0:
        return
    th = math.pi * (r % (2 * ppc)) / ppc
    c1 = math.cos(th)
    s1 = math.sin(th)
    c = c1
    s = s1
    for h in range(n_h):
        o = R_ORD0 + 4 * h
        red[o] += dx * c
        red[o + 1] += dx * s
        red[o + 2] += dw * c
        red[o + 3] += dw * s
        c, s = c * c1 - s * s1, s * c1 + c * s1


@njit(**JIT)
def sample_poincare(red, r, ppc, period, y, p, w):
    """Keep the Poincare sample of output point ``r`` of the recording window when it
    starts an excitation period: r a multiple of ppc x n, n = the table period in whole
    mesh cycles (the hunting period; 1 where the table period is not a whole number of
    cycles). The output points there sit exactly at t0 + q n T_mesh and come from the
    dense output (or a step end), so the samples are the state at those instants.
    Samples go into the ring of the Poincare block (dopri5.PC_UNIT: absent, nothing is
    done), so the block ends with the last ones of the window; its slot 0 counts them."""
    if red.size < R_ORD0 + PC_UNIT:  # no Poincare block: one comparison per output point
        return
    start = R_ORD0 + (red.size - R_ORD0) % PC_UNIT
    cap = (red.size - start - PC_HEAD) // PC_VALUES
    n_per = int(period + 0.5)
    if n_per < 1 or abs(period - n_per) > 1e-9 * period:
        n_per = 1
    stride = ppc * n_per
    if r % stride != 0:
        return
    q = r // stride
    o = start + PC_HEAD + PC_VALUES * (q % cap)
    red[o] = p[P_R1] * y[2] - p[P_R2] * y[4]
    red[o + 1] = p[P_R1] * y[3] - p[P_R2] * y[5]
    red[o + 2] = w
    tq = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
    red[o + 3] = math.nan if p[P_MODEL] == MODEL_DYTE else tq  # DYTE has no shafts
    red[start] = q + 1.0


@njit(**JIT)
def record(j, t, y, p, km, xs, period, interp, phi_lo, phi_hi, share, s1, s2, eps, ext,
           n_pre0, n_rec0, track0, red, hist, prev_reg):
    """Evaluate the outputs at output point ``j`` (time t, state y) and fold them into the
    reductions; write history row ``j - n_rec0`` when a history is kept. Returns the regime.
    ``ext`` holds the extremes of the pairs' load shares at each output phase
    (:func:`engagement_extremes`)."""
    wd, wb, k, x = mesh_force(t, y, p, km, xs, period, interp, phi_lo, phi_hi)
    reg = regime_of(wd, wb)
    w = branch(reg, wd, wb)
    if j < n_rec0:
        if j >= n_pre0:
            red[R_PRE_MAX_W] = max(red[R_PRE_MAX_W], w)
            red[R_PRE_MIN_W] = min(red[R_PRE_MIN_W], w)
            red[R_PRE_N] += 1.0
        return reg
    dyte = p[P_MODEL] == MODEL_DYTE
    qsb = p[P_MODEL] == MODEL_QSB
    dte = p[P_R1] * y[2] - p[P_R2] * y[4]
    y1 = y[8]
    y2 = y[10]
    if dyte:
        fb1 = w
        fb2 = -w
        tq1 = math.nan
        tq2 = math.nan
    else:
        if qsb:  # the static bearing deflections under W (mesh_force)
            y1 = w / p[P_K1]
            y2 = -w / p[P_K2]
            fb1 = w
            fb2 = -w
        else:
            fb1 = p[P_K1] * y[8] + p[P_C1] * y[9]
            fb2 = p[P_K2] * y[10] + p[P_C2] * y[11]
        tq1 = p[P_KT1] * (y[0] - y[2]) + p[P_CT1] * (y[1] - y[3])
        tq2 = p[P_KT2] * (y[4] - y[6]) + p[P_CT2] * (y[5] - y[7])
    phi = p[P_FMESH] * t
    # the largest pair force and root stresses: w times the largest (w >= 0) or the
    # smallest (w < 0) share (and share x stress per unit load) of the pairs in contact
    m = j % ext.shape[1]
    o = 0 if w >= 0.0 else 3
    red[R_MAX_PAIR] = max(red[R_MAX_PAIR], w * ext[o, m])
    red[R_MAX_S1] = max(red[R_MAX_S1], w * ext[o + 1, m])
    red[R_MAX_S2] = max(red[R_MAX_S2], w * ext[o + 2, m])
    if red[R_N] == 0.0:
        red[R_X_REF] = dte
    dx = dte - red[R_X_REF]
    red[R_MAX_W] = max(red[R_MAX_W], w)
    red[R_MIN_W] = min(red[R_MIN_W], w)
    red[R_SUM_W] += w
    red[R_SUM_X] += dx
    red[R_SUM_X2] += dx * dx
    red[R_MAX_X] = max(red[R_MAX_X], dte)
    red[R_MIN_X] = min(red[R_MIN_X], dte)
    if not dyte:
        red[R_MAX_T1] = max(red[R_MAX_T1], abs(tq1))
        red[R_MAX_T2] = max(red[R_MAX_T2], abs(tq2))
    red[R_MAX_FB1] = max(red[R_MAX_FB1], abs(fb1))
    red[R_MAX_FB2] = max(red[R_MAX_FB2], abs(fb2))
    if reg == 2:
        red[R_N_SEP] += 1.0
    elif reg == 3:
        red[R_N_BACK] += 1.0
    if red[R_N] > 0.0 and reg != prev_reg:
        red[R_SWITCHES] += 1.0
    r = j - n_rec0
    accumulate_orders(red, r, ext.shape[1], dx, w - p[P_W0])
    sample_poincare(red, r, ext.shape[1], period, y, p, w)
    red[R_N] += 1.0
    if r < hist.shape[0]:
        xi_t = phi - track0
        st = engagement(xi_t, share, eps)
        hist[r, H_TIME] = t
        hist[r, H_POS] = phi
        hist[r, H_W] = w
        hist[r, H_TOOTH] = w * st
        hist[r, H_S1] = w * st * engagement(xi_t, s1, eps)
        hist[r, H_S2] = w * st * engagement(xi_t, s2, eps)
        hist[r, H_DTE] = dte
        hist[r, H_Y1] = y1
        hist[r, H_Y2] = y2
        hist[r, H_FB1] = fb1
        hist[r, H_FB2] = fb2
        hist[r, H_T1] = tq1
        hist[r, H_T2] = tq2
        hist[r, H_REGIME] = reg
        hist[r, H_KM] = k
        hist[r, H_XS] = x
    return reg


@njit(**JIT)
def reset_reductions(red):
    for i in range(red.size):
        red[i] = 0.0
    red[R_MAX_W] = -math.inf
    red[R_MIN_W] = math.inf
    red[R_MAX_X] = -math.inf
    red[R_MIN_X] = math.inf
    red[R_PRE_MAX_W] = -math.inf
    red[R_PRE_MIN_W] = math.inf
    red[R_MAX_PAIR] = -math.inf
    red[R_MAX_S1] = -math.inf
    red[R_MAX_S2] = -math.inf


@njit(**JIT)
def exit_margin(reg, wd, wb):
    """Signed distance inside regime ``reg`` (>= 0 inside): the event function."""
    if reg == 1:
        return wd
    if reg == 3:
        return -wb
    return min(-wd, wb)


@njit(inline="always", **JIT)
def _bernstein(c0, k0, k1, k2, k3, k4, k5, k6, h):
    """The degree-4 Bernstein coefficients (b0 .. b4) of the dense output of one linear
    functional of the state over theta in [0, 1], c0 + h sum_s b_s(theta) k_s (k_s: the
    functional of stage s; :func:`dense`): the quartic's power coefficients a_i, then
    b_j = sum_{i<=j} C(j, i) / C(4, i) a_i (Farouki and Rajan, Comput. Aided Geom. Des. 4
    (1987) 191-216)."""
    a1 = h * (P[0][0] * k0 + P[1][0] * k1 + P[2][0] * k2 + P[3][0] * k3 + P[4][0] * k4
              + P[5][0] * k5 + P[6][0] * k6)
    a2 = h * (P[0][1] * k0 + P[1][1] * k1 + P[2][1] * k2 + P[3][1] * k3 + P[4][1] * k4
              + P[5][1] * k5 + P[6][1] * k6)
    a3 = h * (P[0][2] * k0 + P[1][2] * k1 + P[2][2] * k2 + P[3][2] * k3 + P[4][2] * k4
              + P[5][2] * k5 + P[6][2] * k6)
    a4 = h * (P[0][3] * k0 + P[1][3] * k1 + P[2][3] * k2 + P[3][3] * k3 + P[4][3] * k4
              + P[5][3] * k5 + P[6][3] * k6)
    b1 = c0 + 0.25 * a1
    b2 = c0 + 0.5 * a1 + a2 / 6.0
    b3 = c0 + 0.75 * a1 + 0.5 * a2 + 0.25 * a3
    b4 = c0 + a1 + a2 + a3 + a4
    return c0, b1, b2, b3, b4


@njit(inline="always", **JIT)
def _poly_range(c0, k0, k1, k2, k3, k4, k5, k6, h):
    """Enclosure [lo, hi] of that dense output over the step: the range of its Bernstein
    coefficients (the polynomial lies in their convex hull)."""
    b0, b1, b2, b3, b4 = _bernstein(c0, k0, k1, k2, k3, k4, k5, k6, h)
    return min(b0, b1, b2, b3, b4), max(b0, b1, b2, b3, b4)


@njit(inline="always", **JIT)
def _table_range(phi_a, phi_b, km, xs, period, interp):
    """(k_lo, k_hi, x_lo, x_hi): the range of the mesh table over mesh positions
    [phi_a, phi_b] (the end values and every sample in between)."""
    k_lo, x_lo = lookup(phi_a, km, xs, period, interp)
    k_hi, x_hi = k_lo, x_lo
    kb, xb = lookup(phi_b, km, xs, period, interp)
    k_lo = min(k_lo, kb)
    k_hi = max(k_hi, kb)
    x_lo = min(x_lo, xb)
    x_hi = max(x_hi, xb)
    n = km.size
    ua = phi_a / period * n
    ub = phi_b / period * n
    # from the sample at or below phi_a: lookup reduces phi by the period first, and far
    # out in time the two roundings may disagree on a sample boundary
    i0 = int(math.floor(ua))
    i1 = int(math.floor(ub))
    if i1 - i0 + 1 >= n:
        i0 = 0
        i1 = n - 1
    for i in range(i0, i1 + 1):
        j = i % n
        k_lo = min(k_lo, km[j])
        k_hi = max(k_hi, km[j])
        x_lo = min(x_lo, xs[j])
        x_hi = max(x_hi, xs[j])
    return k_lo, k_hi, x_lo, x_hi


@njit(inline="always", **JIT)
def free_flight_clear(t, h, y, K, p, km, xs, period, interp, phi_lo, phi_hi):
    """True when the step from (t, y) of length h provably stays in free flight: an
    interval enclosure of W_drive (< 0) and W_back (> 0) over the whole step, from the
    Bernstein range of the dense output of the mesh deflection and its rate and the
    table's range over the step (W = W0 + k (delta - x_s) + c delta', MODEL.md section
    3). Where it holds, in-step probes could find no contact, so they are skipped (the
    results are the same to the bit)."""
    r1 = p[P_R1]
    r2 = p[P_R2]
    # the deflection delta = r1 y2 - r2 y4 + y10 - y8 and its rate (y3, y5, y11, y9), at
    # the step start and for each stage (unrolled: a loop over the stages with the dense
    # coefficients as an array made separated runs 5-8 % slower)
    d0 = r1 * y[2] - r2 * y[4] + y[10] - y[8]
    v0 = r1 * y[3] - r2 * y[5] + y[11] - y[9]
    dk0 = r1 * K[0, 2] - r2 * K[0, 4] + K[0, 10] - K[0, 8]
    dk1 = r1 * K[1, 2] - r2 * K[1, 4] + K[1, 10] - K[1, 8]
    dk2 = r1 * K[2, 2] - r2 * K[2, 4] + K[2, 10] - K[2, 8]
    dk3 = r1 * K[3, 2] - r2 * K[3, 4] + K[3, 10] - K[3, 8]
    dk4 = r1 * K[4, 2] - r2 * K[4, 4] + K[4, 10] - K[4, 8]
    dk5 = r1 * K[5, 2] - r2 * K[5, 4] + K[5, 10] - K[5, 8]
    dk6 = r1 * K[6, 2] - r2 * K[6, 4] + K[6, 10] - K[6, 8]
    d_lo, d_hi = _poly_range(d0, dk0, dk1, dk2, dk3, dk4, dk5, dk6, h)
    vk0 = r1 * K[0, 3] - r2 * K[0, 5] + K[0, 11] - K[0, 9]
    vk1 = r1 * K[1, 3] - r2 * K[1, 5] + K[1, 11] - K[1, 9]
    vk2 = r1 * K[2, 3] - r2 * K[2, 5] + K[2, 11] - K[2, 9]
    vk3 = r1 * K[3, 3] - r2 * K[3, 5] + K[3, 11] - K[3, 9]
    vk4 = r1 * K[4, 3] - r2 * K[4, 5] + K[4, 11] - K[4, 9]
    vk5 = r1 * K[5, 3] - r2 * K[5, 5] + K[5, 11] - K[5, 9]
    vk6 = r1 * K[6, 3] - r2 * K[6, 5] + K[6, 11] - K[6, 9]
    v_lo, v_hi = _poly_range(v0, vk0, vk1, vk2, vk3, vk4, vk5, vk6, h)
    fm = p[P_FMESH]
    phi_a = min(max(fm * t, phi_lo), phi_hi)
    phi_b = min(max(fm * (t + h), phi_lo), phi_hi)
    k_lo, k_hi, x_lo, x_hi = _table_range(phi_a, phi_b, km, xs, period, interp)
    if p[P_METHOD] == METHOD_APPROX:
        k_lo = p[P_KBAR]
        k_hi = k_lo
        c_lo = p[P_CBAR]
        c_hi = c_lo
    elif p[P_CM_CONST] >= 0.0:
        c_lo = p[P_CM_CONST]
        c_hi = c_lo
    else:
        c_lo = p[P_CM_COEF] * math.sqrt(k_lo)
        c_hi = p[P_CM_COEF] * math.sqrt(k_hi)
    if k_lo <= 0.0 or c_lo < 0.0:
        return False
    w0 = p[P_W0]
    # a step this close to a surface is probed: 1e-9 W0, plus the round-off of the probes'
    # own evaluation of delta and delta' from large states (the angles grow with time)
    mag_d = abs(r1 * y[2]) + abs(r2 * y[4]) + abs(y[8]) + abs(y[10]) + (d_hi - d_lo)
    mag_v = abs(r1 * y[3]) + abs(r2 * y[5]) + abs(y[9]) + abs(y[11]) + (v_hi - v_lo)
    tol = 1e-9 * w0 + 1e-14 * (k_hi * mag_d + c_hi * mag_v)
    # W_drive < 0 everywhere: its upper bound (k, c > 0 multiply the upper ends)
    g_hi = d_hi - x_lo
    wd_hi = w0 + g_hi * (k_hi if g_hi > 0.0 else k_lo) + v_hi * (c_hi if v_hi > 0.0 else c_lo)
    if not wd_hi < -tol:
        return False
    # W_back = W_drive + k b > 0 everywhere: its lower bound
    g_lo = d_lo - x_hi + p[P_B]
    wb_lo = w0 + g_lo * (k_lo if g_lo > 0.0 else k_hi) + v_lo * (c_lo if v_lo > 0.0 else c_hi)
    return wb_lo > tol


#: Probes of the dense output inside each step for a regime change that begins and ends
#: within the step: many in free flight (where steps grow long: the motion is smooth and
#: the error estimate small), one in contact (steps are bounded by the mesh oscillation).
#: None in free flight where :func:`free_flight_clear` proves the step stays there.
N_PROBE_FREE = 7
N_PROBE_CONTACT = 1
#: ... and none in contact when the step starts and ends deeper inside the regime than
#: this fraction of W0 (a swing of the mesh force out and back within one accepted step
#: would be far beyond what the error control lets through).
PROBE_SKIP = 0.25


@njit(inline="always", **JIT)
def params_tuple(a):
    """The parameter vector as a tuple of N_PARAMS floats, which the driver passes down in
    place of the array. A tuple is a value: LLVM knows that no store into the stages or
    the state can change it, so the parameters stay in registers across the stages of a
    step. Read from an array, every parameter is reloaded after each store into K or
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


#: the driver's compiled specialisations (:func:`run_point`)
SPEC_ANY, SPEC_DYTEM_STE = 0, 1


# ================================================================== the driver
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
    if spec == SPEC_DYTEM_STE:
        p = params_tuple_dytem_ste(params)
    else:
        p = params_tuple(params)
    n = 12
    K = np.empty((7, n))
    y = np.empty(n)
    ynew = np.empty(n)
    ytmp = np.empty(n)
    f1 = np.empty(n)
    ext = np.empty((6, ppc))
    engagement_extremes(share, s1, s2, eps, ppc, ext)
    reset_reductions(red)
    # states in the error norm: those that move (the others stay exactly at y0)
    n_active = 4 if p[P_MODEL] == MODEL_DYTE else (8 if p[P_MODEL] == MODEL_QSB else 12)
    fm = p[P_FMESH]
    spacing = 1.0 / (ppc * fm)  # s between output points
    n_out = (n_settle + n_record) * ppc
    n_rec0 = n_settle * ppc
    n_pre0 = max(0, n_settle - n_record) * ppc
    track0 = float(n_settle)
    t_end = n_out * spacing  # whole mesh cycles: the run ends one spacing after the last output
    tcycle = 1.0 / fm
    hmin = 1e-12 * tcycle

    # --- breakpoints: the segment [phi_lo, phi_hi] of the table the current step is in
    nbp = bps.size if use_bp else 0
    margin = 1e-6 * period / km.size
    ib = 0
    cyc = 0
    if nbp > 0:
        while ib < nbp and bps[ib] <= 0.0:
            ib += 1
        if ib == nbp:
            ib = 0
            cyc = 1
        prev_abs = bps[nbp - 1] - period if bps[0] > 0.0 else 0.0
        next_abs = cyc * period + bps[ib]
        phi_lo = prev_abs + margin
        phi_hi = next_abs - margin
        t_bp = next_abs / fm
    else:
        next_abs = math.inf
        phi_lo = -math.inf
        phi_hi = math.inf
        t_bp = math.inf

    for i in range(n):
        y[i] = y0[i]
    t = 0.0
    wd, wb, _, _ = mesh_force(t, y, p, km, xs, period, interp, phi_lo, phi_hi)
    lock = regime_of(wd, wb) if (locate == 1 and fixed == 0) else 0
    rhs_stage(t, y, K, 0, p, km, xs, period, interp, phi_lo, phi_hi, lock)
    nfev = 1
    prev_reg = record(0, t, y, p, km, xs, period, interp, phi_lo, phi_hi, share, s1, s2, eps, ext,
                      n_pre0, n_rec0, track0, red, hist, 0)
    j_next = 1
    steps = 0
    rejected = 0
    events = 0
    max_err = 0.0
    status = OK

    h_nom = spacing / max(substeps, 1)
    h = h_nom
    if fixed == 0:
        h = initial_step(t, y, K[0], ytmp, f1, p, km, xs, period, interp, phi_lo, phi_hi,
                         lock, rtol, atol, n_active, hmax)
        nfev += 1
    errold = 1e-4
    last_rejected = False
    g_start = -1.0  # exit margin of the frozen regime at the step start (< 0: unknown)
    wd1 = 0.0  # the mesh force branches at the end of the last accepted step
    wb1 = 0.0
    g_skip = PROBE_SKIP * p[P_W0]

    while t < t_end:
        if steps + rejected >= max_steps:
            status = MAX_STEPS
            break
        if (steps + rejected) % STOP_POLL == 0 and stop[0] != 0:
            status = INTERRUPTED
            break
        t_out = j_next * spacing
        # ---- choose the step
        if fixed == 1:
            h_try = h_nom
            # land exactly on output points: a substep never crosses the next output
            if t + h_try > t_out - 1e-9 * h_nom:
                h_try = t_out - t
        else:
            h_try = min(h, hmax)
        h_unclipped = h_try
        hit_bp = False
        if t + h_try >= t_bp - 1e-9 * h_try:
            h_try = t_bp - t
            hit_bp = True
        hit_end = False
        if not hit_bp and t + h_try >= t_end - 1e-9 * h_try:
            h_try = t_end - t
            hit_end = True
        if h_try < hmin and not hit_bp and not hit_end:
            status = STEP_UNDERFLOW
            break
        err, wd7, wb7 = dp_step_fsal(t, y, h_try, K, ynew, ytmp, p, km, xs, period, interp,
                                     phi_lo, phi_hi, lock, rtol, atol, n_active)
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
            fac11 = err ** EXPO1
            h = h_try / min(1.0 / FAC_MIN, fac11 / SAFE)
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
        if lock != 0:
            # the first point of the step outside the frozen regime: probes of the dense
            # output inside the step (an excursion may begin and end within one step: a
            # back-side impact inside a long free-flight step), then the step end
            if t_new == t + h_try:  # the FSAL stage's time and state: its mesh force
                wd1 = wd7
                wb1 = wb7
            else:  # a step ended on a breakpoint or at the end: t_new may differ by round-off
                wd1, wb1, _, _ = mesh_force(t_new, ynew, p, km, xs, period, interp, phi_lo,
                                            phi_hi)
            reg1 = regime_of(wd1, wb1)
            gb = exit_margin(lock, wd1, wb1)
            tb = 1.0
            ta = 0.0
            ga = 0.0  # exit margin at ta when ta > 0 (the last probe inside)
            if lock == 2:
                if reg1 == 2 and free_flight_clear(t, h_try, y, K, p, km, xs, period, interp,
                                                   phi_lo, phi_hi):
                    n_probe = 0  # provably no contact within the step
                else:
                    n_probe = N_PROBE_FREE
            elif g_start < g_skip or gb < g_skip:
                n_probe = N_PROBE_CONTACT
            else:  # deep inside contact at both ends: no excursion out and back within a step
                n_probe = 0
            for q in range(1, n_probe + 1):
                th = q / (n_probe + 1.0)
                dense(th, h_try, y, K, ytmp)
                wdm, wbm, _, _ = mesh_force(t + th * h_try, ytmp, p, km, xs, period, interp,
                                            phi_lo, phi_hi)
                gm = exit_margin(lock, wdm, wbm)
                if gm < 0.0:
                    tb = th
                    gb = gm
                    reg1 = regime_of(wdm, wbm)
                    break
                ta = th
                ga = gm
            if tb < 1.0 or reg1 != lock:
                wd0, wb0, _, _ = mesh_force(t, y, p, km, xs, period, interp, phi_lo, phi_hi)
                g0 = exit_margin(lock, wd0, wb0)
                tolw = 1e-8 * p[P_W0]
                if g0 < -tolw:
                    # the start already lies outside the frozen regime: re-freeze, retry
                    lock = regime_of(wd0, wb0)
                    g_start = -1.0
                    rhs_stage(t, y, K, 0, p, km, xs, period, interp, phi_lo, phi_hi, lock)
                    nfev += 1
                    rejected += 1
                    continue
                ga = max(ga if ta > 0.0 else g0, 0.0)
                # Illinois iteration for the crossing on the dense output; reg_b is the
                # regime at tb, the first point known to lie outside the frozen regime
                reg_b = reg1
                side = 0
                for _ in range(60):
                    if tb - ta <= 1e-13:
                        break
                    if ga == gb:
                        tm = 0.5 * (ta + tb)
                    else:
                        tm = (ta * gb - tb * ga) / (gb - ga)
                    if tm <= ta or tm >= tb:
                        tm = 0.5 * (ta + tb)
                    dense(tm, h_try, y, K, ytmp)
                    wdm, wbm, _, _ = mesh_force(t + tm * h_try, ytmp, p, km, xs, period, interp,
                                                phi_lo, phi_hi)
                    gm = exit_margin(lock, wdm, wbm)
                    if gm >= 0.0:
                        ta = tm
                        ga = gm
                        if side == 1:
                            gb *= 0.5
                        side = 1
                    else:
                        tb = tm
                        gb = gm
                        reg_b = regime_of(wdm, wbm)
                        if side == -1:
                            ga *= 0.5
                        side = -1
                    if abs(gm) <= 1e-12 * p[P_W0]:
                        break
                theta_end = tb
                new_lock = reg_b
                events += 1
        if theta_end < 1.0:
            t_stop = t + theta_end * h_try
            dense(theta_end, h_try, y, K, ynew)
        else:
            t_stop = t_new
        # ---- outputs strictly inside the step come from the dense output
        tol_out = 1e-9 * spacing
        while j_next < n_out and j_next * spacing < t_stop - tol_out:
            if j_next < n_pre0:  # before the comparison window nothing is recorded
                j_next += 1
                continue
            tj = j_next * spacing
            th = (tj - t) / h_try
            if fixed == 1:
                th = min(th, 1.0)
            dense(th, h_try, y, K, ytmp)
            prev_reg = record(j_next, tj, ytmp, p, km, xs, period, interp, phi_lo, phi_hi,
                              share, s1, s2, eps, ext, n_pre0, n_rec0, track0, red, hist, prev_reg)
            j_next += 1
        # ---- advance
        for i in range(n):
            y[i] = ynew[i]
            if not math.isfinite(y[i]):
                status = NON_FINITE
        if status != OK:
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
                cyc_prev = next_abs
                ib += 1
                if ib == nbp:
                    ib = 0
                    cyc += 1
                next_abs = cyc * period + bps[ib]
                phi_lo = cyc_prev + margin
                phi_hi = next_abs - margin
                t_bp = next_abs / fm
                restart = True
            if lock != 0:
                if hit_bp:  # the new segment's side of the table jump
                    wd1, wb1, _, _ = mesh_force(t, y, p, km, xs, period, interp, phi_lo, phi_hi)
                # else wd1, wb1 are those of this point from the step-end test above
                reg_now = regime_of(wd1, wb1)
                if reg_now != lock:
                    lock = reg_now
                    restart = True
                g_start = exit_margin(lock, wd1, wb1)
        if restart:
            rhs_stage(t, y, K, 0, p, km, xs, period, interp, phi_lo, phi_hi, lock)
            nfev += 1
        else:
            for i in range(n):
                K[0, i] = K[6, i]
        # ---- output at the step end
        if j_next < n_out and abs(j_next * spacing - t) <= tol_out:
            prev_reg = record(j_next, t, y, p, km, xs, period, interp, phi_lo, phi_hi,
                              share, s1, s2, eps, ext, n_pre0, n_rec0, track0, red, hist, prev_reg)
            j_next += 1
        # ---- next step size
        if fixed == 0:
            fac11 = err ** EXPO1
            fac = fac11 / errold ** BETA
            fac = max(1.0 / FAC_MAX, min(1.0 / FAC_MIN, fac / SAFE))
            h_new = h_try / fac
            if last_rejected:
                h_new = min(h_new, h_try)
            if (hit_bp or hit_end or theta_end < 1.0) and not last_rejected:
                h_new = max(h_new, h_unclipped)
            h = min(h_new, hmax)
            errold = max(err, 1e-4)
            last_rejected = False

    red[R_STEPS] = steps
    red[R_REJECTED] = rejected
    red[R_NFEV] = nfev
    red[R_MAX_ERR] = max_err
    red[R_EVENTS] = events
    red[R_T_END] = t
    for i in range(n):
        red[R_Y_END + i] = y[i]
    return status


# ============================================================ sweep drivers
@njit(inline="always", **JIT_ALLOC)
def block_point(i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                hmax_cycles):
    """Grid point i's inputs for :func:`run_point_as`: writes its parameter row into ``p``
    (variant row with P_FMESH = fmesh[i]); returns (km, xs, period, interp, bps, share,
    s1, s2, eps, y0, hmax) as views of the concatenated tables."""
    v = variant[i]
    for r in range(N_PARAMS):
        p[r] = vparams[v, r]
    p[P_FMESH] = fmesh[i]
    tb = vtable_id[v]
    o = tab_off[tb]
    nt = tab_n[tb]
    bo = bp_off[tb]
    eo = eng_off[tb]
    ne = eng_n[tb]
    return (km_all[o:o + nt], xs_all[o:o + nt], periods[tb], interps[tb],
            bp_all[bo:bo + bp_n[tb]], eng_all[0, eo:eo + ne], eng_all[1, eo:eo + ne],
            eng_all[2, eo:eo + ne], eps_all[tb], vy0s[v], hmax_cycles / fmesh[i])


@njit(inline="always", **JIT_ALLOC)
def store_row(red, red_out, i):
    for r in range(red.size):
        red_out[i, r] = red[r]


@njit(**JIT_ALLOC)
def run_block_dytem_ste(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                        periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                        n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                        locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where every point has the full model and the STE method."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_dytem_ste(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


@njit(**JIT_ALLOC)
def run_block_any(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                  periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                  n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                  locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where no point has both the full model and the STE method."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_any(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


@njit(**JIT_ALLOC)
def run_block_mixed(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
                    periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
                    n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
                    locate, use_bp, red_out, status_out, stop):
    """:func:`run_block` where the points need both drivers."""
    nh = np.empty((0, N_HIST))
    p = np.empty(N_PARAMS)
    # this thread's own: the kernel updates it at every output point, and rows of red_out
    # next to each other may be another thread's (false sharing)
    red = np.empty(red_out.shape[1])
    for q in range(points.size):
        i = points[q]
        km, xs, period, interp, bps, share, s1, s2, eps, y0, hmax = block_point(
            i, p, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
            periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
            hmax_cycles)
        status_out[i] = run_point_jit(p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax,
                              max_steps, locate, use_bp, red, nh, stop)
        store_row(red, red_out, i)


_BLOCK_DRIVERS = {"dytem_ste": run_block_dytem_ste, "any": run_block_any,
                  "mixed": run_block_mixed}


def run_block(points, variant, fmesh, vparams, vy0s, vtable_id, km_all, xs_all, tab_off, tab_n,
              periods, interps, bp_all, bp_off, bp_n, eng_all, eng_off, eng_n, eps_all,
              n_settle, n_record, ppc, fixed, substeps, rtol, atol, hmax_cycles, max_steps,
              locate, use_bp, red_out, status_out, stop):
    """Run the grid points listed in ``points`` one after the other (GIL released).

    Point i is system variant ``v = variant[i]`` at mesh frequency ``fmesh[i]``: parameter
    row ``vparams[v]`` with P_FMESH = fmesh[i], initial state ``vy0s[v]``, mesh table
    ``vtable_id[v]`` (tables concatenated in ``*_all`` with offsets and sizes). Each point
    writes only its own rows of ``red_out`` and ``status_out``: threads running disjoint
    blocks never share an output element, so results do not depend on the thread count
    or on the blocking.

    Picks the block driver that compiles only the point drivers its points need, and
    passes the tables read-only (the types :func:`run_point` passes; see the comment
    there).
    """
    used = np.asarray(vparams)[np.unique(np.asarray(variant)[np.asarray(points)])]
    special = (used[:, P_MODEL] == MODEL_DYTEM) & (used[:, P_METHOD] == METHOD_STE)
    kind = "dytem_ste" if special.all() else ("any" if not special.any() else "mixed")
    _BLOCK_DRIVERS[kind](
        points, variant, fmesh, vparams, vy0s, vtable_id, readonly(km_all), readonly(xs_all),
        tab_off, tab_n, periods, interps, readonly(bp_all), bp_off, bp_n, readonly(eng_all),
        eng_off, eng_n, eps_all, int(n_settle), int(n_record), int(ppc), int(fixed),
        int(substeps), float(rtol), float(atol), float(hmax_cycles), int(max_steps),
        int(locate), int(use_bp), red_out, status_out, stop)
