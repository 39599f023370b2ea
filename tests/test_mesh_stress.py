"""Root stress per unit load at the ISO 6336-3 critical section."""

import math

import numpy as np
import pytest

from dytem_fast.errors import ValidationError
from dytem_fast.mesh.geometry import GearPair, kubo1991
from dytem_fast.mesh.stress import critical_section, engagement_stress, root_stress


def iso_6336_3_method_b(z, x, eps_alpha, *, h_fp=1.25, rho_fp=0.38, alpha_deg=20.0, h_ap=1.0):
    """Reference: ISO 6336-3:2006 method B for external spur gears, unit module, no
    protuberance (s_pr = 0), load at the outer point of single-pair tooth contact: the
    auxiliary quantities E, G, H, theta (fixed-point iteration), s_Fn, rho_F, d_en, alpha_en,
    gamma_e, alpha_Fen, h_Fe of the form-factor clause, Y_F, and Y_S of the stress-correction
    clause. Returns (Y_F, Y_S, s_Fn/m, rho_F/m, h_Fe/m). Written from the standard's formulas,
    independently of the trochoid code under test."""
    a = math.radians(alpha_deg)
    e = math.pi / 4 - h_fp * math.tan(a) - (1 - math.sin(a)) * rho_fp / math.cos(a)
    g = rho_fp - h_fp + x
    h = 2 / z * (math.pi / 2 - e) - math.pi / 3
    theta = math.pi / 6
    for _ in range(200):
        theta = 2 * g / z * math.tan(theta) - h
    s_fn = z * math.sin(math.pi / 3 - theta) + math.sqrt(3) * (g / math.cos(theta) - rho_fp)
    rho_f = rho_fp + 2 * g * g / (math.cos(theta) * (z * math.cos(theta) ** 2 - 2 * g))
    d, db, da = z, z * math.cos(a), z + 2 * (h_ap + x)
    d_en = 2 * math.sqrt((math.sqrt((da / 2) ** 2 - (db / 2) ** 2) - math.pi * d * math.cos(a) / z
                          * (eps_alpha - 1)) ** 2 + (db / 2) ** 2)
    a_en = math.acos(db / d_en)
    gamma_e = (0.5 * math.pi + 2 * math.tan(a) * x) / z + (math.tan(a) - a) - (math.tan(a_en) - a_en)
    a_fen = a_en - gamma_e
    h_fe = 0.5 * ((math.cos(gamma_e) - math.sin(gamma_e) * math.tan(a_fen)) * d_en
                  - z * math.cos(math.pi / 3 - theta) - g / math.cos(theta) + rho_fp)
    y_f = 6 * h_fe * math.cos(a_fen) / (s_fn ** 2 * math.cos(a))
    ell, q_s = s_fn / h_fe, s_fn / (2 * rho_f)
    y_s = (1.2 + 0.13 * ell) * q_s ** (1 / (1.21 + 2.3 / ell))
    return y_f, y_s, s_fn, rho_f, h_fe


@pytest.mark.parametrize("z1, z2, x1, x2", [(25, 25, 0.0, 0.0), (22, 40, 0.3, -0.1), (40, 22, -0.1, 0.3)])
def test_form_factor_at_outer_point_of_single_contact_matches_iso_6336_3(z1, z2, x1, x2):
    m = 4e-3
    p = GearPair(z1=z1, z2=z2, module=m, face_width=15e-3, profile_shift1=x1, profile_shift2=x2)
    y_f, y_s, s_fn, rho_f, h_fe = iso_6336_3_method_b(z1, x1, p.contact_ratio)
    pinion = p.gear(1)
    cs = critical_section(pinion)
    assert cs.thickness / m == pytest.approx(s_fn, rel=1e-9)
    assert cs.fillet_radius / m == pytest.approx(rho_f, rel=1e-9)
    r_d = math.hypot(pinion.base_radius, p.path.D)  # pinion's outer point of single contact
    rs = root_stress(pinion, r_d, p.face_width)
    assert float(rs.arm) / m == pytest.approx(h_fe, rel=1e-9)
    assert float(rs.form_factor) == pytest.approx(y_f, rel=1e-9)
    assert float(rs.stress_correction) == pytest.approx(y_s, rel=1e-9)
    # sigma_F0 = F_t / (b m) Y_F Y_S with F_t = F_n cos(alpha)
    expected = math.cos(math.radians(20)) / (p.face_width * m) * y_f * y_s
    assert float(rs.stress_per_load) == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize("z, y_fa, y_sa", [(20, 2.80, 1.55), (25, 2.62, 1.59), (40, 2.40, 1.67), (100, 2.18, 1.79)])
def test_tip_load_factors_match_tabulated_values(z, y_fa, y_sa):
    # Y_Fa, Y_Sa for load at the tip, basic rack alpha = 20 deg, h_fP = 1.25 m, rho_fP = 0.38 m,
    # x = 0: the values tabulated from ISO 6336-3 / DIN 3990-3 method C charts (e.g. z = 25:
    # 2.62 and 1.59). Chart readings to two decimals, so 1.5 % tolerance.
    p = GearPair(z1=z, z2=z, module=3e-3, face_width=10e-3)
    tooth = p.gear(1)
    rs = root_stress(tooth, tooth.tip_radius, p.face_width)
    assert float(rs.form_factor) == pytest.approx(y_fa, rel=0.015)
    assert float(rs.stress_correction) == pytest.approx(y_sa, rel=0.015)


def test_stress_along_the_engagement():
    p = kubo1991()
    xi = np.linspace(0, p.contact_ratio, 51)
    s1, s2 = engagement_stress(p, xi)
    assert np.all(np.diff(s1) > 0) and np.all(np.diff(s2) < 0)  # grows as the load climbs the tooth
    np.testing.assert_allclose(s1, s2[::-1], rtol=1e-12)  # 1:1 pair
    # order of magnitude: ~ 6 h / (b s^2) * Y_S with h ~ m, s ~ 2 m: 1e4 to 1e5 Pa/N here
    assert 1e4 < s1.min() and s1.max() < 1e5
    wide = GearPair(**{**p.to_mapping(), "face_width": 30e-3})
    np.testing.assert_allclose(engagement_stress(wide, xi)[0], 0.5 * s1, rtol=1e-12)


def test_load_off_the_involute_refused():
    tooth = kubo1991().gear(1)
    with pytest.raises(ValidationError) as info:
        root_stress(tooth, 0.06, 15e-3)
    assert info.value.key == "r_load"
