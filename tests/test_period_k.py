"""Period-k steady states (issue 12): shooting on the k-period map, Floquet multipliers
of the k-period orbit, the ``response`` column of shooting rows.

References are independent: the exact multipliers of a linear system (exp of the
eigenvalues of the first-order system times k T) and a long time march of the plain
kernel (no shooting) that settles onto the subharmonic orbit.
"""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.continuation import continuation_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast import shooting as S
from dytem_fast.options import ShootingOptions
from dytem_fast.periodmap import PeriodMap, floquet, reduction

from test_shooting import _linear_multipliers

#: System B's subharmonic speed (issue 12: a strong component at half the mesh frequency
#: at 6350-6450 rpm): the period-1 orbit has a real Floquet multiplier below -1 there
#: (a period doubling), and the steady response is a stable period-2 orbit.
B_SUBHARMONIC_RPM = 6400.0


@pytest.fixture(scope="module")
def linear_a(presets):
    s = presets["A"]
    k = s.mesh.mean_stiffness
    mesh = MeshTable.sinusoid(k, s.static_load, stiffness_amplitude=0.0,
                              te_amplitude=0.02 * s.static_load / k, samples=512)
    return s.replace(mesh=mesh)


@pytest.mark.parametrize("k", [2, 3])
def test_k_period_map_multipliers_of_a_linear_system_are_exact(linear_a, k):
    """The Jacobian of the k-period map of a linear system is exp(A k T): its eigenvalues
    are exp(lambda_i T)^k. Tolerance as for one period (test_shooting): 1e-6."""
    s, rpm = linear_a, 9000.0
    st = Settings(start="shooting", rtol=1e-8, atol=1e-15)
    p = params_vector(s, rpm, st)
    base = initial_state(s, st)
    red = reduction(p, base)
    pm = PeriodMap(p, table_arrays(s.mesh), st, red, k)
    u = np.zeros(red.n)
    g, _, status = pm(u)
    assert status == L.OK
    mu, mmax = floquet(pm.jacobian(u, g))
    ref = _linear_multipliers(s, rpm) ** k
    assert mu.size == ref.size == 10
    for z in ref:
        assert np.min(np.abs(mu - z)) <= 1e-6
    assert mmax == pytest.approx(np.abs(ref).max(), abs=1e-6)


@pytest.fixture(scope="module")
def b_subharmonic(presets):
    return continuation_sweep(presets["B"], [B_SUBHARMONIC_RPM], direction="none", threads=2)


def test_period_doubling_of_b_gives_a_stable_period_two_orbit(presets, b_subharmonic):
    """The period-1 orbit at 6400 rpm exists but has a real multiplier below -1 (it lost
    stability by a period doubling); the sweep's row is the stable period-2 orbit."""
    one = simulate(presets["B"], B_SUBHARMONIC_RPM, start="shooting", history=False)
    assert one.metrics["converged"] and one.metrics["response"] == "period-1"
    mu = one.orbit.multipliers
    assert abs(mu[0].imag) < 1e-9 and mu[0].real < -1.0
    row = b_subharmonic.iloc[0]
    assert row["converged"] and row["response"] == "period-2" and row["orbit_cycles"] == 2
    assert row["stable"] and row["floquet_max"] < 1.0
    assert row["shooting_residual"] <= 1e-6
    assert "period-2" in row["message"]
    assert b_subharmonic.attrs["units"]["response"] == "-"


def _dte_history(system, rpm, z0, n_settle, n_record):
    """(DTE history of a kernel time march from z0 over n_record cycles after n_settle,
    at 50 points per cycle; its Poincare points, one per mesh cycle)."""
    st = Settings(start="shooting")
    pm = PeriodMap(params_vector(system, rpm, st), table_arrays(system.mesh), st, None, 1)
    hist = np.zeros((n_record * st.points_per_cycle, L.N_HIST))
    status, _ = pm.run(np.asarray(z0, float), n_settle, n_record, hist)
    assert status == L.OK
    dte = hist[:, L.H_DTE]
    return dte, dte[::st.points_per_cycle]


@pytest.mark.parametrize("rpm", [6350.0, B_SUBHARMONIC_RPM, 6450.0])
def test_long_time_march_agrees_with_the_period_two_orbit(presets, rpm):
    """Each period-2 orbit of B's subharmonic band against a time march of 1500 mesh
    cycles from the static state (no shooting; the slowest decay of the orbits,
    floquet_max 0.81-0.94 per two cycles, leaves < 1e-18 of the start): max and min DTE
    within 1e-4 relative, and the march's Poincare points alternate between the orbit's
    two."""
    s = presets["B"]
    sweep = continuation_sweep(s, [rpm], direction="none", threads=2)
    row = sweep.iloc[0]
    assert row["response"] == "period-2" and row["stable"]
    z_orbit = sweep.attrs["orbit_states"][0]
    orbit_dte, orbit_pts = _dte_history(s, rpm, z_orbit, 0, 2)
    base = initial_state(s, Settings(start="steady"))
    march_dte, march_pts = _dte_history(s, rpm, base, 1500, 20)
    assert march_dte.max() == pytest.approx(orbit_dte.max(), rel=1e-4)
    assert march_dte.min() == pytest.approx(orbit_dte.min(), rel=1e-4)
    pp = orbit_dte.max() - orbit_dte.min()
    # two distinct Poincare points, far apart against the closure tolerance
    assert abs(orbit_pts[1] - orbit_pts[0]) > 0.05 * pp
    # the march is on the orbit, at one of its two phases
    even, odd = march_pts[0::2], march_pts[1::2]
    phase = 0 if abs(even[0] - orbit_pts[0]) < abs(even[0] - orbit_pts[1]) else 1
    np.testing.assert_allclose(even, orbit_pts[phase], atol=1e-4 * pp)
    np.testing.assert_allclose(odd, orbit_pts[1 - phase], atol=1e-4 * pp)
    assert row["dte_pp"] == pytest.approx(march_dte.max() - march_dte.min(), rel=1e-4)


def test_max_period_one_finds_no_subharmonic(presets):
    """max_period = 1 (or subharmonic off) keeps the fallback on period-1 orbits: the
    row is the time-marched response. Its ``response`` is the classified march (not
    ``failed``: the kernel run finished), and not ``period-1``: the period-1 orbit there
    is unstable (it period-doubles), so the march does not settle onto it."""
    df = continuation_sweep(presets["B"], [B_SUBHARMONIC_RPM], direction="none", threads=1,
                            shooting={"max_period": 1})
    row = df.iloc[0]
    assert not row["converged"] and row["status"] == "ok"
    assert row["response"] not in ("failed", "period-1")
    assert "period 1 cycles" in row["message"]


@pytest.mark.parametrize("value", [0, 1.5, True, "8"])
def test_bad_max_period_is_refused(value):
    with pytest.raises(ValidationError) as e:
        ShootingOptions(max_period=value)
    assert e.value.key == "shooting.max_period"


def test_up_sweep_through_b_subharmonic_band(presets):
    """Run up through 6200-6600 rpm: the period-1 branch ends by period doubling between
    6300 and 6350 rpm (multiplier -1 located there); the sweep lands on the stable
    period-2 orbit (the same as the fresh start's at 6400 rpm) and continues it on the
    2-period map to 6450 rpm, where that branch ends (a fold of the 2-period map, the
    subcritical return) and the sweep jumps back to the period-1 orbit."""
    b = presets["B"]
    rpm = np.arange(6200.0, 6601.0, 50.0)
    df = continuation_sweep(b, rpm, direction="up", threads=2).set_index("rpm")
    assert list(df["response"]) == ["period-1"] * 3 + ["period-2"] * 3 + ["period-1"] * 3
    assert (df["converged"] & df["stable"]).all()
    ends = df.attrs["branch_ends"]
    assert [(e["rpm"], e["kind"]) for e in ends] == [(6300.0, "period-doubling"), (6450.0, "fold")]
    # located by interpolation between the two orbits: the multiplier is the one beside it
    assert 6300.0 < ends[0]["at_rpm"] < 6350.0 and abs(ends[0]["multiplier_real"] + 1) < 0.05
    assert 6450.0 < ends[1]["at_rpm"] < 6500.0
    assert [(j["rpm"], j["to_rpm"]) for j in df.attrs["jump_speeds"]] == [(6300.0, 6350.0),
                                                                            (6450.0, 6500.0)]
    fresh = continuation_sweep(b, [B_SUBHARMONIC_RPM], direction="none", threads=1)
    assert df.loc[B_SUBHARMONIC_RPM, "df_pinion"] == pytest.approx(fresh["df_pinion"].iloc[0],
                                                                   rel=1e-5)


def test_fallback_march_sampling_leaves_its_reductions_bit_identical(presets):
    """The fallback march of a row without an orbit samples its Poincare points through
    a longer reduction array (shooting.march_settings); every other reduction of the run
    (metrics, order sums, end state, counters) must be the same, bit for bit, as without
    it, and the samples must be the march's states (DTE within the window's range)."""
    s = presets["B"]
    run = Settings(start="shooting", settle_cycles=30, record_cycles=40)
    p = params_vector(s, B_SUBHARMONIC_RPM, run)
    base = initial_state(s, run)
    pm = PeriodMap(p, table_arrays(s.mesh), run, reduction(p, base), 1)
    sampled = S.march_settings(run, 1)
    assert sampled.poincare == 40 and sampled.reduction_size > run.reduction_size
    st0, plain = pm._kernel(base, 30, 40)
    st1, full = pm._kernel(base, 30, 40, None, sampled.reduction_size)
    assert st0 == st1 == L.OK
    assert plain.tobytes() == full[:run.reduction_size].tobytes()
    dte = full[run.reduction_size + L.PC_HEAD::L.PC_VALUES][:40]
    assert full[run.reduction_size] == 40.0  # the sample count
    assert np.all((dte >= plain[L.R_MIN_X]) & (dte <= plain[L.R_MAX_X]))


def test_march_response_uses_the_classifier(linear_a):
    """The response of a marched row: a linear system settled from its own orbit is
    ``period-1`` (classifier of dytem_fast.response); a failed kernel run is ``failed``;
    a window of fewer than four excitation periods is not classified (``unsettled``)."""
    run = Settings(start="shooting", settle_cycles=0, record_cycles=20)
    rpm = 4000.0
    p = params_vector(linear_a, rpm, run)
    base = initial_state(linear_a, run)
    pm = PeriodMap(p, table_arrays(linear_a.mesh), run, reduction(p, base), 1)
    out = S.solve(p, table_arrays(linear_a.mesh), run, base, ShootingOptions())
    assert out.converged
    z = out.orbit.state
    assert S.classify_continued(pm, z, 1) == "period-1"
    sampled = S.march_settings(run, 1)
    st, red = pm._kernel(z, 0, 20, None, sampled.reduction_size)
    assert S.march_response(red, sampled, st, p[L.P_FMESH]) == "period-1"
    assert S.march_response(red, sampled, L.NON_FINITE, p[L.P_FMESH]) == "failed"
    short = S.march_settings(Settings(start="shooting", record_cycles=3), 1)
    assert short.poincare == 0
    assert S.march_response(red[:short.reduction_size], short, L.OK, p[L.P_FMESH]) == "unsettled"
