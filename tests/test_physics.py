"""Physics of the model against the paper, analytic solutions and the hand-written
reference model of conftest.py (MODEL.md sections 2-5, 8-10)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast import simulate, sweep
from dytem_fast.errors import ValidationError
from dytem_fast.mesh.table import MeshTable
from dytem_fast.modes import matrices, natural_frequencies
from dytem_fast.presets import TABLE2_FREQUENCIES


# ================================================================ Table 2 (the paper)
@pytest.mark.parametrize("name", "ABCDE")
def test_table2_natural_frequencies(presets, name):
    # The paper prints its frequencies to 3-5 digits, computed from lb-in data; our SI
    # conversion and the mean stiffness 1.477e6 lb/in reproduce them within 0.5 %
    # (largest deviation: system B, 8409 vs 8400 rad/s, 0.11 %).
    w = natural_frequencies(presets[name])
    assert w.shape == (6,)
    assert np.all(np.diff(w) >= 0)
    assert w[0] < 1e-3 * w[1]  # the rigid-body mode
    paper = np.array(TABLE2_FREQUENCIES[name])
    got = w[1:1 + paper.size]
    assert np.allclose(got, paper, rtol=5e-3), (got, paper)
    if name in "AB":  # "omega4, omega5 very high": the stiff-bearing modes, > 1e6 rad/s
        assert w[4] > 1e6


@pytest.mark.parametrize("name", "AC")
def test_modes_matrices_match_reference(presets, Ref, name):
    # modes.matrices against matrices written row by row from eq. 1-6 (conftest)
    s = presets[name]
    k = s.mesh.mean_stiffness
    M, K, C = matrices(s, k)
    Mr, Kr, Cr, _ = Ref(s, 1000.0).matrices(k)
    for got, want in ((M, Mr), (K, Kr), (C, Cr)):
        assert np.allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())
    # and the frequencies of the reference's own eigenproblem
    w_ref = np.sqrt(np.clip(np.sort(np.linalg.eigvals(np.linalg.solve(Mr, Kr)).real), 0, None))
    assert np.allclose(natural_frequencies(s)[1:], w_ref[1:], rtol=1e-8)


# ================================================================ static equilibrium
@pytest.mark.parametrize("name", "AC")
@pytest.mark.parametrize("model", ["dytem", "dyte"])
@pytest.mark.parametrize("solver", ["adaptive", "fixed"])
def test_static_equilibrium(presets, name, model, solver):
    """Constant stiffness and constant STE, started from the static deflections: nothing
    moves. The only motion is round-off: the DTE R1 th1 - R2 th2 ~ 3e-3 m is a difference
    of two O(1e-3) numbers near 9e-6, so mesh-force noise of ~1e-11 W0 is expected (we
    accept 1e-9 W0). The bearing forces of system A carry k1 = 3.5e12 N/m times y1 ~ 7e-10 m,
    where the same round-off is amplified (accept 1e-7 relative; measured 1.4e-8)."""
    s = presets[name]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    st = s.with_mesh(MeshTable.sinusoid(k, w0, stiffness_amplitude=0.0, te_amplitude=0.0))
    r = simulate(st, 8000.0, model=model, solver=solver, settle_cycles=20, record_cycles=5)
    m, h = r.metrics, r.history
    assert m["status"] == "ok"
    assert m["max_mesh_force"] == pytest.approx(w0, rel=1e-9)
    assert m["min_mesh_force"] == pytest.approx(w0, rel=1e-9)
    assert m["mean_mesh_force"] == pytest.approx(w0, rel=1e-9)
    assert m["dte_pp"] < 1e-9 * w0 / k
    assert m["df_force"] == pytest.approx(1.0, rel=1e-9)
    assert m["separation_fraction"] == 0 and m["backside_fraction"] == 0
    assert set(h.regime.unique()) == {1}
    assert m["max_bearing_force_pinion"] == pytest.approx(w0, rel=1e-7)
    assert m["max_bearing_force_gear"] == pytest.approx(w0, rel=1e-7)
    # the static DTE: delta = x_s = W0/k plus the bearing deflections W0/k1 + W0/k2
    # (x = delta - (y2 - y1), MODEL.md eq. 8); DYTE has no bearings.
    x_static = w0 / k
    if model == "dytem":
        x_static += w0 / s.bearing_stiffness_pinion + w0 / s.bearing_stiffness_gear
        assert m["max_shaft_torque_pinion"] == pytest.approx(s.drive_torque, rel=1e-9)
        assert m["max_shaft_torque_gear"] == pytest.approx(s.load_torque_value, rel=1e-9)
    else:
        assert math.isnan(m["max_shaft_torque_pinion"])
    assert h.dte.to_numpy() == pytest.approx(x_static, rel=1e-9)


# ============================================================ linear frequency response
# 4000 rpm caught the table look-up extrapolating just below a period boundary (a spike
# of +30 % of the dynamic mesh force at every cycle start; fixed in kernel.rhs.lookup).
FRF_SPEEDS = [4000.0, 8000.0, 10650.0, 13000.0, 16000.0]


def _linear_response(s, Ref, rpm):
    """(reference model, W0, forcing amplitude, DTE amplitude, mesh-force amplitude) of
    the linearised system driven by the table's cosine STE (see the test below)."""
    ref, w0, amp, _, _, x_amp, w_amp = linear_solution(s, Ref, rpm)
    return ref, w0, amp, x_amp, w_amp


def linear_solution(s, Ref, rpm):
    """As :func:`_linear_response`, with the forcing frequency w (rad/s) and the complex
    amplitudes Q of the states: (ref, W0, A, w, Q, DTE amplitude, mesh-force amplitude)
    (also used by test_asymmetric)."""
    ref = Ref(s, rpm)
    k = s.mesh.mean_stiffness
    w0 = s.static_load
    te = s.mesh.static_te
    amp = 0.5 * (te.max() - te.min()) * np.sinc(1.0 / s.mesh.samples) ** 2
    M, K, C, g = ref.matrices(k)
    w = 2 * math.pi * ref.fm
    Q = np.linalg.solve(K - w * w * M + 1j * w * C, g * k * amp)
    x_amp = abs(ref.R1 * Q[1] - ref.R2 * Q[2])
    c_mesh = 2 * ref.zeta * math.sqrt(k * ref.me)
    w_amp = abs(k * (g @ Q - amp) + 1j * w * c_mesh * (g @ Q))
    return ref, w0, amp, w, Q, x_amp, w_amp


@pytest.mark.parametrize("rpm", [4000.0, 10650.0])
def test_linear_frequency_response_fixed_step(linear_c, Ref, rpm):
    """The fixed-step solver (8 substeps per output, 100 outputs per cycle) against the
    same analytic response, away from and at the mesh resonance: an independent check of
    the fixed mode (its own convergence test compares it with itself). Tolerances as
    below (1e-4 RMS, 1e-3 peaks): the step error, (w h)^5 with w h <= 0.03, is far below."""
    s = linear_c
    ref, w0, amp, x_amp, w_amp = _linear_response(s, Ref, rpm)
    r = simulate(s, rpm, settle_cycles=int(math.ceil(0.03 * ref.fm)), record_cycles=10,
                 points_per_cycle=100, solver="fixed", substeps=8, history=False)
    m = r.metrics
    assert m["status"] == "ok" and m["separation_fraction"] == 0
    assert m["dte_rms"] * math.sqrt(2) == pytest.approx(x_amp, rel=1e-4)
    assert m["max_mesh_force"] - w0 == pytest.approx(w_amp, rel=1e-3)


@pytest.mark.parametrize("rpm", FRF_SPEEDS)
def test_linear_frequency_response(linear_c, Ref, rpm):
    """Constant stiffness k, STE x_s = W0/k + A cos(w t), in contact throughout: the
    steady response is that of M q'' + C q' + K q = g k x_s(t) (W = W0 + k (delta - x_s)
    + c delta', delta = g.q; x_s' does not enter W, MODEL.md section 3), so
    Q = (K - w^2 M + i w C)^-1 g k A and the DTE amplitude is |R1 Q_th1 - R2 Q_th2|.

    The table holds 512 samples of the cosine with linear interpolation; the fundamental
    of that piecewise-linear wave is A sinc^2(1/512) (1.3e-5 below A), used as the forcing
    amplitude. Speeds span the mesh resonance of system C (27 890 rad/s <-> 10 653 rpm,
    where the DTE is 5.4 A). The shaft damping ratio is 0.2 (fixture `linear_c`) and
    the run settles for 30 ms, i.e. 5 e-folds of the slowest shaft mode.

    Tolerances: the RMS of a sampled sinusoid over whole cycles is exact, so sqrt(2) RMS
    is held to 1e-4 (measured <= 1.5e-6, the rtol 1e-8 solution error and the remaining
    transient). Peak values sampled at 100 points per cycle under-read the peak by at most
    1 - cos(pi/100) = 4.9e-4: held to 1e-3 for the DTE peak-to-peak/2 and for the mesh
    force max and min about W0.
    """
    s = linear_c
    ref, w0, amp, x_amp, w_amp = _linear_response(s, Ref, rpm)
    assert w_amp < 0.5 * w0  # far from separation: the linear model applies

    r = simulate(s, rpm, settle_cycles=int(math.ceil(0.03 * ref.fm)), record_cycles=10,
                 points_per_cycle=100, rtol=1e-8, atol=1e-15)
    m = r.metrics
    assert m["status"] == "ok" and m["separation_fraction"] == 0
    print(f"{rpm} rpm: DTE/A = {x_amp / amp:.4f}, rms err {m['dte_rms'] * 2 ** 0.5 / x_amp - 1:.2e},"
          f" pp err {m['dte_pp'] / 2 / x_amp - 1:.2e}, W err {(m['max_mesh_force'] - w0) / w_amp - 1:.2e}")
    assert m["dte_rms"] * math.sqrt(2) == pytest.approx(x_amp, rel=1e-4)
    assert m["dte_pp"] / 2 == pytest.approx(x_amp, rel=1e-3)
    assert m["max_mesh_force"] - w0 == pytest.approx(w_amp, rel=1e-3)
    assert w0 - m["min_mesh_force"] == pytest.approx(w_amp, rel=1e-3)
    assert m["settled"]


# ===================================================== solver and method cross-checks
def test_fixed_and_adaptive_agree_nonlinear(presets):
    """System A at 11 000 rpm: contact loss on 32 % of the output points (non-linear).
    Fixed steps (32 per output interval, h w_bearing = 0.26 for the 1.9e6 rad/s bearing
    modes) and the adaptive solver at rtol 1e-9 give the same peak force and dynamic
    factor within 1e-5 (measured 5e-8), the same separation share (both count
    the same 500 points), and DTE peak-to-peak within 1e-5."""
    s = presets["A"]
    kw = dict(settle_cycles=60, record_cycles=10, history=False)
    a = simulate(s, 11000.0, rtol=1e-9, **kw).metrics
    f = simulate(s, 11000.0, solver="fixed", substeps=32, **kw).metrics
    assert a["status"] == f["status"] == "ok"
    assert a["separation_fraction"] > 0.1  # the case is non-linear
    for key in ("df_force", "df_pinion", "max_mesh_force", "dte_pp"):
        assert f[key] == pytest.approx(a[key], rel=1e-5), key
    assert f["max_bearing_force_pinion"] == pytest.approx(a["max_bearing_force_pinion"], rel=1e-5)
    assert f["separation_fraction"] == a["separation_fraction"]


def test_ste_and_approximate_agree_at_constant_stiffness(presets):
    """With constant k_m the approximate method's k = 1/mean(1/k_m) and c = 2 zeta
    sqrt(m_e/C) equal the STE method's: the same equations. A strongly non-linear case
    (harmonic STE 1.5 W0/k, separation) must then agree to the solver tolerance (rtol
    1e-9; accept 1e-6 relative)."""
    s = presets["C"]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    sn = s.with_mesh(MeshTable.sinusoid(k, w0, te_amplitude=1.5 * w0 / k))
    kw = dict(settle_cycles=40, record_cycles=10, rtol=1e-9, history=False)
    a = simulate(sn, 10000.0, method="ste", **kw).metrics
    b = simulate(sn, 10000.0, method="approximate", **kw).metrics
    assert a["separation_fraction"] > 0.05
    for key in ("df_force", "max_mesh_force", "min_mesh_force", "dte_pp", "dte_rms",
                "max_bearing_force_pinion", "separation_fraction", "backside_fraction"):
        assert b[key] == pytest.approx(a[key], rel=1e-6, abs=1e-12), key


def test_approximate_method_differs_with_varying_stiffness(presets):
    # ... and with the paper's rectangular wave the two methods are different models:
    # the switch really selects the method (guards against a method flag being ignored).
    s = presets["A"]
    kw = dict(settle_cycles=60, record_cycles=10, history=False)
    a = simulate(s, 11000.0, method="ste", **kw).metrics
    b = simulate(s, 11000.0, method="approximate", **kw).metrics
    assert abs(a["max_mesh_force"] - b["max_mesh_force"]) > 1e-3 * s.static_load


@pytest.mark.parametrize("rpm", [6000.0, 8000.0, 14000.0, 16000.0])
def test_dyte_close_to_dytem_for_stiff_bearings(presets, rpm):
    """MODEL.md section 9, Fig. 5: for system A (stiff bearings and the shafts' modes far
    below the mesh mode) the 1-DOF DYTE model and the 6-DOF model give nearly the same
    dynamic factors away from the jump near 11 000-12 000 rpm. 'Nearly': within 3 %
    (measured < 1 %)."""
    s = presets["A"]
    kw = dict(settle_cycles=100, record_cycles=10, history=False)
    a = simulate(s, rpm, model="dytem", **kw).metrics
    b = simulate(s, rpm, model="dyte", **kw).metrics
    assert b["df_force"] == pytest.approx(a["df_force"], rel=0.03)
    assert b["dte_pp"] == pytest.approx(a["dte_pp"], rel=0.03)


def test_paper_qualitative_trends(presets):
    """MODEL.md section 9, over 8000-16000 rpm in steps of 250:
    softer bearings (C) move the dynamic-factor peak to a lower speed than A and lower it;
    much softer bearings (D) move the major peak above A's; ten times the bearing damping
    (E) lowers C's peak; with stiff bearings (A) the bearing force stays close to the mesh
    force (within 12 %: ringing of the bearing after the stiffness jumps), with compliant
    ones (C) it differs considerably (by more than 25 % somewhere)."""
    rpms = np.arange(8000.0, 16001.0, 250.0)
    res = sweep({k: presets[k] for k in "ACDE"}, rpms, settle_cycles=100, record_cycles=10)
    df, ratio = {}, {}
    for name in "ACDE":
        rows = res[res["system"] == name].sort_values("rpm")
        df[name] = rows["df_force"].to_numpy()
        ratio[name] = (rows["max_bearing_force_pinion"] / rows["max_mesh_force"]).to_numpy()
    peak = {k: rpms[np.argmax(v)] for k, v in df.items()}
    assert peak["C"] < peak["A"] < peak["D"]
    assert df["C"].max() < df["A"].max()
    assert df["E"].max() < df["C"].max()
    assert np.all(np.abs(ratio["A"] - 1) < 0.12)
    assert np.max(np.abs(ratio["C"] - 1)) > 0.25


# ======================================================================== bad inputs
BAD_FIELDS = [
    ("shaft_stiffness_pinion", -1.0), ("shaft_stiffness_gear", 0.0),
    ("bearing_stiffness_pinion", float("nan")), ("bearing_stiffness_gear", float("inf")),
    ("mass_pinion", 0.0), ("mass_gear", -1.0), ("mass_pinion", float("nan")),
    ("inertia_drive", 0.0), ("inertia_pinion", -1e-3), ("inertia_gear", float("inf")),
    ("inertia_load", float("nan")),
    ("bearing_damping_pinion", -1.0), ("bearing_damping_gear", float("-inf")),
    ("shaft_damping_ratio", -0.1), ("mesh_damping_ratio", -0.1), ("mesh_damping", -5.0),
    ("shaft_damping_pinion", -1.0), ("backlash", -1e-6), ("backlash", float("nan")),
    ("drive_torque", 0.0), ("base_radius_pinion", -0.01),
    ("teeth_pinion", 0), ("teeth_gear", 2.5), ("teeth_pinion", True),
    ("load_torque", 100.0),  # unbalanced: TD R2 != TL R1
]


@pytest.mark.parametrize("key,value", BAD_FIELDS)
def test_bad_system_values_are_refused(presets, key, value):
    s = presets["C"]
    with pytest.raises(ValidationError) as exc:
        s.replace(**{key: value})
    assert exc.value.key == key
    assert key in str(exc.value)


@pytest.mark.parametrize("key,value", [
    ("bearing_stiffness", -1.0), ("bearing_damping", -1.0), ("shaft_stiffness", 0.0),
    ("mesh_stiffness", float("nan")), ("shaft_stiffness_pinion", "3 kg"),
    ("bearing_stiffness", "lots"),
])
def test_bad_override_values_are_refused(presets, key, value):
    with pytest.raises(ValidationError) as exc:
        presets["C"].replace(**{key: value})
    # an alias may report the field it sets (bearing_stiffness -> bearing_stiffness_pinion)
    assert key in str(exc.value) or exc.value.key.startswith(key)


def test_unknown_replace_key(presets):
    with pytest.raises(ValidationError) as exc:
        presets["C"].replace(bearing_stifness=1e9)
    assert exc.value.key == "bearing_stifness"
    assert "bearing_stifness" in str(exc.value) and "bearing_stiffness" in str(exc.value)


@pytest.mark.parametrize("key,value", [
    ("solver", "foo"), ("method", "exact"), ("model", "dytem6"), ("start", "cold"),
    ("rtol", -1.0), ("rtol", 0.0), ("rtol", 1e-16), ("atol", float("nan")),
    ("max_step", 0.0), ("substeps", 0), ("substeps", 2.5), ("settle_cycles", -1),
    ("record_cycles", 0), ("points_per_cycle", 1), ("max_steps", 0), ("max_steps", True),
    ("locate_switches", "yes"), ("breakpoints", 1),
])
def test_bad_settings_are_refused(presets, key, value):
    with pytest.raises(ValidationError) as exc:
        simulate(presets["C"], 6000.0, **{key: value})
    assert exc.value.key == key and key in str(exc.value)


@pytest.mark.parametrize("rpm", [0.0, -100.0, float("nan"), float("inf"), "6000", True])
def test_bad_rpm_is_refused(presets, rpm):
    with pytest.raises(ValidationError) as exc:
        simulate(presets["C"], rpm)
    assert exc.value.key == "rpm" and "rpm" in str(exc.value)
