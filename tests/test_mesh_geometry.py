"""Gear-pair geometry: the Kubo pair of Özgüven 1991 Table 1, derived quantities, input checks."""

import math

import numpy as np
import pytest

from dytem_fast.errors import ValidationError
from dytem_fast.mesh.geometry import KUBO_TIP_ROUNDING, GearPair, kubo1991


def test_kubo_contact_ratio_nominal_and_with_documented_tip_rounding():
    # MODEL.md section 8: about 1.61 from the nominal dimensions; the paper's 1.56 with an
    # effective tip diameter near 107.7 mm
    nominal = kubo1991(tip_rounding=0.0)
    assert nominal.contact_ratio == pytest.approx(1.61, abs=0.005)
    rounded = kubo1991()
    assert rounded.tip_rounding1 == rounded.tip_rounding2 == KUBO_TIP_ROUNDING
    assert rounded.contact_ratio == pytest.approx(1.56, abs=0.005)
    assert 2 * rounded.gear(1).effective_tip_radius == pytest.approx(107.7e-3, abs=0.05e-3)


def test_kubo_table1_dimensions():
    p = kubo1991()
    assert 2 * p.gear(1).base_radius == pytest.approx(94e-3, abs=0.05e-3)  # Table 1: 94 mm
    assert p.operating_pressure_angle == pytest.approx(math.radians(20), abs=1e-12)  # a = a_0
    # thickness 6.233 mm on both gears at a = 100 mm: circumferential backlash 0.1 mm
    assert p.backlash == pytest.approx(0.1e-3, abs=1e-6)


def test_nominal_contact_ratio_matches_closed_form():
    # eps = (sqrt(ra1^2 - rb1^2) + sqrt(ra2^2 - rb2^2) - a sin(aw)) / (pi m cos(a)), ISO 21771
    p = GearPair(z1=21, z2=37, module=3e-3, face_width=20e-3)
    a = math.radians(20)
    rb1, rb2 = 1.5e-3 * 21 * math.cos(a), 1.5e-3 * 37 * math.cos(a)
    ra1, ra2 = 1.5e-3 * 23, 1.5e-3 * 39
    expected = (math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - 87e-3 * math.sin(a)) / (
        math.pi * 3e-3 * math.cos(a))
    assert p.contact_ratio == pytest.approx(expected, rel=1e-12)


def test_path_of_contact_points():
    p = GearPair(z1=19, z2=47, module=5e-3, face_width=30e-3, profile_shift1=0.3, profile_shift2=0.1)
    path, pb = p.path, p.base_pitch
    assert path.A < path.B < path.C < path.D < path.E or path.A < path.D < path.C < path.B < path.E
    assert path.D - path.A == pytest.approx(pb, rel=1e-12)
    assert path.E - path.B == pytest.approx(pb, rel=1e-12)
    r1, r2 = p.radii_at(path.C)
    rw1, rw2 = p.operating_pitch_radii
    assert float(r1) == pytest.approx(rw1, rel=1e-12) and float(r2) == pytest.approx(rw2, rel=1e-12)
    r1e, _ = p.radii_at(path.E)
    assert float(r1e) == pytest.approx(p.tip_diameter1 / 2, rel=1e-12)


def test_default_centre_distance_is_zero_backlash_for_shifted_teeth():
    p = GearPair(z1=18, z2=41, module=2e-3, face_width=10e-3, profile_shift1=0.4, profile_shift2=0.2)
    assert p.backlash == pytest.approx(0.0, abs=1e-12)
    assert p.centre_distance > 1e-3 * (18 + 41)  # positive shift sum spreads the gears
    # inv(aw) = inv(a) + 2 tan(a) (x1 + x2) / (z1 + z2)
    a, aw = math.radians(20), p.operating_pressure_angle
    assert math.tan(aw) - aw == pytest.approx(math.tan(a) - a + 2 * math.tan(a) * 0.6 / 59, rel=1e-10)


def test_backlash_from_larger_centre_distance():
    # moving the gears apart by da opens a circumferential backlash of about 2 da tan(aw)
    base = GearPair(z1=30, z2=30, module=2e-3, face_width=10e-3)
    moved = GearPair(z1=30, z2=30, module=2e-3, face_width=10e-3, centre_distance=60.05e-3)
    assert moved.backlash == pytest.approx(2 * 0.05e-3 * math.tan(moved.operating_pressure_angle), rel=0.01)
    thinned = GearPair(z1=30, z2=30, module=2e-3, face_width=10e-3, backlash=0.08e-3)
    assert thinned.tooth_thickness1 == pytest.approx(base.tooth_thickness1 - 0.04e-3, rel=1e-9)


def test_fillet_joins_the_involute_at_the_form_circle_with_a_common_tangent():
    tooth = kubo1991().gear(1)
    x, y, dx, dy, _ = tooth.fillet(np.array([tooth.fillet_end]))
    xi, yi, dxi, dyi = tooth.involute_point(tooth.form_radius)
    assert x[0] == pytest.approx(float(xi), rel=1e-12) and y[0] == pytest.approx(float(yi), rel=1e-10)
    assert math.atan2(dy[0], dx[0]) == pytest.approx(math.atan2(float(dyi), float(dxi)), abs=1e-9)
    # the other end lies on the root circle at the root half angle
    x0, y0, *_ = tooth.fillet(np.array([0.0]))
    assert math.hypot(x0[0], y0[0]) == pytest.approx(tooth.root_radius, rel=1e-12)
    assert math.atan2(y0[0], x0[0]) == pytest.approx(tooth.root_half_angle, rel=1e-12)


def test_from_mapping_units_and_round_trip():
    d = {"z1": 25, "z2": 25, "module": "4 mm", "face_width": "15 mm", "pressure_angle": "20 deg",
         "tip_diameter1": "108 mm", "tip_diameter2": 0.108, "centre_distance": "100 mm",
         "tooth_thickness1": "6.233 mm", "tooth_thickness2": "6.233 mm", "tip_rounding1": "0.3 mm",
         "tip_rounding2": "0.3 mm", "youngs_modulus1": "206 GPa"}
    p = GearPair.from_mapping(d)
    assert p == kubo1991()
    assert GearPair.from_mapping(p.to_mapping()) == p


def test_summary_carries_units():
    s = kubo1991().summary()
    assert s["contact_ratio [-]"] == pytest.approx(1.558, abs=1e-3)
    assert all(k.endswith("]") for k in s)
    assert s["base_diameter1 [m]"] == pytest.approx(0.093969, rel=1e-5)


@pytest.mark.parametrize("key, value", [
    ("z1", 3), ("z2", 25.5), ("module", -4e-3), ("face_width", 0.0), ("pressure_angle", 20.0),
    ("poisson1", 0.6), ("tip_rounding2", -1e-4), ("profile_shift1", 3.0), ("youngs_modulus2", "7 GPa m"),
])
def test_bad_values_name_their_key(key, value):
    d = {"z1": 25, "z2": 25, "module": "4 mm", "face_width": "15 mm", key: value}
    with pytest.raises(ValidationError) as info:
        GearPair.from_mapping(d)
    assert info.value.key == key


def test_unknown_key_refused():
    with pytest.raises(ValidationError) as info:
        GearPair.from_mapping({"z1": 25, "z2": 25, "module": 4e-3, "face_width": 0.015, "teeth": 3})
    assert info.value.key == "teeth"


def test_geometric_impossibilities_refused():
    with pytest.raises(ValidationError) as info:  # undercut: 12 teeth, no shift
        GearPair(z1=12, z2=40, module=2e-3, face_width=0.01)
    assert info.value.key == "z1"
    with pytest.raises(ValidationError) as info:  # thicknesses contradict the given backlash
        GearPair(z1=25, z2=25, module=4e-3, face_width=0.015, tooth_thickness1=6.233e-3,
                 tooth_thickness2=6.233e-3, backlash=0.3e-3)
    assert info.value.key == "backlash"
    with pytest.raises(ValidationError) as info:  # the pinion tip reaches the gear root
        GearPair(z1=25, z2=25, module=4e-3, face_width=0.015, tip_diameter1=111e-3)
    assert info.value.key == "tip_diameter1"
    with pytest.raises(ValidationError) as info:  # the gears overlap
        GearPair(z1=25, z2=25, module=4e-3, face_width=0.015, centre_distance=99.8e-3)
    assert info.value.key == "backlash"
