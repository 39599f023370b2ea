"""The Dormand-Prince 5(4) tableau, the jitted step and dense output, and the order of
convergence of the fixed-step driver on the gear model.

Independent references: the exact rationals of Dormand & Prince (1980) and Shampine
(1986) via the Runge-Kutta order conditions, scipy's RK45 tableau and ``rk_step``, and
the matrix exponential of the linearised gear model written from MODEL.md (conftest).
"""

from __future__ import annotations

import math
from fractions import Fraction as F

import numpy as np
import pytest
from scipy.integrate._ivp.rk import RK45, rk_step
from scipy.linalg import expm

from dytem_fast import simulate
from dytem_fast.kernel import rhs as KR, step as KS
from dytem_fast.kernel import tableau
from dytem_fast.kernel.pack import params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable

T = tableau.as_arrays()
A, B, C, E, P = T["A"], T["B"], T["C"], T["E"], T["P"]

# Exact 5th-order weights and the 4th-order embedded weights of Dormand & Prince (1980).
B5 = [F(35, 384), F(0), F(500, 1113), F(125, 192), F(-2187, 6784), F(11, 84), F(0)]
B4 = [F(5179, 57600), F(0), F(7571, 16695), F(393, 640), F(-92097, 339200), F(187, 2100),
      F(1, 40)]
C_EXACT = [F(0), F(1, 5), F(3, 10), F(4, 5), F(8, 9), F(1), F(1)]


# ============================================================ the coefficients
def test_consistency_and_fsal():
    # rows of A sum to C, B sums to 1, E sums to 0: exact in rationals, so only float
    # rounding of ~10 terms of size <= 12 remains (1e-14 absolute).
    assert np.allclose(A.sum(axis=1), C, rtol=0, atol=1e-14)
    assert abs(B.sum() - 1.0) < 1e-15
    assert abs(E.sum()) < 1e-15
    # FSAL: the 7th stage is evaluated at the propagated solution, bit for bit.
    assert C[6] == 1.0
    assert np.array_equal(A[6, :6], B[:6]) and B[6] == 0.0
    assert np.all(np.triu(A) == 0.0)  # explicit
    tableau.check()  # the package's own check must agree


def test_against_exact_rationals():
    # every coefficient is the float nearest to the published rational (1 ulp slack)
    for got, want in zip(B, B5):
        assert got == pytest.approx(float(want), rel=2e-16, abs=1e-300)
    for got, want in zip(C, C_EXACT):
        assert got == float(want)
    for got, b5, b4 in zip(E, B5, B4):
        assert got == pytest.approx(float(b5 - b4), rel=4e-16, abs=1e-300)


def _elementary_weights(b, a, c):
    """sum b*Phi(tree) for the 17 trees of order <= 5 with their 1/gamma, in order."""
    c2, c3, c4 = c * c, c ** 3, c ** 4
    ac, ac2, ac3 = a @ c, a @ c2, a @ c3
    aac = a @ ac
    return [
        (b.sum(), 1), (b @ c, 1 / 2),  # orders 1, 2
        (b @ c2, 1 / 3), (b @ ac, 1 / 6),  # order 3
        (b @ c3, 1 / 4), (b @ (c * ac), 1 / 8), (b @ ac2, 1 / 12), (b @ aac, 1 / 24),  # 4
        (b @ c4, 1 / 5), (b @ (c2 * ac), 1 / 10), (b @ (ac * ac), 1 / 20),  # order 5
        (b @ (c * ac2), 1 / 15), (b @ ac3, 1 / 20), (b @ (c * aac), 1 / 30),
        (b @ (a @ (c * ac)), 1 / 40), (b @ (a @ ac2), 1 / 60), (b @ (a @ aac), 1 / 120),
    ]


def test_order_conditions():
    # B: all 17 conditions of order <= 5; B - E (the embedded weights): the 8 of order <= 4
    # and not all of order 5 (otherwise the error estimate would vanish). Tolerance 1e-14:
    # float rounding of sums of ~50 products of size <= 12.
    for got, want in _elementary_weights(B, A, C):
        assert got == pytest.approx(want, abs=1e-14)
    low = _elementary_weights(B - E, A, C)
    for got, want in low[:8]:
        assert got == pytest.approx(want, abs=1e-14)
    assert max(abs(g - w) for g, w in low[8:]) > 1e-4


@pytest.mark.parametrize("theta", [0.0, 0.1, 0.37, 0.5, 0.81, 1.0])
def test_dense_output_conditions(theta):
    # Shampine's continuous extension b(theta)_s = sum_q P[s, q] theta^(q+1) is of order 4:
    # the 8 conditions of order <= 4 hold with theta^k / gamma on the right.
    bt = P @ theta ** np.arange(1, 5)
    order = [1, 2, 3, 3, 4, 4, 4, 4]
    for (got, want), q in zip(_elementary_weights(bt, A, C)[:8], order):
        assert got == pytest.approx(want * theta ** q, abs=1e-13)
    if theta == 1.0:  # the extension ends on the step result
        assert np.allclose(bt, B, rtol=0, atol=1e-14)


def test_matches_scipy_rk45():
    # same published numbers: equal to a few ulps (scipy stores E with the opposite sign)
    assert np.allclose(A[:6, :5], RK45.A, rtol=1e-15, atol=0)
    assert np.all(A[:6, 5:] == 0)
    assert np.allclose(B[:6], RK45.B, rtol=1e-15, atol=0)
    assert np.allclose(C[:6], RK45.C, rtol=1e-15, atol=0)
    assert np.allclose(E, -RK45.E, rtol=1e-15, atol=0)
    assert np.allclose(P, RK45.P, rtol=1e-15, atol=0)
    assert RK45.order == tableau.ORDER and RK45.error_estimator_order == tableau.ERROR_ORDER


# ============================================= the jitted step on the gear right-hand side
@pytest.fixture(scope="module")
def linear_step(presets, Ref):
    """System C with constant stiffness and constant STE, locked in contact (lock=1): the
    kernel's right-hand side is then the affine ODE y' = J (y - y_eq), whose exact flow is
    y_eq + expm(J h)(y0 - y_eq), with J from the reference matrices (MODEL.md eq. 1-6)."""
    s = presets["C"]
    k = s.mesh.mean_stiffness
    sysl = s.with_mesh(MeshTable.sinusoid(k, s.static_load, samples=16))
    rpm = 6000.0
    ref = Ref(sysl, rpm)
    M, Kmat, Cmat, _ = ref.matrices(k)
    Minv = np.linalg.inv(M)
    J = np.zeros((12, 12))
    for i in range(6):
        J[2 * i, 2 * i + 1] = 1.0
        for j in range(6):
            J[2 * i + 1, 2 * j] = -(Minv @ Kmat)[i, j]
            J[2 * i + 1, 2 * j + 1] = -(Minv @ Cmat)[i, j]
    y_eq = ref.initial_state()
    assert np.max(np.abs(ref.rhs(0.0, y_eq))) < 1e-9  # it is the equilibrium
    # a perturbation of every state, of the size of a mesh-frequency vibration
    rng = np.random.default_rng(1)
    scale = np.array([1e-4, 1.0, 1e-4, 1.0, 1e-4, 1.0, 1e-4, 1.0, 1e-6, 0.05, 1e-6, 0.05])
    y0 = y_eq + scale * rng.uniform(-1, 1, 12)
    p = params_vector(sysl, rpm, Settings())
    km, xs, period, interp, *_ = table_arrays(sysl.mesh)
    return dict(J=J, y_eq=y_eq, y0=y0, scale=scale, p=p, km=km, xs=xs, period=period,
                interp=interp, wmax=float(np.max(np.abs(np.linalg.eigvals(J)))), ref=ref)


def _kernel_step(d, h, rtol=1e-13, atol=1.0):
    Ks = np.zeros((7, 12))
    ynew, ytmp = np.zeros(12), np.zeros(12)
    args = (d["p"], (d["km"], d["xs"], d["period"], d["interp"], -math.inf, math.inf), 1)
    KR.rhs(0.0, d["y0"], Ks[0], *args)
    err = KS.dp_step(0.0, d["y0"], h, Ks, ynew, ytmp, *args, rtol, atol, 12)
    return ynew, Ks, err


def _exact(d, h):
    return d["y_eq"] + expm(d["J"] * h) @ (d["y0"] - d["y_eq"])


def test_kernel_rhs_is_the_linear_model(linear_step):
    # the kernel's rhs (lock=1) equals J (y - y_eq) of the hand-written matrices; relative
    # to the largest term (k_m delta / m ~ 1e3 m/s^2 ...) the difference is round-off.
    d = linear_step
    dy = np.zeros(12)
    KR.rhs(0.0, d["y0"], dy, d["p"], (d["km"], d["xs"], d["period"], d["interp"], -math.inf,
                                      math.inf), 1)
    want = d["J"] @ (d["y0"] - d["y_eq"])
    assert np.allclose(dy, want, rtol=1e-9, atol=1e-9 * np.max(np.abs(want)))


def test_dp_step_and_dense_against_scipy(linear_step):
    # one step of the jitted dp_step vs scipy's rk_step (same tableau, same function):
    # stages, new state, error vector and the dense output agree to round-off (1e-12 of
    # the state scale; the states are O(1e-2) rad with perturbations of 1e-4 rad).
    d = linear_step
    h = 0.2 / d["wmax"]
    ynew, Ks, err = _kernel_step(d, h)

    def fun(t, y):
        return d["J"] @ (y - d["y_eq"])

    Ksp = np.zeros((7, 12))
    y_sp, f_sp = rk_step(fun, 0.0, d["y0"], fun(0.0, d["y0"]), h, RK45.A, RK45.B, RK45.C, Ksp)
    sc = d["scale"]
    assert np.all(np.abs(ynew - y_sp) <= 1e-12 * sc)
    assert np.allclose(Ks, Ksp, rtol=1e-9, atol=1e-9 * np.abs(Ksp).max(axis=0))
    # error norm with atol = 1, rtol ~ 0: the RMS of the error vector h K^T E
    err_sp = np.sqrt(np.mean((h * Ksp.T @ RK45.E) ** 2))
    assert err == pytest.approx(err_sp, rel=1e-6)
    # dense output: kernel `dense` vs scipy's RkDenseOutput polynomial
    out = np.zeros(12)
    Q = Ksp.T @ RK45.P
    for theta in (0.0, 0.25, 0.5, 0.9, 1.0):
        KS.dense(theta, h, d["y0"], Ks, out)
        want = d["y0"] + h * Q @ (theta ** np.arange(1, 5))
        assert np.all(np.abs(out - want) <= 1e-12 * sc), theta
    KS.dense(0.0, h, d["y0"], Ks, out)
    assert np.array_equal(out, d["y0"])
    KS.dense(1.0, h, d["y0"], Ks, out)  # theta = 1 is the step result
    assert np.all(np.abs(out - ynew) <= 1e-13 * sc)


def test_dp_step_local_order(linear_step):
    # Local errors against the exact flow, h = 0.4/w_max halved 3 times: the 5th-order
    # solution has local error O(h^6), the embedded estimate O(h^5), the dense output
    # at theta = 0.5 O(h^5). Slopes from a least-squares fit, accepted within +-0.5
    # (pre-asymptotic at the largest h, where h w_max = 0.4).
    d = linear_step
    sc = d["scale"]
    hs = 0.4 / d["wmax"] / 2.0 ** np.arange(4)
    e_sol, e_est, e_dense = [], [], []
    out = np.zeros(12)
    for h in hs:
        ynew, Ks, err = _kernel_step(d, h, rtol=1e-13, atol=1.0)
        e_sol.append(np.max(np.abs(ynew - _exact(d, h)) / sc))
        e_est.append(err)
        KS.dense(0.5, h, d["y0"], Ks, out)
        e_dense.append(np.max(np.abs(out - _exact(d, 0.5 * h)) / sc))
    slope = lambda e: np.polyfit(np.log(hs), np.log(e), 1)[0]  # noqa: E731
    print("local slopes (solution, estimate, dense):", slope(e_sol), slope(e_est), slope(e_dense))
    assert 5.5 <= slope(e_sol) <= 6.6, e_sol
    assert 4.5 <= slope(e_est) <= 5.6, e_est
    assert 4.5 <= slope(e_dense) <= 5.6, e_dense
    # and the error estimate is of the size of the true error of the 4th-order solution
    # (it *is* that error up to O(h^6)): checked at the smallest h within 10 %.
    h = hs[-1]
    ynew, Ks, err = _kernel_step(d, h)
    y4 = ynew - h * Ks.T @ E
    true4 = np.sqrt(np.mean((y4 - _exact(d, h)) ** 2))
    assert err == pytest.approx(true4, rel=0.1)


# ============================================ global order of the fixed-step driver
def test_fixed_solver_order_of_convergence(presets):
    """Global order of the fixed driver on the smooth linear gear model.

    System C, constant stiffness, harmonic STE of 0.02 W0/k (no separation), 6000 rpm.
    The STE table has 40 samples per cycle with linear interpolation, i.e. kinks every
    1/40 cycle; with 20 output points per cycle and substeps >= 2 every kink is a step
    boundary, so the right-hand side is smooth (linear in t) inside every step and the
    method keeps its order. (With a fine table and steps longer than the sample spacing,
    the interpolation kinks inside steps would cap the order.) Error: max |W - W_ref| over
    3 recorded cycles, against substeps = 256 (its own error is ~(16/256)^5 smaller).
    Expected slope 5; accepted 4.5-5.6. The errors at substeps 16 (~7e-13 W0) are still
    above round-off (~1e-14 W0).
    """
    s = presets["C"]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    sysl = s.with_mesh(MeshTable.sinusoid(k, w0, te_amplitude=0.02 * w0 / k, samples=40))
    # rtol ~ 0, atol = 1: the reported error estimate is then the plain RMS of the
    # embedded error vector (with a relative scale, the maximum over steps would pick
    # steps where a state crosses zero, and scale as h^4).
    kw = dict(solver="fixed", settle_cycles=2, record_cycles=3, points_per_cycle=20,
              rtol=1e-13, atol=1.0)
    ref = simulate(sysl, 6000.0, substeps=256, **kw)
    assert ref.metrics["min_mesh_force"] > 0.9 * w0  # linear: contact throughout
    subs = np.array([2, 4, 8, 16])
    errs, ests = [], []
    for n in subs:
        r = simulate(sysl, 6000.0, substeps=int(n), **kw)
        errs.append(np.max(np.abs(r.history.mesh_force.to_numpy()
                                  - ref.history.mesh_force.to_numpy())) / w0)
        ests.append(r.metrics["max_error_estimate"])
    slope = np.polyfit(np.log(1.0 / subs), np.log(errs), 1)[0]
    slope_est = np.polyfit(np.log(1.0 / subs), np.log(ests), 1)[0]
    print("fixed-step global errors / W0:", errs, "slope", slope)
    print("max error estimates:", ests, "slope", slope_est)
    assert 4.5 <= slope <= 5.6, errs
    assert 4.5 <= slope_est <= 5.6, ests
    assert errs[0] < 1e-6  # and the absolute level is that of a 5th-order method
