"""Poincaré sampling and the response type of each point (issue 12), on systems whose
answer is known independently: a linear system (exact frequency response), a
single-degree-of-freedom backlash oscillator against an independent integrator, and the
stability of the classification of Systems A and B when the recording window doubles."""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from dytem_fast import response as R
from dytem_fast import sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L
from dytem_fast.options import MAX_ORDERS, Settings
from dytem_fast.mesh.table import MeshTable

from test_physics import linear_solution


def test_layout_keeps_order_sums_apart():
    """The Poincaré block is found from the array length alone: the order sums of the
    largest ``orders`` setting must stay below one PC_UNIT."""
    assert 8 * MAX_ORDERS < L.PC_UNIT
    for orders in (0, 5, MAX_ORDERS):
        for poincare in (0, 4, 63, 64, 1000):
            s = Settings(orders=orders, poincare=poincare, record_cycles=max(poincare, 20))
            extra = s.reduction_size - L.R_ORD0
            assert extra % L.PC_UNIT == 8 * orders
            assert (extra - 8 * orders) // L.PC_UNIT * L.PC_UNIT == s.poincare_block
            if poincare:
                assert (s.poincare_block - L.PC_HEAD) // L.PC_VALUES >= poincare
            else:
                assert s.poincare_block == 0


@pytest.mark.parametrize("key, value", [("poincare", -1), ("poincare", 2), ("poincare", 1.5),
                                        ("poincare", True), ("max_period", 0), ("max_period", 65),
                                        ("poincare", 30)])  # 30 > record_cycles (20)
def test_bad_poincare_settings_are_refused(key, value):
    with pytest.raises(ValidationError) as exc:
        Settings(**{key: value})
    assert exc.value.key == key


def test_poincare_with_shooting_is_refused(presets):
    with pytest.raises(ValidationError) as exc:
        sweep(presets["A"], [8000.0], start="shooting", poincare=16)
    assert exc.value.key == "poincare"


# ----------------------------------------------------------------- a linear system
LINEAR_SPEEDS = [4000.0, 10650.0, 16000.0]


def test_linear_system_is_period_one_at_every_speed(linear_c, Ref):
    """System C with constant stiffness and a harmonic STE, in contact throughout: a
    linear system, whose steady response repeats every mesh period. Every speed must be
    ``period-1``, and the Poincaré samples must be the exact steady response at the
    instants t = q / f_mesh: DTE = x_static + Re(X), with X the complex DTE amplitude of
    the linear frequency response (test_physics.linear_solution; cos convention, phase 0
    at t = 0) and x_static = W0/k + W0/k1 + W0/k2 (test_physics' static equilibrium), to
    1e-4 of |X| (the frequency-response test's tolerance): the samples are taken at the
    mesh period's instants, not near them (an instant off by 1 % of a period would be off
    by 6 % of |X|)."""
    s = linear_c
    k, w0 = s.mesh.mean_stiffness, s.static_load
    x_static = w0 / k + w0 / s.bearing_stiffness_pinion + w0 / s.bearing_stiffness_gear
    for rpm in LINEAR_SPEEDS:
        n_settle = int(math.ceil(0.06 * s.mesh_frequency(rpm)))  # 10 e-folds of the slowest mode
        df = sweep(s, [rpm], settle_cycles=n_settle, record_cycles=16, poincare=16, threads=1)
        row = df.iloc[0]
        assert row["status"] == "ok" and row["separation_fraction"] == 0
        assert row["response"] == "period-1", rpm
        assert bool(row["settled"])
        ref, _, _, _, Q, x_amp, _ = linear_solution(s, Ref, rpm)
        X = ref.R1 * Q[1] - ref.R2 * Q[2]
        dte = np.asarray(row["poincare_dte"])
        assert dte.size == 16
        assert np.abs(dte - (x_static + X.real)).max() <= 1e-4 * x_amp, rpm


# ------------------------------------------- a single-DOF backlash oscillator (DYTE)
def backlash_oscillator(presets):
    """The DYTE model (gear pair alone, rigid shafts and bearings) with constant mesh
    stiffness k and a harmonic STE x_s = W0/k + a cos(Omega t): with the drive and load
    torques T_D = W0 R1, T_L = W0 R2 the two pinion/gear equations reduce, for the DTE
    delta = R1 th1 - R2 th2, to the single-degree-of-freedom backlash oscillator of
    Kahraman and Singh (J. Sound Vib. 142(1), 1990, 49-75, eq. 3, with mean load and STE
    excitation): m_e delta'' = W0 - W, W = W0 + k (delta - x_s) + c delta' in contact,
    0 inside the backlash b, W + k b in back-side contact, m_e = I1 I2 / (I1 R2^2 + I2 R1^2).
    Here a = W0/k, b = 8 W0/k, zeta = 0.05: parameters chosen by a scan of this
    oscillator (not a published set) where it period-doubles, P2 -> P4 -> P8 -> chaos,
    near Omega / omega_n = 1.38, 1.40, 1.42; the periods are checked against an
    independent integrator below (:func:`_rk4_poincare`)."""
    a = presets["A"]
    k, w0 = a.mesh.mean_stiffness, a.static_load
    return a.with_mesh(MeshTable.sinusoid(k, w0, te_amplitude=w0 / k)).replace(
        backlash=8 * w0 / k, mesh_damping_ratio=0.05)


@njit(cache=True)
def _rk4_poincare(k, w0, me, c, b, xs_tab, fm, n_skip, n_keep, steps):
    """Classical fourth-order Runge-Kutta, ``steps`` fixed steps per mesh period, of the
    oscillator above (delta, delta'), x_s linearly interpolated in the same 512-sample
    table the kernel reads; returns delta at the period instants q = n_skip ..
    n_skip + n_keep - 1. Shares no code with the kernel."""
    n = xs_tab.size
    h = 1.0 / (fm * steps)
    y0 = xs_tab[0]
    y1 = 0.0
    out = np.empty(n_keep)

    def acc(t, d, v):
        u = (fm * t) % 1.0 * n
        i = int(u)
        f = u - i
        j = i + 1 if i + 1 < n else 0
        xs = xs_tab[i] + f * (xs_tab[j] - xs_tab[i])
        wd = w0 + k * (d - xs) + c * v
        wb = wd + k * b
        w = wd if wd >= 0.0 else (wb if wb < 0.0 else 0.0)
        return (w0 - w) / me

    for q in range(n_skip + n_keep):
        if q >= n_skip:
            out[q - n_skip] = y0
        for m in range(steps):
            t = (q * steps + m) * h
            k1x, k1v = y1, acc(t, y0, y1)
            k2x, k2v = y1 + 0.5 * h * k1v, acc(t + 0.5 * h, y0 + 0.5 * h * k1x, y1 + 0.5 * h * k1v)
            k3x, k3v = y1 + 0.5 * h * k2v, acc(t + 0.5 * h, y0 + 0.5 * h * k2x, y1 + 0.5 * h * k2v)
            k4x, k4v = y1 + h * k3v, acc(t + h, y0 + h * k3x, y1 + h * k3v)
            y0 += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
            y1 += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return out


def _distinct_period(x, tol):
    for k in range(1, 9):
        if np.max(np.abs(x[k:] - x[:-k])) <= tol:
            return k
    return None


@pytest.mark.parametrize("ratio, period", [(1.38, 2), (1.40, 4)])
def test_backlash_oscillator_period_doubling(presets, ratio, period):
    """period-2 and period-4 on the cascade of the backlash oscillator; an independent
    fixed-step RK4 (64 000 steps a period: with 4000 and 16 000 its error at the contact switches carries the
    transient to another attractor at 1.40) finds the same period, and every Poincaré
    point of the kernel lies on one of its points (within 1e-3 of their spread)."""
    s = backlash_oscillator(presets)
    k, w0, me = s.mesh.mean_stiffness, s.static_load, s.mesh_mass
    wn = math.sqrt(k / me)
    rpm = ratio * wn / (2 * math.pi) * 60.0 / s.teeth_pinion
    df = sweep(s, [rpm], model="dyte", settle_cycles=300, record_cycles=64, poincare=64,
               threads=1)
    row = df.iloc[0]
    assert row["response"] == f"period-{period}"
    x = _rk4_poincare(k, w0, me, 2 * 0.05 * math.sqrt(k * me), s.backlash, s.mesh.static_te,
                      s.mesh_frequency(rpm), 300, 64, 64000)
    spread = np.ptp(x)
    assert _distinct_period(x, 1e-4 * spread) == period
    kx = np.asarray(row["poincare_dte"])
    assert max(np.min(np.abs(x - v)) for v in kx) <= 1e-3 * spread
    assert np.ptp(kx) == pytest.approx(spread, rel=1e-3)


def _duffing_poincare(gamma, m, settle=400, delta=0.3, omega=1.2, per_period=64):
    """Poincaré samples of the forced Duffing oscillator x'' + delta x' - x + x^3 =
    gamma cos(omega t) from (1, 0), integrated by scipy's DOP853 (rtol 1e-11, atol 1e-12;
    shares no code with the kernel), in the form :func:`response.poincare_samples` gives
    the classifier: (m, 4) rows (x, x', NaN, NaN) once per drive period after ``settle``
    periods, the range of x over the recording window (``per_period`` output points a
    period) and the drive frequency omega / 2 pi (the mesh frequency's role)."""
    from scipy.integrate import solve_ivp

    period = 2.0 * np.pi / omega

    def rhs(t, y):
        return [y[1], -delta * y[1] + y[0] - y[0] ** 3 + gamma * np.cos(omega * t)]

    t_out = np.linspace(settle * period, (settle + m) * period, m * per_period + 1)
    sol = solve_ivp(rhs, (0.0, t_out[-1]), [1.0, 0.0], method="DOP853", rtol=1e-11,
                    atol=1e-12, t_eval=t_out)
    assert sol.status == 0
    at = np.arange(m) * per_period
    samples = np.full((m, L.PC_VALUES), np.nan)
    samples[:, 0], samples[:, 1] = sol.y[0, at], sol.y[1, at]
    return samples, float(np.ptp(sol.y[0])), omega / (2.0 * np.pi)


@pytest.mark.parametrize("gamma, expected", [
    (0.20, "period-1"), (0.28, "period-2"), (0.29, "period-4"), (0.37, "period-5"),
    (0.50, "chaotic")])
def test_classifier_on_the_published_duffing_cascade(gamma, expected):
    """The classic period-doubling cascade of the forced two-well Duffing oscillator
    x'' + 0.3 x' - x + x^3 = gamma cos(1.2 t): period 1 at gamma = 0.20, period 2 at
    0.28, period 4 at 0.29, period 5 at 0.37 and chaos at 0.50 (D. W. Jordan and P. Smith,
    Nonlinear Ordinary Differential Equations, 4th ed., Oxford University Press 2007,
    ch. 13; the same table in the Wikipedia article "Duffing equation"). The cubic is not
    in the kernel's model, so scipy integrates it and the package's classifier gets its
    Poincaré points as it gets the kernel's (:func:`_duffing_poincare`). For the periodic
    ones the plain distinct-point test (|x_{q+k} - x_q|, no clustering) finds the same
    period; at 0.50 no period up to 8 repeats."""
    samples, span, f_drive = _duffing_poincare(gamma, 64)
    assert R.classify(samples, span, f_drive, True)[0] == expected
    period = _distinct_period(samples[:, 0], 1e-6 * span)
    assert period == (None if expected == "chaotic" else int(expected.split("-")[1]))


# -------------------------------------------------------------------- the classifier
def test_classifier_on_synthetic_sequences():
    """Known sequences: a constant, a period-3 cycle, a circle rotation (a torus
    section) at rho = 0.2288, a decaying ring-down, white noise."""
    rng = np.random.default_rng(1)
    m = 256
    q = np.arange(m)

    def samples(x, v=None):
        out = np.zeros((m, 4))
        out[:, 0] = x
        out[:, 1] = 0.0 if v is None else v
        return out

    fm = 1000.0
    scale = 2 * np.pi * fm
    assert R.classify(samples(np.full(m, 1e-5)), 1e-6, fm, True)[0] == "period-1"
    cyc = np.array([1.0, 3.0, 2.0])[q % 3] * 1e-6
    assert R.classify(samples(cyc), 2e-6, fm, True)[0] == "period-3"
    assert R.classify(samples(cyc), 2e-6, fm, True, max_period=2)[0] == "quasi-periodic"
    th = 2 * np.pi * 0.2288 * q
    torus = 1e-6 * (np.cos(th) + 0.3 * np.cos(2 * th + 1.0))
    lab, rho = R.classify(samples(torus, 1e-6 * scale * np.sin(th)), 3e-6, fm, True)
    assert lab == "quasi-periodic" and rho == pytest.approx(0.2288, abs=1e-4)
    ring = 1e-6 * 0.995 ** q * np.cos(2 * np.pi * 0.05 * q)
    assert R.classify(samples(ring), 3e-6, fm, True)[0] == "unsettled"
    noise = 1e-6 * rng.standard_normal(m)
    assert R.classify(samples(noise), 6e-6, fm, True)[0] == "chaotic"
    assert R.classify(samples(noise), 6e-6, fm, False)[0] == "failed"
    bad = noise.copy()
    bad[3] = np.nan
    assert R.classify(samples(bad), 6e-6, fm, True)[0] == "failed"


def test_response_values_are_the_categories(presets):
    df = sweep(presets["B"], [6000.0], poincare=8, record_cycles=8, max_period=2, threads=1)
    assert list(df["response"].cat.categories) == list(R.response_values(2))
    assert R.RESPONSE_VALUES[0] == "period-1" and R.RESPONSE_VALUES[-4:] == R.NON_PERIODIC
    assert df.attrs["units"]["poincare_dte"] == "m"


def test_ordinary_sweep_is_bit_identical_and_has_no_response_columns(presets):
    """poincare = 0 (the default): no response columns, and every column equal to the
    bit to those of a sweep with Poincaré samples (the samples change no reduction)."""
    rpm = [7650.0, 10000.0]
    plain = sweep(presets["B"], rpm, threads=1)
    with_pc = sweep(presets["B"], rpm, poincare=20, threads=1)
    assert not {"response", "poincare_dte"} & set(plain.columns)
    for col in plain.columns:
        a, b = plain[col].to_numpy(), with_pc[col].to_numpy()
        if a.dtype.kind == "f":
            assert np.array_equal(a, b, equal_nan=True), col
        else:
            assert (a == b).all(), col


# ----------------------------------------- stability under a doubled recording window
@pytest.mark.parametrize("system, rpm", [("B", 6400.0), ("B", 7700.0), ("B", 9000.0)])
def test_classification_stable_when_the_window_doubles(presets, system, rpm):
    """The same response type with 128 and 256 recorded cycles (after 400 settling
    cycles): System B's subharmonic (6400 rpm), its quasi-periodic response at 7700 rpm
    (rotation number 0.2256 both times) and a period-one point. The full grids:
    benchmarks/bench_poincare.py --grids (README)."""
    types = []
    for n in (128, 256):
        df = sweep(presets[system], [rpm], settle_cycles=400, record_cycles=n, poincare=n,
                   threads=1)
        types.append((df["response"].iloc[0], df["response_frequency"].iloc[0]))
    assert types[0][0] == types[1][0]
    assert types[0][0] == {6400.0: "period-2", 7700.0: "quasi-periodic", 9000.0: "period-1"}[rpm]
    if types[0][0] == "quasi-periodic":
        assert types[0][1] == pytest.approx(types[1][1], abs=2e-3)


def test_unsettled_point_rings_down_with_the_modal_damping(presets):
    """System A after 100 cycles at 6000 rpm: its drive-shaft mode (907.6 rad/s, damping
    ratio 0.309 % by modes.modal_damping, an independent eigenvalue computation) still
    rings. The classifier calls the point unsettled, and its linear-prediction fit finds
    that mode: per mesh period the component decays by exp(-zeta w T) and turns by
    w T, i.e. rotation number frac(w / w_mesh)."""
    from dytem_fast.options import Settings
    from dytem_fast.modes import modal_damping
    from dytem_fast.sweeper import build_grid, run_grid

    s = presets["A"]
    rpm = 6000.0
    settings = Settings(poincare=64, record_cycles=64)
    grid = build_grid(s, [rpm], settings=settings)
    red, status = run_grid(grid, threads=1)
    x = R.poincare_samples(red, settings)[0, :, 0]
    dte_range = red[0, L.R_MAX_X] - red[0, L.R_MIN_X]
    assert R.classify(R.poincare_samples(red, settings)[0], dte_range, grid.fmesh[0],
                      status[0] == L.OK)[0] == "unsettled"
    _, radius, rho = R.prony(x / dte_range, 15)
    w, zeta = modal_damping(s)
    w_mesh = 2 * math.pi * s.mesh_frequency(rpm)
    T = 2 * math.pi / w_mesh
    assert radius == pytest.approx(math.exp(-zeta[0] * w[0] * T), abs=2e-5)
    assert rho == pytest.approx((w[0] * math.sqrt(1 - zeta[0] ** 2) / w_mesh) % 1.0, abs=2e-4)
