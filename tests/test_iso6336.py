"""ISO 6336-1 method B stiffness and dynamic factor against published and hand-computed values."""

import math

import numpy as np
import pytest

from dytem_fast import iso6336 as iso
from dytem_fast.mesh.geometry import kubo1991
from dytem_fast.mesh.table import MeshTable


def test_stiffness_of_iso_tr_6336_30_example_1():
    """ISO/TR 6336-30:2017, Example 1 (helical pair), input data: m_n = 8 mm, alpha_n = 20 deg,
    beta = 15.8 deg, z = 17 / 103, x = 0.145 / 0, basic rack ISO 53 profile D (h_fP = 1.4 m_n),
    steel, line load above 100 N/mm (F_t = 127 352 N on b = 100 mm). Published results:
    z_n = 18.905 / 114.543, c'_th = 17.85584 and c' = 12.37047 N/(mm.um). (Input and results as
    transcribed in the open Drivetrain project, MATISO_6336.example_01.)"""
    beta, alpha = math.radians(15.8), math.radians(20.0)
    zn1, zn2 = iso.virtual_teeth(17, beta, alpha), iso.virtual_teeth(103, beta, alpha)
    assert (zn1, zn2) == pytest.approx((18.905, 114.543), abs=5e-4)
    c_th = iso.theoretical_single_stiffness(zn1, zn2, 0.145, 0.0)
    assert c_th == pytest.approx(17.85584, rel=2e-6)
    c_b = iso.basic_rack_factor(1.4, alpha)
    assert c_b == pytest.approx(0.9, rel=1e-12)
    c1, load = iso.single_stiffness(c_th, C_B=c_b, helix_angle=beta, line_load=127352.0 / 100.0)
    assert load == 1.0
    assert c1 == pytest.approx(12.37047, rel=2e-6)


def test_stiffness_of_the_paper_table_1_pair():
    """The Table 1 pair (25/25, m = 4 mm, b = 15 mm, x = 0, h_fP = 1.25 m, steel) without tip
    rounding at W0 = 2295.3 N: by hand, q' = 0.04723 + (0.15551 + 0.25791)/25, c'_th = 1/q' =
    15.682, C_B = 1 + 0.5 (1.2 - 1.25) = 0.975, c' = 15.682 * 0.8 * 0.975 = 12.232 (line load
    W0 cos(20 deg)/15 = 143.8 N/mm, no load correction), eps_alpha = 1.6117 (ISO 21771),
    c_gamma_alpha = 12.232 (0.75 eps + 0.25) = 17.843."""
    pair = kubo1991(tip_rounding=0.0)
    s = iso.mesh_stiffness(pair, 2295.2748)
    assert s.c_th == pytest.approx(1.0 / (0.04723 + (0.15551 + 0.25791) / 25), rel=1e-12)
    assert s.c_th == pytest.approx(15.68, abs=0.005)
    assert s.c_single == pytest.approx(12.23, abs=0.005)
    assert s.contact_ratio == pytest.approx(1.6117, abs=5e-5)
    assert s.c_gamma_alpha == pytest.approx(17.84, abs=0.005)
    assert (s.C_M, s.C_R, s.C_B, s.load_factor, s.material_factor) == (0.8, 1.0, 0.975, 1.0, 1.0)
    # the potential-energy mean mesh stiffness per face width: about 5 % below ISO's
    # theoretical value (C_M = 1) and about 19 % above c_gamma_alpha (README, "ISO 6336-1")
    pe = MeshTable.from_geometry(pair, 2295.2748).mean_stiffness / pair.face_width / 1e9
    assert pe / (s.c_gamma_alpha / s.C_M) - 1 == pytest.approx(-0.05, abs=0.01)
    assert pe / s.c_gamma_alpha - 1 == pytest.approx(0.19, abs=0.01)


def test_load_correction_and_material_factor():
    """Below 100 N/mm c' scales by (F_t K_A / b / 100)^0.25; another material by E/E_st with
    E = 2 E1 E2 / (E1 + E2) (ISO 6336-1:2006 clause 9)."""
    pair = kubo1991(tip_rounding=0.0)
    full = iso.mesh_stiffness(pair, 2295.2748)
    light = iso.mesh_stiffness(pair, 2295.2748 / 4)  # 35.9 N/mm
    assert light.load_factor == pytest.approx((full.line_load / 4 / 100) ** 0.25, rel=1e-12)
    assert light.c_single == pytest.approx(full.c_single * light.load_factor, rel=1e-12)
    import dataclasses
    alu = dataclasses.replace(pair, youngs_modulus2=70e9)
    s = iso.mesh_stiffness(alu, 2295.2748)
    assert s.material_factor == pytest.approx(2 * 206e9 * 70e9 / (276e9) / 206e9, rel=1e-12)


def test_dynamic_factor_method_b_by_hand():
    """K_v by ISO 6336-1:2006 clause 6 (method B), computed by hand: c' = 14 N/(mm.um), line load
    200 N/mm (so N_S = 0.85), f_pb,eff = 8 um, f_falpha,eff = 6 um, C_a = 0, eps_gamma = 1.6.
    B_p = 14*8/200 = 0.56, B_f = 14*6/200 = 0.42, B_k = 1; Table 8 (1 < eps_gamma <= 2):
    C_v1 0.32, C_v2 0.34, C_v3 0.23, C_v4 0.90, C_v5 0.47, C_v6 0.47,
    C_v7 = 0.125 sin(pi (1.6 - 2)) + 0.875 = 0.756118.
    subcritical N = 0.5: 1 + 0.5 (0.32*0.56 + 0.34*0.42 + 0.23) = 1.276
    main resonance N = 1: 0.32*0.56 + 0.34*0.42 + 0.90 + 1 = 2.222
    supercritical N = 2: 0.47*0.56 + 0.47*0.42 + 0.756118 = 1.216718
    intermediate N = 1.3: 1.216718 + (2.222 - 1.216718) (1.5 - 1.3)/0.35 = 1.791165"""
    kv = iso.dynamic_factor([0.5, 1.0, 2.0, 1.3, 0.85, 1.15, 1.5], line_load=200.0, c_single=14.0,
                            f_pb_eff=8.0, f_f_eff=6.0, C_a=0.0, eps_gamma=1.6)
    expected = [1.276, 2.222, 1.216718, 1.791165, 1 + 0.85 * 0.552, 2.222, 1.216718]
    assert kv == pytest.approx(expected, abs=2e-6)
    # tip relief that matches the load (c' C_a = line load) removes the B_k term
    kv_relief = iso.dynamic_factor([1.0], line_load=200.0, c_single=14.0, f_pb_eff=8.0, f_f_eff=6.0,
                                   C_a=200.0 / 14.0, eps_gamma=1.6)
    assert kv_relief == pytest.approx([2.222 - 0.9], abs=1e-9)
    # light load: N_S = 0.5 + 0.35 sqrt(50/100) = 0.7475; N = 0.8 is in the main resonance range
    light = iso.dynamic_factor([0.74, 0.8], line_load=50.0, c_single=14.0, f_pb_eff=8.0, f_f_eff=6.0,
                               C_a=0.0, eps_gamma=1.6)
    bp, bf = 14 * 8 / 50, 14 * 6 / 50
    assert light == pytest.approx([1 + 0.74 * (0.32 * bp + 0.34 * bf + 0.23), 0.32 * bp + 0.34 * bf + 1.9])


def test_resonance_speed_is_the_mesh_frequency_of_the_pair_mode():
    """n_E1 = 30000/(pi z1) sqrt(c_gamma_alpha/m_red) is the speed at which the mesh frequency
    z1 n/60 equals the natural frequency sqrt(k/m) of the pair with k = c_gamma_alpha b:
    check in SI with b = 15 mm, m_e = 1.7 kg, z1 = 25, c_gamma_alpha = 17.84 N/(mm.um)."""
    k = 17.84e9 * 0.015
    n_si = math.sqrt(k / 1.7) / (2 * math.pi) * 60 / 25
    assert iso.resonance_speed(17.84, 1.7 / 15.0, 25) == pytest.approx(n_si, rel=1e-12)


def test_accuracy_grade_deviations():
    """ISO 1328-1:1995 grade 5 formulas, by hand for m = 4 mm, d = 100 mm:
    f_pt = 0.3 (4 + 0.4*10) + 4 = 6.4 um, f_falpha = 2.5*2 + 0.17*10 + 0.5 = 7.2 um; one grade
    more multiplies by sqrt(2)."""
    f_pt, f_fa = iso.accuracy_deviations(5, 4e-3, 0.1)
    assert (f_pt, f_fa) == pytest.approx((6.4e-6, 7.2e-6), rel=1e-12)
    f_pt7, _ = iso.accuracy_deviations(7, 4e-3, 0.1)
    assert f_pt7 == pytest.approx(12.8e-6, rel=1e-12)
    assert iso.running_in(20e-6) == pytest.approx(1.5e-6)
    assert iso.running_in(80e-6) == 3e-6
