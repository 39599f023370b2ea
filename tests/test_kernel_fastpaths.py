"""The kernel's fast paths compute exactly what the plain formulation computes (issue 14).

The stepper reads the parameters from a tuple (:func:`driver.params_tuple`) and forms the
mesh coefficients of all stages before the stages (:func:`rhs.mesh_coeffs`); the
reference here is one Dormand-Prince step assembled in Python from the kernel's plain
right-hand side (:func:`rhs.rhs`, which reads the table at each stage's own time) and
the tableau, in the same order of operations: the two must agree to the bit, for each
model, method and regime lock, with the breakpoint clamp active or not.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast.kernel import driver, layout as L, rhs, step
from dytem_fast.kernel import step as KS  # the tableau's coefficients (A21, ..., E7)
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from kernel_point import Point


def test_params_tuple_is_the_vector():
    a = np.arange(L.N_PARAMS, dtype=float) * 1.5 - 3.0
    t = driver.params_tuple(a)
    assert len(t) == L.N_PARAMS
    assert list(t) == list(a)


def _reference_step(t, y, h, k0, args, rtol, atol, n_active):
    """One DP5(4) step from the plain rhs at every stage (the kernel's operation order)."""
    st = [k0]

    def f(ts, ys):
        dy = np.empty(12)
        rhs.rhs(ts, ys, dy, *args)
        return dy

    rows = [(KS.C2, (KS.A21,)), (KS.C3, (KS.A31, KS.A32)), (KS.C4, (KS.A41, KS.A42, KS.A43)),
            (KS.C5, (KS.A51, KS.A52, KS.A53, KS.A54)), (1.0, (KS.A61, KS.A62, KS.A63, KS.A64, KS.A65))]
    for c, a in rows:
        if len(a) == 1:
            ys = y + h * a[0] * st[0]
        else:
            acc = a[0] * st[0]
            for j in range(1, len(a)):
                acc = acc + a[j] * st[j]
            ys = y + h * acc
        st.append(f(t + c * h if c != 1.0 else t + h, ys))
    ynew = y + h * (KS.A71 * st[0] + KS.A73 * st[2] + KS.A74 * st[3] + KS.A75 * st[4]
                    + KS.A76 * st[5])
    st.append(f(t + h, ynew))
    acc = 0.0
    for i in range(12):
        err = h * (KS.E1 * st[0][i] + KS.E3 * st[2][i] + KS.E4 * st[3][i] + KS.E5 * st[4][i]
                   + KS.E6 * st[5][i] + KS.E7 * st[6][i])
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
    tables = table_arrays(s.mesh)
    fm = p[L.P_FMESH]
    t = 0.3137 / fm
    h = 0.05 / fm
    if clamped:  # a segment that the step's later stages run past: the clamp is active
        lo, hi = 0.30 - 1e-3, 0.3137 + 0.02
    else:
        lo, hi = -math.inf, math.inf
    args = (p, tables.mesh(lo, hi), lock)
    Ks = np.zeros((7, 12))
    rhs.rhs(t, y, Ks[0], *args)
    ynew, ytmp = np.empty(12), np.empty(12)
    n_active = 8 if model == "dytem-qs" else (4 if model == "dyte" else 12)
    err = step.dp_step(t, y, h, Ks, ynew, ytmp, *args, 1e-6, 1e-12, n_active)
    want_y, want_k, want_err = _reference_step(t, y, h, Ks[0].copy(), args, 1e-6, 1e-12,
                                               n_active)
    assert np.array_equal(ynew, want_y)
    assert np.array_equal(Ks, want_k)
    assert err == want_err
    # the same step with the tuple of parameters the driver passes
    Kt = np.zeros((7, 12))
    Kt[0] = Ks[0]
    ynew_t = np.empty(12)
    err_t = step.dp_step(t, y, h, Kt, ynew_t, ytmp, driver.params_tuple(p), *args[1:], 1e-6,
                         1e-12, n_active)
    assert np.array_equal(ynew_t, want_y) and np.array_equal(Kt, want_k) and err_t == want_err


def test_fsal_force_is_the_step_end_force(presets):
    """dp_step_fsal's (W_drive, W_back) are mesh_force at (t + h, ynew): the switch test
    at the step end reuses them in place of a new evaluation; its (k, x_s) are the table
    there, which the free-flight enclosure reuses. In every frozen regime, free flight
    (lock 2: the stages skip the table) included."""
    s = presets["A"]
    st = Settings()
    p = params_vector(s, 10000.0, st)
    tables = table_arrays(s.mesh)
    fm = p[L.P_FMESH]
    y = initial_state(s, st)
    y[3] += 2.0  # moving
    for lock in (0, 1, 2):
        for t, h, lo, hi in ((0.31 / fm, 0.004 / fm, -math.inf, math.inf),
                             (0.31 / fm, 0.05 / fm, 0.30, 0.33)):  # the step end clamped
            mesh = tables.mesh(lo, hi)
            Ks = np.zeros((7, 12))
            rhs.rhs(t, y, Ks[0], p, mesh, lock)
            ynew, ytmp = np.empty(12), np.empty(12)
            err, wd, wb, k, x = step.dp_step_fsal(t, y, h, Ks, ynew, ytmp, p, mesh, lock,
                                                  1e-6, 1e-12, 12)
            wd1, wb1, k1, x1 = rhs.mesh_force(t + h, ynew, p, mesh)
            assert (wd, wb) == (wd1, wb1)
            assert (k, x) == (k1, x1)  # the table there: the free-flight enclosure's
            assert err == step.dp_step(t, y, h, Ks, ynew.copy(), ytmp, p, mesh, lock, 1e-6,
                                       1e-12, 12)


@pytest.mark.parametrize("name,rpm", [("A", 10000.0), ("C", 9000.0), ("E", 12500.0)])
@pytest.mark.parametrize("locate,use_bp", [(1, 1), (0, 0)])
def test_specialised_driver_equals_the_general_one(presets, name, rpm, locate, use_bp):
    """The driver compiled for the full model and the STE method (run_point_dytem_ste,
    which run_point picks for them) gives the general driver's results to the bit."""
    st = Settings(settle_cycles=6, record_cycles=3)
    pt = Point(presets[name], rpm, st)
    kw = dict(hist_rows=150, locate=locate, use_bp=use_bp)
    s0, r0, h0 = pt.run(driver.run_point_any, **kw)
    s1, r1, h1 = pt.run(driver.run_point_dytem_ste, **kw)
    assert s0 == s1 == L.OK
    assert r0[L.R_STEPS] > 0
    assert np.array_equal(r0, r1) and np.array_equal(h0, h1)
    # run_point's choice for these parameters
    _, red, hist = pt.run(**kw)
    assert np.array_equal(red, r1) and np.array_equal(hist, h1)
