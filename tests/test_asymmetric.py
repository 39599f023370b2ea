"""An asymmetric drive (conftest.asymmetric_drive: z 25/38, R2 = 1.52 R1, every pinion/gear
pair of quantities different) through modes, static equilibrium, the linear frequency
response and a scipy trajectory, against the hand-written reference model of conftest.

Every preset is symmetric (R1 = R2, I1 = I2 = IL, m1 = m2, k1 = k2, TL = TD), so a
pinion/gear swap anywhere (m_e with R1 and R2 exchanged, the mode matrices with R1 where
R2 belongs, the load torque from the inverted ratio) passes every test on them (issue 16).
Here each pinion quantity has a gear counterpart of another value, and every output with
a pinion and a gear version is checked on both.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dytem_fast import simulate
from dytem_fast.kernel import layout as L, rhs as KR
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast.modes import matrices, modes, natural_frequencies
from test_physics import linear_solution  # noqa: E402  (the linear response, one derivation)


def test_the_drive_is_asymmetric(asymmetric):
    """The point of the fixture: no pinion/gear pair of inputs is equal."""
    s = asymmetric
    for a, b in (("inertia_pinion", "inertia_gear"), ("inertia_gear", "inertia_load"),
                 ("inertia_drive", "inertia_load"), ("mass_pinion", "mass_gear"),
                 ("base_radius_pinion", "base_radius_gear"), ("teeth_pinion", "teeth_gear"),
                 ("shaft_stiffness_pinion", "shaft_stiffness_gear"),
                 ("bearing_stiffness_pinion", "bearing_stiffness_gear"),
                 ("bearing_damping_pinion", "bearing_damping_gear")):
        assert getattr(s, a) != pytest.approx(getattr(s, b), rel=0.1), (a, b)
    assert s.load_torque_value != pytest.approx(s.drive_torque, rel=0.1)
    assert np.max(s.mesh.stress_pinion) != pytest.approx(np.max(s.mesh.stress_gear), rel=0.02)


# ====================================================================== derived values
def test_derived_values_against_the_model(asymmetric, Ref):
    """W0 = TD/R1, TL = TD R2/R1 (torque balance), m_e = I1 I2 / (I1 R2^2 + I2 R1^2)
    (MODEL.md eq. 16) and the shaft dampings 2 zeta_t sqrt(kt Ie) (eq. 17-20), from the
    reference; the default mesh damping ratio is the paper's 0.10 (MODEL.md section 8:
    the presets set it, so only a system that leaves it out checks the default)."""
    s = asymmetric
    ref = Ref(s, 1000.0)
    assert s.mesh_damping_ratio == 0.1
    assert s.static_load == pytest.approx(ref.W0, rel=1e-15)
    assert s.load_torque_value == pytest.approx(ref.TL, rel=1e-15)
    assert s.load_torque_value == pytest.approx(s.drive_torque * 38 / 25, rel=1e-12)
    assert s.mesh_mass == pytest.approx(ref.me, rel=1e-15)
    assert s.shaft_damping_values == pytest.approx((ref.ct1, ref.ct2), rel=1e-15)
    p = params_vector(s, 9000.0, Settings())
    assert p[L.P_TL] == pytest.approx(ref.TL, rel=1e-15)
    assert p[L.P_CM_COEF] == pytest.approx(2 * 0.1 * math.sqrt(ref.me), rel=1e-15)
    pa = params_vector(s, 9000.0, Settings(method="approximate"))
    kbar = s.mesh.mean_compliance_stiffness
    assert pa[L.P_CBAR] == pytest.approx(2 * 0.1 * math.sqrt(ref.me * kbar), rel=1e-15)


def test_kernel_rhs_matches_reference(asymmetric, Ref):
    """The jitted right-hand side against the hand-written one at random states in all
    three regimes (both models, both methods): every equation with its own inertia,
    radius, bearing and shaft. Tolerance 1e-8 of each component's scale, as for the
    presets (test_scipy_agreement), 1e-6 for the approximate method (below)."""
    rng = np.random.default_rng(16)
    s = asymmetric
    for model in ("dytem", "dyte"):
        for method in ("ste", "approximate"):
            ref = Ref(s, 9000.0, model=model, method=method)
            st = Settings(model=model, method=method)
            p = params_vector(s, 9000.0, st)
            km, xs, period, interp, *_ = table_arrays(s.mesh)
            y_eq = initial_state(s, st)
            # the approximate method's 1/mean(1/k) is a quadrature on both sides (64 and
            # 20000 samples a period of a varying table): they agree to ~1e-7
            rtol = 1e-8 if method == "ste" else 1e-6
            seen = set()
            for _ in range(200):
                t = rng.uniform(0, 3) / ref.fm
                y = y_eq + rng.normal(size=12) * np.array([1e-4, 1.0] * 4 + [1e-6, 1e-2] * 2)
                x0 = ref.W0 / s.mesh.mean_stiffness  # static deflection; backlash b = 14 x0
                y[2] += rng.uniform(-ref.b - 3 * x0, 3 * x0) / ref.R1
                if model == "dyte":
                    y[6:] = 0.0
                    y[0:2] = 0.0
                dy = np.zeros(12)
                KR.rhs(t, y, dy, p, (km, xs, period, interp, -math.inf, math.inf), 0)
                if model == "dyte":
                    yr = np.array([ref.R1 * y[2] - ref.R2 * y[4], ref.R1 * y[3] - ref.R2 * y[5]])
                    want = ref.rhs(t, yr)
                    # the DTE equation and each gear's own equation (TD on the pinion, TL
                    # on the gear: their sum alone would hide a swap of I1 and I2)
                    w = ref.force(t, yr)[0]
                    assert dy[3] == pytest.approx((ref.TD - w * ref.R1) / ref.I1, rel=10 * rtol)
                    assert dy[5] == pytest.approx((w * ref.R2 - ref.TL) / ref.I2, rel=10 * rtol)
                    got = np.array([ref.R1 * dy[2] - ref.R2 * dy[4], ref.R1 * dy[3] - ref.R2 * dy[5]])
                else:
                    yr = y
                    want = ref.rhs(t, yr)
                    got = dy
                _, reg, wd, wb = ref.force(t, yr)
                if min(abs(wd), abs(wb)) < 1e-6 * ref.W0:
                    continue
                seen.add(reg)
                tol = rtol * (np.abs(want) + (ref.W0 * 50 + 1e3))
                assert np.all(np.abs(got - want) <= tol), (model, method, reg, got, want)
            assert seen == {1, 2, 3}, (model, method)


# ============================================================================= modes
def test_mode_matrices_and_frequencies(asymmetric, Ref):
    """modes.matrices against the matrices written row by row from eq. 1-6 in conftest,
    and the frequencies against the reference's own eigenproblem."""
    s = asymmetric
    k = s.mesh.mean_stiffness
    M, Km, C = matrices(s, k)
    Mr, Kr, Cr, _ = Ref(s, 1000.0).matrices(k)
    for got, want in ((M, Mr), (Km, Kr), (C, Cr)):
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    w_ref = np.sqrt(np.clip(np.sort(np.linalg.eigvals(np.linalg.solve(Mr, Kr)).real), 0, None))
    w = natural_frequencies(s)
    assert np.allclose(w[1:], w_ref[1:], rtol=1e-8)
    assert w[0] < 1e-5 * w[1]  # the rigid-body zero, to round-off of |K| / |M|


def test_rigid_body_mode_rolls_the_gears(asymmetric):
    """The zero mode is the rigid rotation of the drive: all shafts untwisted, the mesh
    undeflected, so th_gear = th_pinion R1/R2 (not 1: a gear 1.52 times the pinion turns
    1.52 times slower) and no bearing motion."""
    s = asymmetric
    w, phi = modes(s)
    v = phi[:, 0] / phi[1, 0]
    ratio = s.base_radius_pinion / s.base_radius_gear
    assert v == pytest.approx([1.0, 1.0, ratio, ratio, 0.0, 0.0], abs=1e-9)
    # mass-normalised: phi^T M phi = I
    M = matrices(s)[0]
    assert phi.T @ M @ phi == pytest.approx(np.eye(6), abs=1e-9)


# ================================================================ static equilibrium
@pytest.mark.parametrize("model", ["dytem", "dyte"])
def test_static_equilibrium(asymmetric, Ref, model):
    """Constant stiffness and STE, started from the static deflections: nothing moves.
    Holds only if TL balances TD through the radii (TD R2 = TL R1): with TL from the
    inverted ratio the drive accelerates and the mean mesh force leaves W0. Forces to
    1e-9 W0 (round-off, as for the presets in test_physics), the bearing forces of each
    side W0 (k1 y1 and k2 y2 with their own stiffnesses), the shaft torques TD and TL."""
    s = asymmetric
    k, w0 = s.mesh.mean_stiffness, s.static_load
    st = s.with_mesh(MeshTable.sinusoid(k, w0, stiffness_amplitude=0.0, te_amplitude=0.0))
    y0 = initial_state(st, Settings(model=model))
    want = Ref(st, 8000.0, model=model).initial_state()
    if model == "dyte":
        y0 = np.array([s.base_radius_pinion * y0[2] - s.base_radius_gear * y0[4],
                       s.base_radius_pinion * y0[3] - s.base_radius_gear * y0[5]])
    assert np.allclose(y0, want, rtol=1e-13, atol=1e-20)
    r = simulate(st, 8000.0, model=model, settle_cycles=20, record_cycles=5)
    m, h = r.metrics, r.history
    assert m["status"] == "ok"
    for key in ("max_mesh_force", "min_mesh_force", "mean_mesh_force"):
        assert m[key] == pytest.approx(w0, rel=1e-9), key
    assert m["df_pinion"] == pytest.approx(1.0, rel=1e-9)
    assert m["df_gear"] == pytest.approx(1.0, rel=1e-9)
    assert m["max_bearing_force_pinion"] == pytest.approx(w0, rel=1e-7)
    assert m["max_bearing_force_gear"] == pytest.approx(w0, rel=1e-7)
    if model == "dytem":
        assert m["max_shaft_torque_pinion"] == pytest.approx(s.drive_torque, rel=1e-9)
        assert m["max_shaft_torque_gear"] == pytest.approx(s.drive_torque * 38 / 25, rel=1e-9)
        assert h.y_pinion.to_numpy() == pytest.approx(w0 / s.bearing_stiffness_pinion, rel=1e-7)
        assert h.y_gear.to_numpy() == pytest.approx(-w0 / s.bearing_stiffness_gear, rel=1e-7)
        x_static = w0 / k + w0 / s.bearing_stiffness_pinion + w0 / s.bearing_stiffness_gear
    else:
        x_static = w0 / k
    assert h.dte.to_numpy() == pytest.approx(x_static, rel=1e-9)


# ============================================================ linear frequency response
def _linear_drive(asymmetric):
    """Constant stiffness, harmonic STE of 0.02 W0/k (512 samples, linear): in contact
    at every speed. Shaft damping ratio 0.3 so that the start's free vibration of the
    shaft modes (538 and 1175 rad/s) dies out in the 40 ms of settling (6 e-folds)."""
    s = asymmetric
    k, w0 = s.mesh.mean_stiffness, s.static_load
    mesh = MeshTable.sinusoid(k, w0, stiffness_amplitude=0.0, te_amplitude=0.02 * w0 / k,
                              samples=512)
    return s.replace(mesh=mesh, shaft_damping_ratio=0.3)


# 8474 and 12 771 rpm: the two mesh-coupled modes (22 186, 33 435 rad/s) are met
@pytest.mark.parametrize("rpm", [5000.0, 8474.0, 12771.0, 16000.0])
def test_linear_frequency_response(asymmetric, Ref, rpm):
    """The steady response to x_s = W0/k + A cos(w t) is Q = (K - w^2 M + i w C)^-1 g k A
    (test_physics.test_linear_frequency_response has the derivation). Checked here on
    every output with a pinion and a gear version: the bearing forces k_i Y_i + i w c_i
    Y_i about W0, the shaft torques about TD and TL, and the DTE R1 Q_th1 - R2 Q_th2.
    Tolerances as there: 1e-4 for RMS values, 1e-3 of the dynamic amplitude for sampled
    peaks (100 points per cycle under-read a peak by at most 4.9e-4), 1e-2 for the shaft
    torques (below)."""
    s = _linear_drive(asymmetric)
    ref, w0, _, om, Q, x_amp, w_amp = linear_solution(s, Ref, rpm)
    fb1 = abs((ref.k1 + 1j * om * ref.c1) * Q[4])
    fb2 = abs((ref.k2 + 1j * om * ref.c2) * Q[5])
    tq1 = abs((ref.kt1 + 1j * om * ref.ct1) * (Q[0] - Q[1]))
    tq2 = abs((ref.kt2 + 1j * om * ref.ct2) * (Q[2] - Q[3]))
    assert w_amp < 0.5 * w0
    r = simulate(s, rpm, settle_cycles=int(math.ceil(0.04 * ref.fm)), record_cycles=10,
                 points_per_cycle=100, rtol=1e-8, atol=1e-15, history=False)
    m = r.metrics
    assert m["status"] == "ok" and m["separation_fraction"] == 0
    assert m["dte_rms"] * math.sqrt(2) == pytest.approx(x_amp, rel=1e-4)
    assert m["dte_pp"] / 2 == pytest.approx(x_amp, rel=1e-3)
    assert m["max_mesh_force"] - w0 == pytest.approx(w_amp, rel=1e-3)
    assert w0 - m["min_mesh_force"] == pytest.approx(w_amp, rel=1e-3)
    assert m["max_bearing_force_pinion"] - w0 == pytest.approx(fb1, rel=1e-3)
    assert m["max_bearing_force_gear"] - w0 == pytest.approx(fb2, rel=1e-3)
    # the shaft torques' dynamic part is tiny (0.03-0.05 N m on TD = 108 N m), and what
    # is left of the start's shaft-mode transient (1e-6 TD) shows: 1 % of the amplitude
    assert m["max_shaft_torque_pinion"] - ref.TD == pytest.approx(tq1, rel=1e-2)
    assert m["max_shaft_torque_gear"] - ref.TL == pytest.approx(tq2, rel=1e-2)
    assert m["settled"]


# ================================================================ scipy trajectory
PPC = 64
SETTLE, RECORD = 2, 4
RPM = 8000.0


def _impact_drive(asymmetric):
    """Constant stiffness, harmonic STE of 2 W0/k (64 samples, linear), backlash 2 W0/k:
    separation and back-side impacts every cycle."""
    s = asymmetric
    k, w0 = s.mesh.mean_stiffness, s.static_load
    mesh = MeshTable.sinusoid(k, w0, te_amplitude=2.0 * w0 / k, samples=PPC)
    return s.replace(mesh=mesh, backlash=2.0 * w0 / k)


def _reference_states(ref, n_cycles):
    """The reference state at t_j = j / (PPC f_m), j = 0 .. n_cycles PPC, from solve_ivp
    (DOP853, rtol 1e-11) piece by piece between the table samples, contact switches as
    terminal events (as test_scipy_agreement._integrate_reference)."""
    y = ref.initial_state()
    dt = 1.0 / (PPC * ref.fm)
    scale = (np.array([1e-4, 1.0] * 4 + [1e-6, 1e-2] * 2) if ref.model == "dytem"
             else np.array([1e-5, 1e-1]))

    def ev_drive(t, y):
        return ref.force(t, y)[2]

    def ev_back(t, y):
        return ref.force(t, y)[3]

    ev_drive.terminal = ev_back.terminal = True
    states = [y.copy()]
    switches = 0
    for j in range(n_cycles * PPC):
        t, t1 = j * dt, (j + 1) * dt
        ref.phi_window = ((j + 1e-9) / PPC, (j + 1 - 1e-9) / PPC)
        while t < t1 - 1e-12 * dt:
            sol = solve_ivp(ref.rhs, (t, t1), y, method="DOP853", rtol=1e-11,
                            atol=1e-13 * scale, events=(ev_drive, ev_back))
            assert sol.status >= 0, sol.message
            y, t = sol.y[:, -1], sol.t[-1]
            if sol.status == 1:
                switches += 1
                t_next = min(t + 1e-9 * dt, t1)
                y = y + (t_next - t) * ref.rhs(t, y)
                t = t_next
        states.append(y.copy())
    ref.phi_window = None
    return np.array(states), switches


@pytest.fixture(scope="module", params=["dytem", "dyte"])
def trajectory(request, asymmetric, Ref):
    model = request.param
    s = _impact_drive(asymmetric)
    ref = Ref(s, RPM, model=model)
    states, switches = _reference_states(ref, SETTLE + RECORD)
    r = simulate(s, RPM, model=model, settle_cycles=SETTLE, record_cycles=RECORD,
                 points_per_cycle=PPC, rtol=1e-9, atol=1e-14)
    return model, ref, states[SETTLE * PPC:(SETTLE + RECORD) * PPC], switches, r


def test_trajectory_matches_scipy(trajectory):
    """Every history column with a pinion and a gear version against the reference state
    at the same output points, relative to each signal's range, within 2e-6 (kernel rtol
    1e-9; the symmetric cases of test_scipy_agreement measure 1e-7 .. 3e-7 there): mesh
    force, DTE, bearing displacements and forces, shaft torques; the regime wherever the
    reference is not within 1e-6 W0 of a switching surface; every switch located."""
    model, ref, states, switches, r = trajectory
    h = r.history
    assert r.metrics["status"] == "ok"
    t = h.time.to_numpy()
    forces = np.array([ref.force(tj, y) for tj, y in zip(t, states)])
    want = {"mesh_force": forces[:, 0]}
    if model == "dyte":
        want["dte"] = states[:, 0]
        want["bearing_force_pinion"] = forces[:, 0]
        want["bearing_force_gear"] = -forces[:, 0]
    else:
        want["dte"] = ref.R1 * states[:, 2] - ref.R2 * states[:, 4]
        want["y_pinion"] = states[:, 8]
        want["y_gear"] = states[:, 10]
        want["bearing_force_pinion"] = ref.k1 * states[:, 8] + ref.c1 * states[:, 9]
        want["bearing_force_gear"] = ref.k2 * states[:, 10] + ref.c2 * states[:, 11]
        want["shaft_torque_pinion"] = (ref.kt1 * (states[:, 0] - states[:, 2])
                                       + ref.ct1 * (states[:, 1] - states[:, 3]))
        want["shaft_torque_gear"] = (ref.kt2 * (states[:, 4] - states[:, 6])
                                     + ref.ct2 * (states[:, 5] - states[:, 7]))
    for col, w in want.items():
        err = np.max(np.abs(h[col].to_numpy() - w)) / np.ptp(w)
        print(f"{model} {col}: {err:.2e}")
        assert err < 2e-6, (col, err)
    clear = np.minimum(np.abs(forces[:, 2]), np.abs(forces[:, 3])) > 1e-6 * ref.W0
    assert clear.sum() > 0.9 * clear.size
    assert np.array_equal(h.regime.to_numpy()[clear], forces[clear, 1].astype(int))
    assert set(h.regime.unique()) == {1, 2, 3}
    assert r.metrics["located_switches"] == switches
    assert r.metrics["min_mesh_force"] < 0 < r.metrics["max_mesh_force"]  # real impacts


def test_metrics_from_the_scipy_trajectory(trajectory):
    """The window's metrics against the same quantities reduced from the reference
    states (independent bookkeeping): extremes and mean of W, DTE peak-to-peak, the
    bearing-force maxima of each side, regime fractions and switches."""
    model, ref, states, switches, r = trajectory
    m, h = r.metrics, r.history
    t = h.time.to_numpy()
    forces = np.array([ref.force(tj, y) for tj, y in zip(t, states)])
    w, reg = forces[:, 0], forces[:, 1].astype(int)
    span = np.ptp(w)
    assert m["max_mesh_force"] == pytest.approx(w.max(), abs=2e-6 * span)
    assert m["min_mesh_force"] == pytest.approx(w.min(), abs=2e-6 * span)
    assert m["mean_mesh_force"] == pytest.approx(w.mean(), abs=2e-6 * span)
    if model == "dytem":
        dte = ref.R1 * states[:, 2] - ref.R2 * states[:, 4]
        fb1 = np.abs(ref.k1 * states[:, 8] + ref.c1 * states[:, 9])
        fb2 = np.abs(ref.k2 * states[:, 10] + ref.c2 * states[:, 11])
        assert m["max_bearing_force_pinion"] == pytest.approx(fb1.max(), abs=2e-6 * span)
        assert m["max_bearing_force_gear"] == pytest.approx(fb2.max(), abs=2e-6 * span)
        assert fb1.max() != pytest.approx(fb2.max(), rel=0.01)  # the two sides differ
    else:
        dte = states[:, 0]
    assert m["dte_pp"] == pytest.approx(np.ptp(dte), rel=2e-6)
    assert m["separation_fraction"] == pytest.approx(np.mean(reg == 2), abs=1.5 / reg.size)
    assert m["backside_fraction"] == pytest.approx(np.mean(reg == 3), abs=1.5 / reg.size)
    assert m["separation_fraction"] > 0.05 and m["backside_fraction"] > 0.05
    assert abs(m["regime_switches"] - np.count_nonzero(np.diff(reg))) <= 2


def test_sweep_rows_equal_simulate(asymmetric):
    """The sweep path builds its own kernel inputs (mesh frequency z1 n/60 vectorised,
    parameter rows per variant): on the asymmetric drive its rows equal simulate() to
    the bit, for both models and with a varied gear-side parameter."""
    from dytem_fast import sweep

    rpm = [7000.0, 11000.0]
    df = sweep({"asym": asymmetric}, rpm, vary={"bearing_damping_gear": [4700.0, 9400.0]},
               model="dytem", settle_cycles=10, record_cycles=4, threads=1)
    dfe = sweep({"asym": asymmetric}, rpm, model="dyte", settle_cycles=10, record_cycles=4,
                threads=1)
    assert np.allclose(df.mesh_frequency, 25 * df.rpm / 60.0, rtol=1e-15)
    checks = [(row, asymmetric.replace(bearing_damping_gear=row.bearing_damping_gear), "dytem")
              for row in df.itertuples()]
    checks += [(row, asymmetric, "dyte") for row in dfe.itertuples()]
    for row, system, model in checks:
        m = simulate(system, row.rpm, model=model, settle_cycles=10, record_cycles=4,
                     history=False).metrics
        for key in ("df_pinion", "df_gear", "max_mesh_force", "max_bearing_force_gear",
                    "dte_rms", "rhs_evals"):
            got, want = getattr(row, key), m[key]
            assert got == want, (model, row.rpm, key, got, want)
