"""The kernel's in-loop bookkeeping of non-linear runs against a history recorded
independently: ``settled``, ``settle_change``, the separation and back-side fractions,
the regime switch count and the window's extremes.

The history comes from a second run of the same trajectory that records both windows:
``settle_cycles = S - R, record_cycles = 2 R`` integrates the same (S + R) mesh cycles
with the same steps (output points never shape the adaptive steps: they come from the
dense output), so its history holds the comparison window (first R cycles) and the
recording window (last R cycles) of the run ``settle_cycles = S, record_cycles = R``,
and the two runs agree to the bit where their windows overlap. The metrics of the
first run are then recomputed from that history with numpy (issue 16: on linear runs
taking the wrong points into the comparison window does not change the extremes, so
only runs that separate or collide check it).
"""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.options import SETTLED_TOLERANCE
from dytem_fast.mesh.table import MeshTable

PPC = 50


def _impact(presets):
    """System C with a harmonic STE of 2 W0/k and backlash 2 W0/k: separation and
    back-side impacts every cycle (as test_scipy_agreement)."""
    s = presets["C"]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    return s.replace(mesh=MeshTable.sinusoid(k, w0, te_amplitude=2.0 * w0 / k, samples=64),
                     backlash=2.0 * w0 / k)


#: (name, system builder, rpm, settle S, record R, start): separating and colliding points.
#: C at 10 650 rpm (the mesh resonance) separates and is settled after 100 cycles (and
#: after 30); A from a transient start and the impact case after 6 cycles separate and
#: are not; B at 6300 rpm stays in contact and is not settled (lightly damped shaft
#: modes); the impact cases collide on the back side every cycle.
CASES = [
    ("C-10650", lambda p: p["C"], 10650.0, 100, 20, "steady"),
    ("C-10650-short", lambda p: p["C"], 10650.0, 30, 10, "steady"),
    ("B-6300", lambda p: p["B"], 6300.0, 100, 20, "steady"),
    ("A-12000-transient", lambda p: p["A"], 12000.0, 60, 20, "transient"),
    ("impact-8000", _impact, 8000.0, 40, 10, "steady"),
    ("impact-8000-short-settle", _impact, 8000.0, 6, 10, "steady"),
]


@pytest.fixture(scope="module", params=CASES, ids=[c[0] for c in CASES])
def pair(request, presets):
    name, build, rpm, settle, record, start = request.param
    s = build(presets)
    run = simulate(s, rpm, settle_cycles=settle, record_cycles=record, start=start,
                   points_per_cycle=PPC)
    pre = max(0, settle - record)
    both = simulate(s, rpm, settle_cycles=pre, record_cycles=settle + record - pre,
                    start=start, points_per_cycle=PPC)
    assert run.metrics["status"] == both.metrics["status"] == "ok"
    return name, s, run, both, settle - pre, record


def test_second_run_is_the_same_trajectory(pair):
    """The premise: the long history's last R cycles are the first run's history, bit
    for bit, and both runs took the same steps."""
    _, _, run, both, n_cmp, record = pair
    tail = both.history.iloc[n_cmp * PPC:].reset_index(drop=True)
    assert len(tail) == len(run.history) == record * PPC
    for col in ("time", "mesh_force", "dte", "y_pinion", "y_gear", "regime"):
        np.testing.assert_array_equal(tail[col].to_numpy(), run.history[col].to_numpy())
    for key in ("steps", "rejected_steps", "rhs_evals", "located_switches"):
        assert run.metrics[key] == both.metrics[key], key


def test_settled_and_settle_change_from_the_history(pair):
    """settle_change = max(|max W - max W_cmp|, |min W - min W_cmp|) / W0 over the
    recording window and the comparison window (its own R cycles before it, or all the
    settle cycles if there are fewer), settled = settle_change <= 1 %."""
    name, s, run, both, n_cmp, record = pair
    w = both.history.mesh_force.to_numpy()
    cmp_w, rec_w = w[:n_cmp * PPC], w[n_cmp * PPC:]
    w0 = s.static_load
    change = max(abs(rec_w.max() - cmp_w.max()), abs(rec_w.min() - cmp_w.min())) / w0
    m = run.metrics
    print(f"{name}: settle_change {m['settle_change']:.3e} (history {change:.3e}), "
          f"settled {m['settled']}, separation {m['separation_fraction']:.3f}, "
          f"backside {m['backside_fraction']:.3f}")
    assert m["settle_change"] == pytest.approx(change, rel=1e-12, abs=1e-15)
    assert m["settled"] == (change <= SETTLED_TOLERANCE)


def test_expected_settled_flags(pair):
    """Both outcomes occur among the separating cases, clear of the 1 % threshold (so a
    bookkeeping bug that moves the flag is seen): C at 10 650 rpm settled (change 5e-4;
    with the comparison window started at the first output point instead it reads 0.19
    and False), A from rest and the impact case after 6 cycles not."""
    name, _, run, _, _, _ = pair
    expected = {"C-10650": True, "C-10650-short": True, "B-6300": False,
                "A-12000-transient": False, "impact-8000-short-settle": False}
    if name in expected:
        assert bool(run.metrics["settled"]) is expected[name]
    if name == "C-10650":
        assert run.metrics["settle_change"] < 2e-3
        assert run.metrics["separation_fraction"] > 0.1


def test_window_reductions_from_the_history(pair):
    """Fractions, switch count, extremes and mean over the recording window, from the
    history rows (regime 2 separation, 3 back-side contact; a switch is a change of
    regime between successive output points of the window)."""
    _, _, run, _, _, _ = pair
    h, m = run.history, run.metrics
    reg = h.regime.to_numpy()
    assert m["separation_fraction"] == np.mean(reg == 2)
    assert m["backside_fraction"] == np.mean(reg == 3)
    assert m["regime_switches"] == np.count_nonzero(np.diff(reg))
    w = h.mesh_force.to_numpy()
    assert m["max_mesh_force"] == w.max() and m["min_mesh_force"] == w.min()
    assert m["mean_mesh_force"] == pytest.approx(w.mean(), rel=1e-13)
    dte = h.dte.to_numpy()
    assert m["dte_pp"] == pytest.approx(np.ptp(dte), rel=1e-12)
    assert m["dte_rms"] == pytest.approx(np.std(dte), rel=1e-9)
    assert m["max_bearing_force_pinion"] == np.abs(h.bearing_force_pinion).max()
    assert m["max_bearing_force_gear"] == np.abs(h.bearing_force_gear).max()
    assert m["max_shaft_torque_pinion"] == np.abs(h.shaft_torque_pinion).max()
    assert m["max_shaft_torque_gear"] == np.abs(h.shaft_torque_gear).max()
    # regimes agree with the sign of the recorded force
    assert np.all(w[reg == 1] >= 0) and np.all(w[reg == 2] == 0) and np.all(w[reg == 3] < 0)


def test_the_cases_separate_and_collide(pair):
    """Non-vacuous: every case but B leaves contact, the impact cases hit the back side."""
    name, _, run, _, _, _ = pair
    m = run.metrics
    if name == "B-6300":
        return
    assert m["separation_fraction"] > 0.1 and m["regime_switches"] >= 2
    if name.startswith("impact"):
        assert m["backside_fraction"] > 0.05 and m["min_mesh_force"] < 0


def test_no_comparison_window_without_settle_cycles(presets):
    """settle_cycles = 0: there is no window before the recording one, so the run is
    not called settled and settle_change is NaN (not 0: nothing was compared); the
    window's first point is no switch (there is no point before it to switch from)."""
    r = simulate(presets["C"], 10650.0, settle_cycles=0, record_cycles=5)
    m = r.metrics
    assert m["status"] == "ok"
    assert bool(m["settled"]) is False
    assert np.isnan(m["settle_change"])
    reg = r.history.regime.to_numpy()
    assert m["regime_switches"] == np.count_nonzero(np.diff(reg)) > 0


def test_a_failed_point_is_not_settled(presets):
    """A run stopped by its step budget inside the recording window has a comparison
    window and a partial recording one whose extremes may well agree: it must still not
    be called settled, and its metrics are NaN (pack.metrics_from_reductions)."""
    s = presets["C"]
    full = simulate(s, 10650.0, settle_cycles=30, record_cycles=10, history=False).metrics
    budget = full["steps"] + full["rejected_steps"] - 20  # stops in the last cycle
    r = simulate(s, 10650.0, settle_cycles=30, record_cycles=10, max_steps=budget)
    m = r.metrics
    assert m["status"] == "max_steps"
    assert len(r.history) > 9 * PPC  # it did record most of the window
    w = r.history.mesh_force.to_numpy()
    assert abs(w.max() - full["max_mesh_force"]) < 0.01 * s.static_load  # would pass the test
    assert not m["settled"]
    for key in ("df_pinion", "max_mesh_force", "separation_fraction"):
        assert np.isnan(m[key]), key
