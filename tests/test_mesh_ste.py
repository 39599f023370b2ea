"""Separations, exact load-sharing solve, loaded STE, and the geometry-built mesh table."""

import math

import numpy as np
import pytest

from dytem_fast.errors import ValidationError
from dytem_fast.mesh.build import from_geometry, geometry_from_mapping
from dytem_fast.mesh.geometry import GearPair, kubo1991
from dytem_fast.mesh.ste import (GearErrors, Modifications, TipRelief, engagement_load_share, loaded_ste,
                                 solve_load_sharing)
from dytem_fast.mesh.stiffness import mesh_stiffness
from dytem_fast.mesh.table import MeshTable

W0 = 2295.3  # N, the static load of Özgüven 1991 (T_D = 954.8 lb in on R1 = 47 mm)


# --------------------------------------------------------------------- the solve
def test_solve_by_hand_pair_drops_out_then_shares():
    k = np.array([[1e8, 1e8]])
    e = np.array([[0.0, 30e-6]])
    x, f = solve_load_sharing(k, e, 1000.0)  # x = 1e-5 < 3e-5: the second pair stays open
    assert x[0] == pytest.approx(1e-5, rel=1e-12)
    np.testing.assert_allclose(f, [[1000.0, 0.0]], atol=1e-9)
    x, f = solve_load_sharing(k, e, 1e4)  # x = (1e4 + 1e8 * 3e-5) / 2e8
    assert x[0] == pytest.approx(6.5e-5, rel=1e-12)
    np.testing.assert_allclose(f, [[6500.0, 3500.0]], rtol=1e-12)


def test_solve_matches_bisection_on_random_cases():
    rng = np.random.default_rng(7)
    k = rng.uniform(1e7, 5e8, (300, 3)) * (rng.random((300, 3)) < 0.8)
    k[:, 0] = np.maximum(k[:, 0], 1e7)  # at least one pair on the path
    e = rng.normal(0, 20e-6, (300, 3))
    load = 3000.0
    x, f = solve_load_sharing(k, e, load)
    np.testing.assert_allclose(f.sum(axis=1), load, rtol=1e-10)
    assert np.all(f >= 0)
    assert np.all(f[(e >= x[:, None]) | (k == 0)] == 0)  # open pairs carry nothing
    for row in range(0, 300, 37):
        lo, hi = -1.0, 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if np.sum(k[row] * np.maximum(0, mid - e[row])) > load:
                hi = mid
            else:
                lo = mid
        assert x[row] == pytest.approx(lo, abs=1e-15)


def test_solve_refuses_bad_load():
    with pytest.raises(ValidationError) as info:
        solve_load_sharing([[1e8]], [[0.0]], -5.0)
    assert info.value.key == "static_load"


# ------------------------------------------------------------------ perfect gears
def test_perfect_gears_ste_is_load_over_stiffness_and_proportional_to_load():
    p = kubo1991()
    r = loaded_ste(p, W0, samples_per_cycle=100)
    assert r.period == 1
    np.testing.assert_allclose(r.static_te, W0 / r.loaded_stiffness, rtol=1e-12)
    np.testing.assert_allclose(r.loaded_stiffness, mesh_stiffness(p, r.phi), rtol=1e-12)
    np.testing.assert_allclose(r.force.sum(axis=1), W0, rtol=1e-12)
    r2 = loaded_ste(p, 2 * W0, samples_per_cycle=100)
    np.testing.assert_allclose(r2.static_te, 2 * r.static_te, rtol=1e-12)


def _short_relief(pair, amount, shape="linear"):
    """Tip relief on both gears starting where the mate's single contact ends (short relief)."""
    pinion_start = pair.path.D / pair.gear(1).base_radius
    gear_start = (pair.path.t1t2 - pair.path.B) / pair.gear(2).base_radius
    return Modifications(TipRelief(amount, pinion_start, shape), TipRelief(amount, gear_start, shape))


def test_tip_relief_lowers_ste_at_its_design_load_and_raises_it_far_from_it():
    p = kubo1991()
    ptp = lambda load, mods: loaded_ste(p, load, modifications=mods, samples_per_cycle=100).peak_to_peak  # noqa: E731
    amounts = np.arange(0, 31, 2) * 1e-6
    at_design = np.array([ptp(W0, _short_relief(p, c)) for c in amounts])
    best = int(np.argmin(at_design))
    assert 0 < best < len(amounts) - 1  # an optimum relief amount exists, inside the range
    assert at_design[best] < 0.4 * at_design[0]
    assert at_design[-1] > at_design[0]  # far too much relief is worse than none
    optimum = _short_relief(p, amounts[best])
    # far below the design load the relieved tips do not touch: the STE gets worse
    assert ptp(0.2 * W0, optimum) > 2 * ptp(0.2 * W0, None)
    # parabolic relief of the same amount removes less material: it needs more amount
    para = np.array([ptp(W0, _short_relief(p, c, "parabolic")) for c in amounts])
    assert np.argmin(para) >= best


def test_relieved_tips_unload_the_entering_pair():
    p = kubo1991()
    mods = _short_relief(p, 20e-6)
    xi = np.linspace(0, p.contact_ratio, 41)
    share = engagement_load_share(p, 0.3 * W0, xi, modifications=mods)
    assert share[0] == 0.0 and share[-1] == 0.0  # tips relieved by more than the deflection
    assert np.max(share) == pytest.approx(1.0)
    perfect = engagement_load_share(p, W0, xi)
    assert perfect[0] > 0.3 and np.all(perfect <= 1.0)
    np.testing.assert_allclose(perfect, perfect[::-1], rtol=1e-10)  # 1:1 pair


# ------------------------------------------------------------------------ errors
def test_pitch_errors_need_the_hunting_period():
    p = GearPair(z1=20, z2=30, module=3e-3, face_width=20e-3)
    pitch1 = np.zeros(20)
    pitch1[0] = 8e-6  # pinion tooth 0 recessed
    pitch2 = np.zeros(30)
    pitch2[0] = 8e-6  # gear tooth 0 recessed
    errs = GearErrors(pitch_error1=tuple(pitch1), pitch_error2=tuple(pitch2))
    n = 50
    r = loaded_ste(p, 2000.0, errors=errs, samples_per_cycle=n)
    assert r.period == math.lcm(20, 30) == 60
    x = r.static_te.reshape(60, n)
    perfect = loaded_ste(p, 2000.0, samples_per_cycle=n).static_te
    dev = np.abs(x - perfect).max(axis=1)
    # the pair entering at N meshes pinion tooth N mod 20 and gear tooth N mod 30; it is in
    # contact during cycles N and N + 1 (eps < 2)
    touched1 = {0, 1, 20, 21, 40, 41}
    touched2 = {0, 1, 30, 31}
    for c in range(60):
        assert (dev[c] > 1e-7) == (c in touched1 | touched2), c
    assert dev[0] > dev[20] and dev[0] > dev[30]  # both errors in the same pair at N = 0
    np.testing.assert_allclose(r.force.sum(axis=1), 2000.0, rtol=1e-12)


def test_a_deeply_recessed_flank_loses_contact():
    p = GearPair(z1=20, z2=30, module=3e-3, face_width=20e-3)
    pitch1 = np.zeros(20)
    pitch1[5] = 100e-6
    r = loaded_ste(p, 2000.0, errors=GearErrors(pitch_error1=tuple(pitch1)), samples_per_cycle=50)
    bad = (r.entry % 20 == 5) & (r.pair_stiffness > 0)
    alone = (r.pair_stiffness > 0).sum(axis=1) == 1
    # while another pair is on the path, the recessed pair N = 5, 25, 45 carries nothing ...
    assert np.all(r.force[bad & ~alone[:, None]] == 0.0)
    assert np.any(bad & ~alone[:, None])
    # ... in its single-contact zone the gears turn until it touches: it carries all of W0
    only = bad & alone[:, None]
    assert np.any(only)
    np.testing.assert_allclose(r.force[only], 2000.0, rtol=1e-12)
    rows = only.any(axis=1)
    np.testing.assert_allclose(r.static_te[rows], 100e-6 + 2000.0 / r.loaded_stiffness[rows], rtol=1e-12)
    np.testing.assert_allclose(r.force.sum(axis=1), 2000.0, rtol=1e-12)
    # in the double-contact zones of cycles 5, 25, 45 the previous pair works alone
    c5 = (np.mod(r.phi, 20) >= 5) & (np.mod(r.phi, 20) - 5 < p.contact_ratio - 1)
    assert np.all(r.loaded_stiffness[c5] < 0.7 * r.geometric_stiffness[c5])


def test_runout_adds_a_rigid_shift_and_profile_slope_keeps_one_cycle():
    p = GearPair(z1=20, z2=30, module=3e-3, face_width=20e-3)
    errs = GearErrors(runout1=5e-6, runout_phase1=0.3)
    r = loaded_ste(p, 2000.0, errors=errs, samples_per_cycle=40)
    perfect = np.tile(loaded_ste(p, 2000.0, samples_per_cycle=40).static_te, 60)
    np.testing.assert_allclose(r.static_te - perfect, 5e-6 * np.sin(2 * np.pi * r.phi / 20 + 0.3), atol=1e-15)
    slope = loaded_ste(p, 2000.0, errors=GearErrors(profile_slope1=6e-6), samples_per_cycle=40)
    assert slope.period == 1
    assert abs(slope.peak_to_peak - loaded_ste(p, 2000.0, samples_per_cycle=40).peak_to_peak) > 0.5e-6


# -------------------------------------------------------------------- the table
def test_from_geometry_table_kubo():
    p = kubo1991()
    t = from_geometry(p, W0)
    assert isinstance(t, MeshTable)
    assert t.source == "geometry" and t.period == 1.0 and t.interpolation == "linear"
    assert t.contact_ratio == pytest.approx(p.contact_ratio)
    np.testing.assert_allclose(t.position, np.arange(t.samples) / t.samples)
    np.testing.assert_allclose(t.mesh_stiffness, mesh_stiffness(p, t.position), rtol=1e-12)
    # same phase as MeshTable.rectangular: double contact first
    rect = MeshTable.rectangular(t.mean_stiffness, t.contact_ratio)
    k, _ = t.evaluate([0.25 * (t.contact_ratio - 1), 0.5 + 0.5 * (t.contact_ratio - 1)])
    kr, _ = rect.evaluate([0.25 * (t.contact_ratio - 1), 0.5 + 0.5 * (t.contact_ratio - 1)])
    assert (k[0] > k[1]) and (kr[0] > kr[1])
    # Özgüven's k_m = 1.477e6 lb/in = 2.59e8 N/m was STEP's; ours is of that order
    assert 2.0e8 < t.mean_compliance_stiffness < 3.5e8
    # engagement: share 1 in single contact, stresses positive and largest at the tips
    assert t.load_share[t.load_share.size // 2] == pytest.approx(1.0)
    assert np.argmax(t.stress_pinion) == t.stress_pinion.size - 1 and np.argmax(t.stress_gear) == 0


def test_rebuild_kwargs_recompute_at_another_load():
    p = kubo1991()
    mods = _short_relief(p, 10e-6)
    t = from_geometry(p, W0, modifications=mods, samples_per_cycle=64)
    options = t.rebuild.options
    assert t.rebuild.name == "from_geometry" and "static_load" not in options and options["pair"] is p
    t2 = t.rebuild(0.5 * W0)
    assert t2.samples == 64 and t2.static_load == 0.5 * W0
    assert not np.allclose(t2.static_te, 0.5 * t.static_te)  # modified gears: not proportional
    direct = from_geometry(p, 0.5 * W0, modifications=mods, samples_per_cycle=64)
    for field in ("mesh_stiffness", "static_te", "load_share", "stress_pinion", "breakpoints"):
        np.testing.assert_array_equal(getattr(t2, field), getattr(direct, field))  # bit for bit
    assert t.at_load(0.5 * W0).rebuild == t2.rebuild


def test_rebuild_is_a_callable_that_pickles_and_compares_by_content():
    """Dask ships tables by pickle; the rebuild travels as a reference to its constructor
    (no name looked up in another module) and compares by builder and options."""
    import pickle

    t = from_geometry(kubo1991(), W0, samples_per_cycle=64)
    back = pickle.loads(pickle.dumps(t))
    assert back.rebuild == t.rebuild and back.rebuild.builder == MeshTable.from_geometry
    np.testing.assert_array_equal(back.rebuild(0.5 * W0).static_te, t.rebuild(0.5 * W0).static_te)
    assert t.rebuild != t.rebuild.with_options(samples_per_cycle=32)
    assert t.rebuild.name == "from_geometry"
    rect = MeshTable.rectangular(3e8, 1.5)
    assert rect.rebuild.name == "rectangular" and pickle.loads(pickle.dumps(rect)).rebuild == rect.rebuild
    assert rect.scaled(4e8).mean_stiffness == pytest.approx(4e8, rel=1e-12)


def test_geometry_from_mapping_with_sub_tables():
    spec = geometry_from_mapping({
        "z1": 20, "z2": 30, "module": "3 mm", "face_width": "20 mm",
        "modifications": {"pinion": {"amount": "10 um", "start_diameter": "64 mm", "shape": "parabolic"}},
        "errors": {"pitch_error1": ["2 um"] + [0] * 19, "runout2": "3 um", "runout_phase2": "90 deg"},
    })
    assert spec.modifications.pinion.amount == pytest.approx(10e-6)
    assert spec.modifications.gear is None
    assert spec.errors.runout_phase2 == pytest.approx(math.pi / 2)
    t = spec.table(1500.0, samples_per_cycle=20)
    assert t.period == 60.0


@pytest.mark.parametrize("tables, key", [
    ({"modifications": {"pinion": {"amont": 1e-6, "start_roll_angle": 0.4}}}, "modifications.pinion.amont"),
    ({"modifications": {"wheel": {}}}, "modifications.wheel"),
    ({"modifications": {"gear": {"amount": "-3 um", "start_roll_angle": 0.4}}}, "modifications.gear.amount"),
    ({"modifications": {"gear": {"amount": "3 um", "start_roll_angle": "60 deg"}}},
     "modifications.start_roll_angle"),
    ({"errors": {"pitch_error1": [1e-6, 2e-6]}}, "errors.pitch_error1"),
    ({"errors": {"runout3": 1e-6}}, "errors.runout3"),
    ({"errors": {"runout1": "5 kg"}}, "errors.runout1"),
])
def test_bad_sub_tables_name_the_key(tables, key):
    with pytest.raises(ValidationError) as info:
        geometry_from_mapping({"z1": 20, "z2": 30, "module": 3e-3, "face_width": 0.02, **tables})
    assert info.value.key == key
