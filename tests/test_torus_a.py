"""System A run down in speed (issue 12 findings): the resonant periodic orbit loses
stability near 6430 rpm by a complex pair of Floquet multipliers (a Neimark-Sacker
bifurcation), the response beside it stays on the high level but is not periodic, and
the quasi-static down sweep drops to the low branch only near 5900 rpm.

Checked by computations independent of the package's shooting Jacobian:

* the monodromy matrix by central finite differences of a scipy ``solve_ivp`` period map
  of the hand-written reference model (conftest.Reference: DOP853, rtol 1e-9, segment
  by segment between the mesh table's samples, contact switches located as events), on
  the package's own system and mesh table; its multipliers equal the shooting ones and
  cross the unit circle as a complex pair between 6600 and 6000 rpm;
* long time marches of the plain kernel between 5900 and 6450 rpm, from the unstable
  orbit: their Poincare points (one per mesh cycle) do not repeat with any period up to
  8 and the amplitude stays far above the low branch.
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dytem_fast.arclength import arclength_continuation, solutions_at
from dytem_fast.kernel import layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.periodmap import PeriodMap, floquet, reduction

UNSTABLE, STABLE = 6000.0, 6600.0


@pytest.fixture(scope="module")
def high_branch(presets):
    """The resonant (high) branch of A from 10 500 rpm down to 5950 rpm by arclength."""
    return arclength_continuation(presets["A"], 10500.0, rpm_min=5950.0, rpm_max=11000.0,
                                  direction="down", step=100.0)


def test_high_branch_loses_stability_by_a_complex_pair_near_6430_rpm(high_branch):
    ends = high_branch.attrs["branch_ends"]
    first = max(ends, key=lambda e: e["rpm"])  # the first end met going down
    assert first["kind"] == "neimark-sacker"
    assert 6400.0 < first["rpm"] < 6450.0
    mu = complex(first["multiplier_real"], first["multiplier_imag"])
    assert abs(abs(mu) - 1.0) < 2e-5 and abs(mu.imag) > 0.3  # on the circle, complex
    assert not any(e["kind"] in ("fold", "period-doubling") for e in ends)
    rpm = high_branch["rpm"].to_numpy()
    stable = high_branch["stable"].to_numpy()
    assert stable[rpm > 6450.0].all() and not stable[rpm < 6400.0].any()


def _scipy_period_map(ref, y0):
    """z(T) from z(0) = y0 over one mesh period, by the reference model (module
    docstring; as tests/test_scipy_agreement.py integrates it)."""
    n = ref.table.samples
    dt = 1.0 / (n * ref.fm)
    scale = np.array([1e-4, 1.0] * 4 + [1e-6, 1e-2] * 2)
    y = np.array(y0, float)

    def ev_drive(t, y):
        return ref.force(t, y)[2]

    def ev_back(t, y):
        return ref.force(t, y)[3]

    for ev in (ev_drive, ev_back):
        ev.terminal = True
    for j in range(n):
        t1 = (j + 1) * dt
        ref.phi_window = ((j + 1e-9) / n, (j + 1 - 1e-9) / n)
        t = j * dt
        while t < t1 - 1e-12 * dt:
            sol = solve_ivp(ref.rhs, (t, t1), y, method="DOP853", rtol=1e-9,
                            atol=1e-13 * scale, events=(ev_drive, ev_back))
            assert sol.status >= 0, sol.message
            y, t = sol.y[:, -1], sol.t[-1]
            if sol.status == 1:  # past the switch, so that it is not found again
                t_next = min(t + 1e-9 * dt, t1)
                y = y + (t_next - t) * ref.rhs(t, y)
                t = t_next
    ref.phi_window = None
    return y


def _scipy_multipliers(ref, red, u, eta=1e-3):
    """Eigenvalues of the reduced monodromy by central differences (step eta in the
    energy units of the reduced coordinates) of the scipy period map."""
    n = red.n
    jac = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = eta
        plus = red.coords(_scipy_period_map(ref, red.state(u + e)))
        minus = red.coords(_scipy_period_map(ref, red.state(u - e)))
        jac[:, k] = (plus - minus) / (2 * eta)
    return floquet(jac)


def _kernel_central(pm, u, eta=1e-4):
    """Eigenvalues of the reduced monodromy by central differences of the kernel's map."""
    n = pm.space.n
    jac = np.empty((n, n))
    for k in range(n):
        e = np.zeros(n)
        e[k] = eta
        jac[:, k] = (pm(u + e)[0] - pm(u - e)[0]) / (2 * eta)
    return floquet(jac)


@pytest.mark.slow  # 20 scipy period integrations per speed: about 30 s each
@pytest.mark.parametrize("rpm", [UNSTABLE, STABLE])
def test_multipliers_equal_an_independent_scipy_monodromy(presets, Ref, high_branch, rpm):
    """The multipliers of the shooting Jacobian against central differences of the scipy
    reference map. The shooting Jacobian is a forward difference (step 1e-3 energy
    units), whose truncation error is O(step): measured 3.5e-5 on the largest multiplier
    at 6000 rpm and 2.5e-3 on a well-damped pair (|mu| = 0.69); hence the tolerances
    1e-4 on the largest modulus (its distance from the unit circle: 9.7e-4 at 6000 rpm,
    3.5e-4 at 6600 rpm) and 5e-3 on every multiplier. Central differences of the kernel's
    own period map (step 1e-4) agree with the reference within 5e-4 on every multiplier
    (measured 2.1e-4, the kernel's rtol 1e-6 noise over the step): the rest is the
    forward difference, not the model or the integrator. The largest is
    a complex pair, outside the circle at 6000 rpm and inside at 6600 rpm."""
    a = presets["A"]
    sols = solutions_at(high_branch.attrs["maps"], high_branch.attrs["arc"], rpm)
    assert len(sols) == 1
    u = sols[0].u
    st = Settings(start="shooting")
    p = params_vector(a, rpm, st)
    red = reduction(p, initial_state(a, st))
    pm = PeriodMap(p, table_arrays(a.mesh), st, red, 1)
    g, _, status = pm(u)
    assert status == L.OK
    mu_pkg, max_pkg = floquet(pm.jacobian(u, g))
    mu_ref, max_ref = _scipy_multipliers(Ref(a, rpm), red, u)
    assert abs(max_pkg - max_ref) < 1e-4
    for z in mu_ref:
        assert np.min(np.abs(mu_pkg - z)) < 5e-3
    mu_c, max_c = _kernel_central(pm, u)
    for z in mu_ref:
        assert np.min(np.abs(mu_c - z)) < 5e-4
    top = mu_ref[0]
    assert abs(top.imag) > 0.1  # a complex pair
    if rpm == UNSTABLE:
        assert max_ref > 1.0 + 5e-4 and max_pkg > 1.0
    else:
        assert max_ref < 1.0 - 2e-4 and max_pkg < 1.0


@pytest.mark.parametrize("rpm", [5950.0, 6200.0, 6400.0])
def test_between_5900_and_6450_rpm_the_high_response_is_not_periodic(presets, high_branch, rpm):
    """A time march of 1500 mesh cycles from the unstable orbit (displaced by 1e-3
    energy units), then 200 Poincare points: they spread (beyond 1e-4 energy units,
    1e4 times a point's integration noise), none of periods 1-8 closes (the points
    return no closer than 1e-3 of their spread), and the maximum mesh force stays
    above 5 W0 (the low branch at these speeds: below 2 W0)."""
    a = presets["A"]
    sols = solutions_at(high_branch.attrs["maps"], high_branch.attrs["arc"], rpm)
    assert len(sols) >= 1
    st = Settings(start="shooting")
    p = params_vector(a, rpm, st)
    red = reduction(p, initial_state(a, st))
    pm = PeriodMap(p, table_arrays(a.mesh), st, red, 1)
    z = red.state(sols[-1].u + 1e-3 / np.sqrt(red.n))
    status, out = pm.run(z, 1500, 1)
    assert status == L.OK
    pts = []
    w_max = 0.0
    z = out[L.R_Y_END:L.R_Y_END + 12].copy()
    for _ in range(200):
        status, out = pm.run(z, 0, 1)
        assert status == L.OK
        z = out[L.R_Y_END:L.R_Y_END + 12].copy()
        pts.append(red.coords(z))
        w_max = max(w_max, out[L.R_MAX_W])
    pts = np.array(pts)
    spread = np.linalg.norm(pts - pts.mean(axis=0), axis=1).max()
    # the points spread far beyond the integration noise of a point (~1e-8): not the orbit
    assert spread > 1e-4
    for k in range(1, 9):
        ret = np.linalg.norm(pts[k:] - pts[:-k], axis=1).min()
        assert ret > 1e-3 * spread, k
    assert w_max > 5.0 * a.static_load
