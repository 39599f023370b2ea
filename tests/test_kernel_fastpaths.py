"""The kernel's fast paths compute exactly what the plain formulation computes (issue 14).

The stepper reads the parameters from a tuple (:func:`dopri5.params_tuple`) and forms the
mesh coefficients of all stages before the stages (:func:`dopri5.mesh_coeffs`); the
reference here is one Dormand-Prince step assembled in Python from the kernel's plain
right-hand side (:func:`dopri5.rhs`, which reads the table at each stage's own time) and
the tableau, in the same order of operations: the two must agree to the bit, for each
model, method and regime lock, with the breakpoint clamp active or not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast.kernel import dopri5 as K
from dytem_fast.kernel.pack import Settings, initial_state, params_vector, table_arrays


def test_params_tuple_is_the_vector():
    a = np.arange(K.N_PARAMS, dtype=float) * 1.5 - 3.0
    t = K.params_tuple(a)
    assert len(t) == K.N_PARAMS
    assert list(t) == list(a)


def _reference_step(t, y, h, k0, args, rtol, atol, n_active):
    """One DP5(4) step from the plain rhs at every stage (the kernel's operation order)."""
    st = [k0]

    def f(ts, ys):
        dy = np.empty(12)
        K.rhs(ts, ys, dy, *args)
        return dy

    rows = [(K.C2, (K.A21,)), (K.C3, (K.A31, K.A32)), (K.C4, (K.A41, K.A42, K.A43)),
            (K.C5, (K.A51, K.A52, K.A53, K.A54)), (1.0, (K.A61, K.A62, K.A63, K.A64, K.A65))]
    for c, a in rows:
        if len(a) == 1:
            ys = y + h * a[0] * st[0]
        else:
            acc = a[0] * st[0]
            for j in range(1, len(a)):
                acc = acc + a[j] * st[j]
            ys = y + h * acc
        st.append(f(t + c * h if c != 1.0 else t + h, ys))
    ynew = y + h * (K.A71 * st[0] + K.A73 * st[2] + K.A74 * st[3] + K.A75 * st[4]
                    + K.A76 * st[5])
    st.append(f(t + h, ynew))
    acc = 0.0
    for i in range(12):
        err = h * (K.E1 * st[0][i] + K.E3 * st[2][i] + K.E4 * st[3][i] + K.E5 * st[4][i]
                   + K.E6 * st[5][i] + K.E7 * st[6][i])
        sk = atol + rtol * max(abs(y[i]), abs(ynew[i]))
        acc += (err / sk) ** 2
    return ynew, np.array(st), math.sqrt(acc / n_active)


@pytest.mark.parametrize("name,model,method", [("A", "dytem", "ste"), ("C", "dytem", "ste"),
                                               ("C", "dyte", "ste"), ("A", "dytem-qs", "ste"),
                                               ("E", "dytem", "approximate")])
@pytest.mark.parametrize("lock", [0, 1])
@pytest.mark.parametrize("clamped", [False, True])
def test_dp_step_equals_plain_stages(presets, name, model, method, lock, clamped):
    s = presets[name]
    st = Settings(model=model, method=method)
    p = params_vector(s, 9000.0, st)
    y = initial_state(s, st)
    rng = np.random.default_rng(7)
    y = y + np.abs(y).max() * 1e-4 * rng.uniform(-1, 1, 12)
    km, xs, period, interp, bps, *_ = table_arrays(s.mesh)
    fm = p[K.P_FMESH]
    t = 0.3137 / fm
    h = 0.05 / fm
    if clamped:  # a segment that the step's later stages run past: the clamp is active
        lo, hi = 0.30 - 1e-3, 0.3137 + 0.02
    else:
        lo, hi = -math.inf, math.inf
    args = (p, km, xs, period, interp, lo, hi, lock)
    Ks = np.zeros((7, 12))
    K.rhs(t, y, Ks[0], *args)
    ynew, ytmp = np.empty(12), np.empty(12)
    n_active = 8 if model == "dytem-qs" else (4 if model == "dyte" else 12)
    err = K.dp_step(t, y, h, Ks, ynew, ytmp, *args, 1e-6, 1e-12, n_active)
    want_y, want_k, want_err = _reference_step(t, y, h, Ks[0].copy(), args, 1e-6, 1e-12,
                                               n_active)
    assert np.array_equal(ynew, want_y)
    assert np.array_equal(Ks, want_k)
    assert err == want_err
    # the same step with the tuple of parameters the driver passes
    Kt = np.zeros((7, 12))
    Kt[0] = Ks[0]
    ynew_t = np.empty(12)
    err_t = K.dp_step(t, y, h, Kt, ynew_t, ytmp, K.params_tuple(p), *args[1:], 1e-6, 1e-12,
                      n_active)
    assert np.array_equal(ynew_t, want_y) and np.array_equal(Kt, want_k) and err_t == want_err


def test_fsal_force_is_the_step_end_force(presets):
    """dp_step_fsal's (W_drive, W_back) are mesh_force at (t + h, ynew): the switch test
    at the step end reuses them in place of a new evaluation."""
    s = presets["A"]
    st = Settings()
    p = params_vector(s, 10000.0, st)
    km, xs, period, interp, *_ = table_arrays(s.mesh)
    fm = p[K.P_FMESH]
    y = initial_state(s, st)
    y[3] += 2.0  # moving
    for lock in (0, 1, 2):
        for t, h, lo, hi in ((0.31 / fm, 0.004 / fm, -math.inf, math.inf),
                             (0.31 / fm, 0.05 / fm, 0.30, 0.33)):  # the step end clamped
            Ks = np.zeros((7, 12))
            K.rhs(t, y, Ks[0], p, km, xs, period, interp, lo, hi, lock)
            ynew, ytmp = np.empty(12), np.empty(12)
            err, wd, wb = K.dp_step_fsal(t, y, h, Ks, ynew, ytmp, p, km, xs, period, interp,
                                         lo, hi, lock, 1e-6, 1e-12, 12)
            wd1, wb1, _, _ = K.mesh_force(t + h, ynew, p, km, xs, period, interp, lo, hi)
            assert (wd, wb) == (wd1, wb1)
            assert err == K.dp_step(t, y, h, Ks, ynew.copy(), ytmp, p, km, xs, period, interp,
                                    lo, hi, lock, 1e-6, 1e-12, 12)


@pytest.mark.parametrize("name,rpm", [("A", 10000.0), ("C", 9000.0), ("E", 12500.0)])
@pytest.mark.parametrize("locate,use_bp", [(1, 1), (0, 0)])
def test_specialised_driver_equals_the_general_one(presets, name, rpm, locate, use_bp):
    """The driver compiled for the full model and the STE method (SPEC_DYTEM_STE, which
    run_point picks for them) gives the general driver's results to the bit."""
    s = presets[name]
    st = Settings(settle_cycles=6, record_cycles=3)
    p = params_vector(s, rpm, st)
    y0 = initial_state(s, st)
    km, xs, period, interp, bps, share, s1, s2, eps = table_arrays(s.mesh)
    out = {}
    for spec in (K.SPEC_ANY, K.SPEC_DYTEM_STE):
        red = np.zeros(st.reduction_size)
        hist = np.zeros((150, K.N_HIST))
        status = K.run_point_as(spec, p, km, xs, period, interp, bps, share, s1, s2, eps, y0,
                                6, 3, 50, 0, 8, 1e-6, 1e-12, 0.25 / p[K.P_FMESH], 10**6,
                                locate, use_bp, red, hist, K.NO_STOP)
        out[spec] = (status, red, hist)
    (s0, r0, h0), (s1_, r1, h1) = out[K.SPEC_ANY], out[K.SPEC_DYTEM_STE]
    assert s0 == s1_ == K.OK
    assert r0[K.R_STEPS] > 0
    assert np.array_equal(r0, r1) and np.array_equal(h0, h1)
    # run_point's choice for these parameters
    red = np.zeros(st.reduction_size)
    hist = np.zeros((150, K.N_HIST))
    K.run_point(p, km, xs, period, interp, bps, share, s1, s2, eps, y0, 6, 3, 50, 0, 8, 1e-6,
                1e-12, 0.25 / p[K.P_FMESH], 10**6, locate, use_bp, red, hist, K.NO_STOP)
    assert np.array_equal(red, r1) and np.array_equal(hist, h1)
