"""Shooting (dytem_fast.shooting): periodic steady states by Newton's method on the period
map, Floquet multipliers, the time-marching fallback.

References are exact or independent: the linear frequency response and the eigenvalues
of the linearised system (``modes.matrices``, itself checked against the hand-written
model in test_physics.py), long time marching, and the plain time-marching run.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.errors import ValidationError
from dytem_fast.mesh.table import MeshTable
from dytem_fast.modes import matrices
from dytem_fast.options import ShootingOptions

TE_AMPLITUDE = 0.02  # of the static deflection W0/k: the response stays in contact


@pytest.fixture(scope="module")
def linear_a(presets):
    """System A with the paper's light shaft damping (zeta_t = 0.005: time marching would
    need thousands of mesh cycles to settle), constant mesh stiffness and a harmonic STE."""
    s = presets["A"]
    k = s.mesh.mean_stiffness
    mesh = MeshTable.sinusoid(k, s.static_load, stiffness_amplitude=0.0,
                              te_amplitude=TE_AMPLITUDE * s.static_load / k, samples=512)
    return s.replace(mesh=mesh)


def _linear_response(s, rpm):
    """(omega, Q, W1): the complex amplitudes of q = (thD, th1, th2, thL, y1, y2) and of
    the mesh force for M q'' + C q' + K q = g k x_s(t), x_s = W0/k + A cos(omega t).

    The forcing amplitude is the fundamental of the table's piecewise-linear cosine,
    A sinc^2(1/samples) (see test_physics.test_linear_frequency_response)."""
    k = s.mesh.mean_stiffness
    te = s.mesh.static_te
    amp = 0.5 * (te.max() - te.min()) * np.sinc(1.0 / s.mesh.samples) ** 2
    M, K, C = matrices(s, k)
    g = np.array([0.0, s.base_radius_pinion, -s.base_radius_gear, 0.0, -1.0, 1.0])
    w = 2 * math.pi * s.mesh_frequency(rpm)
    Q = np.linalg.solve(K - w * w * M + 1j * w * C, g * k * amp)
    cm = 2 * s.mesh_damping_ratio * math.sqrt(k * s.mesh_mass)
    W1 = k * (g @ Q - amp) + 1j * w * cm * (g @ Q)
    return w, Q, W1


def _linear_multipliers(s, rpm):
    """exp(lambda T) for the eigenvalues lambda of the first-order linear system, T = one
    mesh period, without the double zero of the rigid-body rotation."""
    M, K, C = matrices(s, s.mesh.mean_stiffness)
    n = M.shape[0]
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ K, -Minv @ C]])
    lam = np.linalg.eigvals(A)
    lam = lam[np.abs(lam) > 1e-6 * np.abs(lam).max()]
    assert lam.size == 2 * n - 2
    return np.exp(lam / s.mesh_frequency(rpm))


# Speeds below, near and above the mesh resonance of System A (31 525 rad/s <-> 12 040
# rpm).
@pytest.mark.parametrize("rpm", [6000.0, 11500.0, 14000.0])
def test_linear_case_is_the_analytic_steady_response(linear_a, rpm):
    """Linear (in contact throughout): the period map is affine, so one Newton step on
    the finite-difference Jacobian lands on the orbit (two allowed: round-off). The
    recorded history then equals the analytic frequency response at every output point.

    Tolerance: 2e-4 of the dynamic amplitude. The kernel's rtol 1e-8 error on the
    states (dominated by the static deflection, 200x the dynamic part here) and the
    closure residual tol 1e-9 both stay below 1e-5 of the amplitude; the sinc^2
    correction of the interpolated table is 1.3e-5 (measured: <= 4e-5). The light shaft
    damping makes this a test of the shooting itself: the shaft modes lose 0.1 % of
    their start transient per mesh cycle, so no affordable time march reaches 2e-4.
    """
    s = linear_a
    w0 = s.static_load
    r = simulate(s, rpm, start="shooting", record_cycles=3, points_per_cycle=64,
                 rtol=1e-8, atol=1e-15, shooting={"tol": 1e-9})
    m = r.metrics
    assert m["converged"] and m["status"] == "ok", m["message"]
    assert 1 <= m["newton_iterations"] <= 2
    assert m["shooting_residual"] <= 1e-9
    assert m["separation_fraction"] == 0
    w, Q, W1 = _linear_response(s, rpm)
    assert abs(W1) < 0.5 * w0  # far from separation: the linear model applies
    h = r.history
    t = h["time"].to_numpy()
    e = np.exp(1j * w * t)
    w_ref = w0 + np.real(W1 * e)
    assert np.max(np.abs(h["mesh_force"] - w_ref)) <= 2e-4 * abs(W1)
    y1_ref = w0 / s.bearing_stiffness_pinion + np.real(Q[4] * e)
    assert np.max(np.abs(h["y_pinion"] - y1_ref)) <= 2e-4 * abs(Q[4])
    dte = h["dte"].to_numpy()
    x1 = s.base_radius_pinion * Q[1] - s.base_radius_gear * Q[2]
    assert np.max(np.abs(dte - dte.mean() - np.real(x1 * e))) <= 2e-4 * abs(x1)


def test_linear_case_floquet_multipliers_are_the_exact_ones(linear_a):
    """For a linear system the monodromy matrix is exp(A T): its eigenvalues are
    exp(lambda_i T). The reduced map drops exactly the rigid-body pair. Tolerance 1e-6:
    the finite-difference Jacobian of a (here affine) map is exact up to the integration
    error of the perturbed runs divided by the step (rtol 1e-8; measured 2e-8; 3e-6 at
    the default rtol 1e-6)."""
    s = linear_a
    rpm = 9000.0
    r = simulate(s, rpm, start="shooting", history=False, rtol=1e-8, atol=1e-15)
    mu = r.orbit.multipliers
    ref = _linear_multipliers(s, rpm)
    assert mu.size == ref.size == 10
    for z in ref:  # match each exact multiplier to the nearest computed one
        assert np.min(np.abs(mu - z)) <= 1e-6
    assert r.metrics["floquet_max"] == pytest.approx(np.abs(ref).max(), abs=1e-6)
    # the lightly damped shaft modes: exp(-zeta_t omega_t T), just below 1
    assert 0.99 < r.metrics["floquet_max"] < 1.0 and r.metrics["stable"] is True


def test_nonlinear_shooting_equals_long_time_marching(presets):
    """System B at 14 500 rpm: contact loss (non-linear) and a unique steady state. Its
    slowest multiplier is 0.992 per mesh cycle, so 1600 settling cycles leave
    0.992^1600 = 3e-6 of the start transient: the long march is the steady state to
    ~1e-5. The default 100 cycles are not enough (1.1 % off in df_pinion: why shooting
    is worth it). Held to 1e-4 (relative) for every metric of the recording window."""
    s = presets["B"]
    sh = simulate(s, 14500.0, start="shooting", record_cycles=20, history=False,
                  shooting={"record_window": True})
    assert sh.metrics["converged"] and sh.metrics["stable"]
    assert sh.metrics["separation_fraction"] > 0.05  # genuinely non-linear
    tm = simulate(s, 14500.0, settle_cycles=1600, record_cycles=20, history=False)
    for key in ("df_pinion", "df_gear", "df_force", "max_mesh_force", "dte_pp", "dte_rms",
                "max_bearing_force_pinion", "max_shaft_torque_pinion"):
        assert sh.metrics[key] == pytest.approx(tm.metrics[key], rel=1e-4), key
    # one orbit period gives the same metrics as the 20-cycle window (it repeats)
    one = simulate(s, 14500.0, start="shooting", history=False)
    assert one.metrics["df_pinion"] == pytest.approx(sh.metrics["df_pinion"], rel=1e-6)
    # and shooting costs a fraction of the long march
    assert one.metrics["steps"] < 0.1 * tm.metrics["steps"]


def test_fallback_is_the_time_march_and_says_so(presets):
    """With Newton crippled (one iteration, an unreachable tolerance) shooting fails, and
    the row is exactly the time march of the steady start: same kernel run, same
    numbers, bit for bit; the message says what happened."""
    s = presets["A"]
    opts = {"max_iterations": 1, "tol": 1e-300, "subharmonic": False}
    sh = simulate(s, 11000.0, start="shooting", settle_cycles=30, record_cycles=5,
                  history=False, shooting=opts)
    tm = simulate(s, 11000.0, settle_cycles=30, record_cycles=5, history=False)
    assert sh.metrics["converged"] is False and sh.metrics["stable"] is None
    assert math.isnan(sh.metrics["floquet_max"]) and sh.orbit is None
    assert "time-marched 30 + 5 cycles" in sh.metrics["message"]
    for key in ("df_pinion", "df_gear", "max_mesh_force", "min_mesh_force", "dte_rms"):
        assert sh.metrics[key] == tm.metrics[key], key
    # without the fallback: no numbers, and a message
    nf = simulate(s, 11000.0, start="shooting", history=False,
                  shooting={**opts, "fallback": False})
    assert nf.metrics["converged"] is False and math.isnan(nf.metrics["df_pinion"])
    assert nf.metrics["message"].startswith("shooting failed")


def test_dyte_shooting(presets):
    """The single-degree-of-freedom model: a 2-dimensional reduced map, same API."""
    r = simulate(presets["A"], 11000.0, start="shooting", model="dyte", history=False)
    assert r.metrics["converged"] and r.orbit.multipliers.size == 2
    assert r.metrics["stable"] and r.metrics["floquet_max"] < 1


def test_dyte_linear_multipliers_are_the_exact_ones(linear_a):
    """DYTE, linear (constant stiffness, in contact): the gear pair alone is one
    oscillator of mass m_e, stiffness k and damping c_m = 2 zeta sqrt(k m_e) in the mesh
    deflection, so its multipliers are exp(lambda T) with lambda = -zeta w +- i w
    sqrt(1 - zeta^2), w = sqrt(k / m_e) (MODEL.md section 10). The finite-difference
    Jacobian's error is the perturbed runs' integration error over the step: measured
    6e-5 at rtol 1e-6, 2e-5 at 1e-8, 2e-6 at 1e-10 (fd_step 1e-3). At rtol 1e-10 the
    tolerance is 1e-5; a 1 % error in the mesh damping moves |mu| by 4e-3."""
    s = linear_a
    rpm = 9000.0
    r = simulate(s, rpm, start="shooting", model="dyte", history=False, rtol=1e-10, atol=1e-15)
    assert r.metrics["converged"]
    k, me, zeta = s.mesh.mean_stiffness, s.mesh_mass, s.mesh_damping_ratio
    w = math.sqrt(k / me)
    lam = np.array([-zeta * w + 1j * w * math.sqrt(1 - zeta ** 2),
                    -zeta * w - 1j * w * math.sqrt(1 - zeta ** 2)])
    ref = np.exp(lam / s.mesh_frequency(rpm))
    mu = r.orbit.multipliers
    assert mu.size == 2
    for z in ref:
        assert np.min(np.abs(mu - z)) <= 1e-5
    assert r.metrics["floquet_max"] == pytest.approx(abs(ref[0]), abs=1e-5)


@pytest.mark.parametrize("options, key", [
    ({"tol": 0}, "shooting.tol"),
    ({"tol": float("nan")}, "shooting.tol"),
    ({"fd_step": -1e-3}, "shooting.fd_step"),
    ({"max_iterations": 0}, "shooting.max_iterations"),
    ({"max_iterations": 2.5}, "shooting.max_iterations"),
    ({"fallback": "yes"}, "shooting.fallback"),
    ({"tolerance": 1e-6}, "shooting.tolerance"),
    ("fast", "shooting"),
])
def test_bad_shooting_options_are_refused(presets, options, key):
    with pytest.raises(ValidationError) as err:
        simulate(presets["A"], 9000.0, start="shooting", shooting=options)
    assert err.value.key == key


def test_options_default_and_mapping():
    assert ShootingOptions.from_any(None) == ShootingOptions()
    assert ShootingOptions.from_any({"tol": 1e-8}).tol == 1e-8
