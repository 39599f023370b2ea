"""Order amplitudes (issue 11): dytem_fast.spectra on recorded signals and the kernel's
in-loop order sums (columns dte_order_*, force_order_*), against signals of known
harmonics and the linear frequency response of the linearised systems A-E."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast import simulate, sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L, output as KO
from dytem_fast.kernel.pack import order_amplitudes as kernel_amplitudes, order_columns
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast.modes import natural_frequencies
from dytem_fast.spectra import order_amplitudes, response_orders, spectrum

#: a test signal: mean, and (order, amplitude, phase) of its harmonics
HARMONICS = [(0.5, 0.3, 0.4), (1.0, 2.0, -1.1), (2.0, 0.7, 2.5), (3.5, 0.05, 0.0), (5.0, 0.2, 1.0)]
MEAN = 40.0


def _signal(ppc: int, cycles: int) -> np.ndarray:
    t = np.arange(ppc * cycles) / ppc  # in mesh cycles
    return MEAN + sum(a * np.cos(2 * np.pi * k * t + p) for k, a, p in HARMONICS)


def test_known_harmonics_exact():
    """Every harmonic of the signal is returned with its amplitude to round-off, the other
    half orders are zero (whole number of periods: no leakage)."""
    x = _signal(50, 20)
    orders = np.arange(1, 11) / 2
    amp = order_amplitudes(x, 50, orders)
    expect = np.array([dict((k, a) for k, a, _ in HARMONICS).get(o, 0.0) for o in orders])
    np.testing.assert_allclose(amp, expect, rtol=0, atol=1e-13 * MEAN)
    o, a = spectrum(x, 50, max_order=5)
    np.testing.assert_allclose(o[::10], np.arange(1, 11) / 2 - 0.45)  # 1/20 steps from 0.05
    np.testing.assert_allclose(a[np.isin(np.round(o, 9), orders)], expect, atol=1e-13 * MEAN)


def test_kernel_accumulator_matches_known_harmonics():
    """output.accumulate_orders (the sweep's in-loop sums, cos/sin by rotation) on the
    same signal, folded point by point as the kernel's record() does."""
    ppc, cycles, n_half = 50, 20, 10
    x = _signal(ppc, cycles)
    red = np.zeros(L.R_ORD0 + 4 * n_half)
    for r, v in enumerate(x):
        KO.accumulate_orders(red, r, ppc, v - x[0], 3.0 * (v - MEAN))
    red[L.R_N] = x.size
    s = Settings(orders=5, record_cycles=cycles, points_per_cycle=ppc)
    cols = kernel_amplitudes(red, s, np.array([1.0]), np.array([L.OK]))
    for name, _, order in order_columns(5):
        expect = dict((k, a) for k, a, _ in HARMONICS).get(order, 0.0)
        scale = 3.0 if name.startswith("force") else 1.0
        assert cols[name][0] == pytest.approx(scale * expect, abs=1e-12 * MEAN), name


def test_leaking_windows_give_nan_and_are_refused():
    """An odd window cannot hold the half orders, a hunting period of 3 cycles needs a
    multiple of 3 (6 for half orders); history spectra refuse bins off the grid."""
    red = np.zeros((1, L.R_ORD0 + 8))
    s = Settings(orders=1)  # the window is the row's output points: R_N / points_per_cycle

    def window(cycles):
        red[0, L.R_N] = cycles * s.points_per_cycle
        return red

    out = kernel_amplitudes(window(3), s, np.array([1.0]), np.array([L.OK]))
    assert np.isnan(out["dte_order_0_5"][0]) and out["dte_order_1"][0] == 0.0
    out = kernel_amplitudes(window(4), s, np.array([3.0]), np.array([L.OK]))
    assert np.isnan(out["dte_order_1"][0]) and np.isnan(out["dte_order_0_5"][0])
    out = kernel_amplitudes(window(6), s, np.array([3.0]), np.array([L.OK]))
    assert out["dte_order_1"][0] == 0.0 and out["dte_order_0_5"][0] == 0.0
    with pytest.raises(ValidationError, match="orders"):
        order_amplitudes(np.ones(150), 50, [0.5])  # 3 cycles
    with pytest.raises(ValidationError, match="Nyquist"):
        order_amplitudes(np.ones(100), 10, [5])
    with pytest.raises(ValidationError, match="orders"):
        Settings(orders=-1)


def test_kernel_orders_equal_history_spectrum(presets):
    """The in-loop sums equal the FFT-free DFT of the recorded history (non-linear run:
    system C at 9000 rpm, near its separation regime)."""
    r = simulate(presets["C"], 9000, settle_cycles=40, record_cycles=20)
    h = response_orders(r)
    for k, order in enumerate(h["orders"]):
        lab = f"{int(order)}" if order == int(order) else f"{int(order)}_5"
        assert r.metrics[f"dte_order_{lab}"] == pytest.approx(h["dte"][k], rel=1e-9, abs=1e-18)
        assert r.metrics[f"force_order_{lab}"] == pytest.approx(h["mesh_force"][k], rel=1e-9, abs=1e-9)
    assert r.metrics["dte_order_1"] > 1e-6  # the mesh-frequency response is there


def test_shooting_rows_have_order_columns_of_their_recorded_window(presets):
    """A shooting point records its orbit over record_cycles (history kept): its in-loop
    order sums equal the DFT of that history. A continuation row, recorded over the orbit's
    one-cycle period, has the integer orders (the same orbit: within 1e-6 of the shooting
    point, and within 1e-3 of a long time march) and NaN half orders (a one-cycle window
    cannot hold a subharmonic)."""
    from dytem_fast.continuation import continuation_sweep

    r = simulate(presets["C"], 9000, start="shooting", record_cycles=4)
    assert r.metrics["converged"] and r.metrics["orbit_cycles"] == 1
    h = response_orders(r)
    for k, order in enumerate(h["orders"]):
        lab = f"{int(order)}" if order == int(order) else f"{int(order)}_5"
        assert r.metrics[f"dte_order_{lab}"] == pytest.approx(h["dte"][k], rel=1e-9, abs=1e-18)
        assert r.metrics[f"force_order_{lab}"] == pytest.approx(h["mesh_force"][k], rel=1e-9, abs=1e-9)
    df = continuation_sweep({"C": presets["C"]}, [8900.0, 9000.0], direction="up", threads=1)
    row = df[df["rpm"] == 9000.0].iloc[0]
    assert row["converged"] and row["orbit_cycles"] == 1
    for order in ("1", "2", "3"):
        assert row[f"dte_order_{order}"] == pytest.approx(r.metrics[f"dte_order_{order}"], rel=1e-6)
        assert math.isnan(row[f"dte_order_{int(order) - 1}_5"])
    march = simulate(presets["C"], 9000, settle_cycles=400, record_cycles=10, history=False)
    assert row["dte_order_1"] == pytest.approx(march.metrics["dte_order_1"], rel=1e-3)


@pytest.mark.parametrize("name", "ABCDE")
def test_order_1_against_linear_frequency_response(presets, Ref, name):
    """Each system linearised (constant mean stiffness, STE x_s = W0/k + A cos(2 pi f_m t),
    A = 0.02 W0/k: always in contact), at 9000 rpm: the sweep's DTE order-1 amplitude
    against |R1 Q_th1 - R2 Q_th2| of Q = (K - w^2 M + i w C)^-1 g k A, within 1 % (the issue's
    tolerance; measured far below it), and the other orders vanish (a linear response has
    no harmonics of a cosine forcing). Shaft damping 0.2 so the start's free vibration dies
    in the settling time, 8 e-folds of the slowest mode; the reference uses the same."""
    s0 = presets[name]
    k = s0.mesh.mean_stiffness
    w0 = s0.static_load
    mesh = MeshTable.sinusoid(k, w0, te_amplitude=0.02 * w0 / k, samples=512)
    s = s0.replace(mesh=mesh, shaft_damping_ratio=0.2)
    rpm = 9000.0
    ref = Ref(s, rpm)
    amp = 0.02 * w0 / k * np.sinc(1.0 / 512) ** 2  # fundamental of the interpolated cosine
    M, Km, C, g = ref.matrices(k)
    w = 2 * math.pi * ref.fm
    Q = np.linalg.solve(Km - w * w * M + 1j * w * C, g * k * amp)
    x_amp = abs(ref.R1 * Q[1] - ref.R2 * Q[2])
    slowest = natural_frequencies(s)[1]
    settle = int(math.ceil(8 / (0.2 * slowest) * ref.fm))
    df = sweep(s, [rpm], settle_cycles=settle, record_cycles=20, rtol=1e-8, atol=1e-15,
               threads=1)
    row = df.iloc[0]
    assert row["status"] == "ok" and row["separation_fraction"] == 0
    print(f"{name}: DTE order 1 {row['dte_order_1']:.6e} m, linear {x_amp:.6e} m, "
          f"err {row['dte_order_1'] / x_amp - 1:.2e}")
    assert row["dte_order_1"] == pytest.approx(x_amp, rel=0.01)
    assert row["dte_order_2"] < 1e-3 * x_amp and row["dte_order_0_5"] < 1e-3 * x_amp
    assert df.attrs["units"]["dte_order_1"] == "m" and df.attrs["units"]["force_order_2"] == "N"


def test_orders_setting_chooses_columns(presets):
    """orders = 2 gives 4 half orders x 2 signals; orders = 0 none; existing columns the
    same bits either way."""
    s = presets["A"]
    a = sweep(s, [8000.0], settle_cycles=5, record_cycles=4, orders=2, threads=1)
    b = sweep(s, [8000.0], settle_cycles=5, record_cycles=4, orders=0, threads=1)
    cols = [c for c in a.columns if "_order_" in c]
    assert cols == ["dte_order_0_5", "dte_order_1", "dte_order_1_5", "dte_order_2",
                    "force_order_0_5", "force_order_1", "force_order_1_5", "force_order_2"]
    assert not [c for c in b.columns if "_order_" in c]
    common = [c for c in b.columns if c != "message"]
    for c in common:
        np.testing.assert_array_equal(a[c].to_numpy(), b[c].to_numpy(), err_msg=c)
