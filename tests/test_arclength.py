"""Pseudo-arclength continuation in speed (dytem_fast.arclength): through both folds of
System A's resonance in one pass, the three coexisting orbits inside the hysteresis
band, the fold and period-doubling speeds where a multiplier crosses +1 or -1, and the
exact multipliers of a linear system along the arc.

References are independent of the arc: the quasi-static continuation sweep (its up,
down and middle orbits, found by Newton at fixed speeds), the exact multipliers of a
linear system, and the sign of the multipliers of fixed-speed shooting on either side.
"""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.arclength import arclength_continuation, solutions_at
from dytem_fast.continuation import continuation_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel.pack import initial_state, params_vector
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast.periodmap import floquet, reduction

from test_shooting import _linear_multipliers

INSIDE = 9500.0  # a speed inside A's hysteresis band (low, middle and high orbits)


@pytest.fixture(scope="module")
def arc_a(presets):
    """System A from the low branch at 9000 rpm, up: the low branch, its fold, the
    unstable middle branch down to the high branch's fold, and the high branch up."""
    return arclength_continuation(presets["A"], 9000.0, rpm_min=5500.0, rpm_max=10100.0)


def _ends(df, kind):
    return [e for e in df.attrs["branch_ends"] if e["kind"] == kind]


def test_arc_passes_both_folds_in_one_pass(arc_a):
    rpm = arc_a["rpm"].to_numpy()
    assert arc_a.attrs["stop_reason"] == "the speed left the range"
    assert rpm[-1] > 10100.0  # ended on the high branch, above the range
    folds = _ends(arc_a, "fold")
    assert len(folds) == 2
    upper, lower = sorted(folds, key=lambda e: -e["rpm"])
    # the speed turns at each fold: the arc's extreme speeds between them
    i_top = int(np.argmax(rpm[: len(rpm) // 2]))
    assert upper["rpm"] == pytest.approx(rpm[i_top], abs=2.0)
    assert lower["rpm"] == pytest.approx(rpm.min(), abs=2.0)
    for e in folds:  # the crossing multiplier is +1 at the located point
        assert e["multiplier_imag"] == 0.0 and abs(e["multiplier_real"] - 1.0) < 2e-3
    # stable - unstable - stable: the middle branch is the saddle (a real multiplier > 1)
    stable = arc_a["stable"].to_numpy()
    assert stable[0] and stable[-1] and not stable[i_top + 2: np.argmin(rpm)].any()


def test_upper_fold_lies_where_the_up_sweep_jumps(presets, arc_a):
    """The up sweep at fixed speeds (50 rpm steps) ends its low branch between the last
    speed with a low orbit and the next, where it jumps: the fold lies in between."""
    up = continuation_sweep(presets["A"], np.arange(9900.0, 10051.0, 50.0), direction="up",
                            threads=2)
    jumps = up.attrs["jump_speeds"]
    assert len(jumps) == 1
    fold = max(e["rpm"] for e in _ends(arc_a, "fold"))
    assert jumps[0]["rpm"] < fold < jumps[0]["to_rpm"]


def test_three_orbits_inside_the_hysteresis_band_are_the_sweeps_up_down_and_middle(presets, arc_a):
    """At 9500 rpm the arc crosses the speed three times; polished by Newton there, the
    three orbits are the continuation sweep's up (low), middle and down (high) orbits."""
    a = presets["A"]
    sols = solutions_at(arc_a.attrs["maps"], arc_a.attrs["arc"], INSIDE)
    assert len(sols) == 3
    sweep = continuation_sweep(a, np.arange(9000.0, 10251.0, 250.0), direction="both",
                               threads=2)
    st = Settings(start="shooting")
    red = reduction(params_vector(a, INSIDE, st), initial_state(a, st))
    here = sweep["rpm"] == INSIDE
    ref = {b: red.coords(sweep.attrs["orbit_states"][np.flatnonzero(here & (sweep["branch"] == b))[0]])
           for b in ("up", "middle", "down")}
    for sol, b in zip(sols, ("up", "middle", "down")):  # arc order: low, middle, high
        assert np.linalg.norm(sol.u - ref[b]) < 1e-4, b
    # stability: the middle orbit is a saddle (one real multiplier > 1)
    row = sweep[here & (sweep["branch"] == "middle")].iloc[0]
    assert not row["stable"]


def test_period_doublings_of_b_where_a_multiplier_crosses_minus_one(presets):
    """System B's period-1 orbit between 6300 and 6500 rpm: stable at 6300 and 6500,
    a real multiplier below -1 at 6350-6450 (fixed-speed shooting): the arc reports two
    period doublings, one in each interval, with the multiplier -1 there."""
    b = presets["B"]
    arc = arclength_continuation(b, 6250.0, rpm_min=6200.0, rpm_max=6550.0, step=25.0)
    pds = sorted(e["rpm"] for e in _ends(arc, "period-doubling"))
    assert len(pds) == 2
    for e in _ends(arc, "period-doubling"):
        assert abs(e["multiplier_real"] + 1.0) < 1e-2
    for rpm, flipped in ((6300.0, False), (6350.0, True), (6450.0, True), (6500.0, False)):
        mu = simulate(b, rpm, start="shooting", history=False).orbit.multipliers
        assert (np.real(mu) < -1.0).any() == flipped
    assert 6300.0 < pds[0] < 6350.0 and 6450.0 < pds[1] < 6500.0
    assert set(arc["response"]) == {"period-1"}


def test_multipliers_along_the_arc_of_a_linear_system_are_exact(presets):
    """Constant mesh stiffness, small harmonic STE: the branch has no end, and at every
    point (off the grid of speeds) the multipliers are exp(lambda T(rpm))."""
    s = presets["A"]
    k = s.mesh.mean_stiffness
    lin = s.replace(mesh=MeshTable.sinusoid(k, s.static_load, stiffness_amplitude=0.0,
                                            te_amplitude=0.02 * s.static_load / k, samples=512))
    arc = arclength_continuation(lin, 8000.0, rpm_min=7500.0, rpm_max=9000.0, step=200.0,
                                 rtol=1e-8, atol=1e-15, shooting={"tol": 1e-9})
    assert arc.attrs["branch_ends"] == []
    assert arc["stable"].all() and len(arc) >= 4
    for q in arc.attrs["arc"].points[1:4]:
        ref = _linear_multipliers(lin, q.rpm)
        mu, _ = floquet(q.dg)
        for z in ref:
            assert np.min(np.abs(mu - z)) <= 1e-5


@pytest.mark.parametrize("kwargs,key", [
    ({"direction": "sideways"}, "direction"),
    ({"step": 0.0}, "step"),
    ({"rpm_min": 9500.0}, "rpm_start"),
    ({"max_points": 1}, "max_points"),
])
def test_bad_arguments_are_refused(presets, kwargs, key):
    args = dict(rpm_min=8000.0, rpm_max=10000.0)
    args.update(kwargs)
    with pytest.raises(ValidationError) as e:
        arclength_continuation(presets["A"], 9000.0, **args)
    assert e.value.key == key
