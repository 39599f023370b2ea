"""Tooth-pair stiffness by the potential-energy method."""

import math

import numpy as np
import pytest

from dytem_fast.mesh.geometry import GearPair, kubo1991
from dytem_fast.mesh.stiffness import mesh_stiffness, pair_compliance, pair_stiffness


def test_pair_curve_of_a_one_to_one_pair_is_symmetric_smooth_and_peaks_at_the_pitch_point():
    p = kubo1991()
    eps = p.contact_ratio
    xi = np.linspace(0.0, eps, 401)
    k = pair_stiffness(p, xi)
    np.testing.assert_allclose(k, k[::-1], rtol=1e-10)  # pinion and gear swap roles
    assert np.argmax(k) == 200  # maximum at mid-engagement, which is the pitch point here
    assert np.all(np.diff(k[:201]) > 0) and np.all(np.diff(k[200:]) < 0)
    # smooth: second differences are tiny against the curve (no kinks between the segments)
    h = xi[1] - xi[0]
    curvature = np.abs(np.diff(k, 2)) / h**2
    assert curvature.max() < 20 * k.max()  # a kink of 1 % would give ~ 0.01 k / h = 2.5 k
    assert 1.2 < k.max() / k.min() < 1.8  # contact near the tips is markedly softer


def test_convergence_in_the_number_of_integration_points():
    p = GearPair(z1=23, z2=61, module=3e-3, face_width=25e-3, profile_shift1=0.25)
    xi = np.linspace(0, p.contact_ratio, 7)
    ref = pair_stiffness(p, xi, n_points=200)
    errors = [np.max(np.abs(pair_stiffness(p, xi, n_points=n) / ref - 1)) for n in (3, 6, 12, 24)]
    assert errors[0] > 1e-4  # a coarse rule is visibly wrong, so the test can see convergence
    assert all(b < a for a, b in zip(errors, errors[1:]))
    assert errors[-1] < 1e-9  # the default (32 points) is converged to round-off


def test_mean_mesh_stiffness_per_face_width_is_of_the_order_of_iso_6336_1():
    """ISO 6336-1:2006: c_gamma_alpha = c' (0.75 eps_alpha + 0.25), with c' about 14 N/(mm um)
    for solid steel spur gears of the standard basic rack. Compared quantity: the time mean
    of k_m(phi) over one mesh cycle divided by the face width, against c_gamma_alpha with
    c' = 14 and the pair's own eps_alpha. Tolerance 30 %: ISO's c' is an empirical average
    over gear sizes, loads and bodies, and its own theory-to-measurement correction
    (C_M = 0.8) is 20 %; a model error of a factor (missing term, wrong E, wrong units)
    shows up as far more than 30 %."""
    for pair in (kubo1991(tip_rounding=0.0),
                 GearPair(z1=20, z2=40, module=3e-3, face_width=20e-3),
                 GearPair(z1=35, z2=35, module=2e-3, face_width=12e-3)):
        phi = np.arange(400) / 400
        k_mean = mesh_stiffness(pair, phi).mean()
        per_width = k_mean / pair.face_width * 1e-9  # N/m per m -> N/(mm um)
        iso = 14.0 * (0.75 * pair.contact_ratio + 0.25)
        assert per_width == pytest.approx(iso, rel=0.30)


def test_mesh_stiffness_is_the_sum_over_the_pairs_with_the_double_contact_zone_first():
    p = kubo1991()
    eps = p.contact_ratio
    phi = np.array([0.0, 0.5 * (eps - 1), eps - 1 + 1e-9, 0.8, 3.8])
    km = mesh_stiffness(p, phi)
    single = pair_stiffness(p, np.array([phi[3]]))[0]
    assert km[3] == pytest.approx(single, rel=1e-12) and km[4] == pytest.approx(single, rel=1e-12)
    double = pair_stiffness(p, np.array([phi[1], phi[1] + 1]))
    assert km[1] == pytest.approx(double.sum(), rel=1e-12)
    assert km[0] > 1.5 * km[2]  # a pair enters at phi = 0, the old one left just before eps - 1
    # time mean of k_m = integral of the pair curve over its engagement (each pair spends
    # eps cycles on the path, one pair enters per cycle)
    n = 20000
    mean = mesh_stiffness(p, (np.arange(n) + 0.5) / n).mean()
    xi = (np.arange(int(n * eps)) + 0.5) / n
    assert mean == pytest.approx(pair_stiffness(p, xi).sum() / n, rel=1e-3)


def test_compliance_terms_and_scaling():
    p = kubo1991()
    xi = np.linspace(0, p.contact_ratio, 5)
    c = pair_compliance(p, xi)
    for name in ("bending1", "shear1", "axial1", "foundation1", "bending2", "hertz"):
        assert np.all(c[name] > 0)
    # bending grows fast as the load moves to the tip of the pinion (xi up), that of the gear falls
    assert np.all(np.diff(c["bending1"]) > 0) and np.all(np.diff(c["bending2"]) < 0)
    assert c["bending1"][-1] > 20 * c["bending1"][0]
    # Hertz (Yang & Lin): 1/k_h = 4 (1 - nu^2) / (pi E b)
    assert c["hertz"][0] == pytest.approx(4 * 0.91 / (math.pi * 206e9 * 15e-3), rel=1e-12)
    # every term scales with 1/(E b): doubling face width doubles the stiffness
    wide = GearPair(**{**p.to_mapping(), "face_width": 30e-3})
    np.testing.assert_allclose(pair_stiffness(wide, xi), 2 * pair_stiffness(p, xi), rtol=1e-12)
    # plane strain (wide teeth) is stiffer than plane stress
    assert np.all(pair_stiffness(p, xi, plane_strain=True) > pair_stiffness(p, xi, plane_strain=False))


def test_deeper_gear_body_is_more_compliant_in_sainsot_model():
    # Sainsot et al. 2004 clamp the body at the bore: a smaller bore (h_f = r_f / r_int from
    # 2 to 3) puts more elastic body under the tooth, so the pair gets softer, through the
    # foundation term only
    p = kubo1991()
    deep = GearPair(**{**p.to_mapping(), "bore_diameter1": 30e-3, "bore_diameter2": 30e-3})
    xi = np.array([0.2, 0.8])
    assert np.all(pair_stiffness(deep, xi) < pair_stiffness(p, xi))
    c, c_deep = pair_compliance(p, xi), pair_compliance(deep, xi)
    np.testing.assert_allclose(c_deep["bending1"], c["bending1"], rtol=1e-14)
    assert np.all(c_deep["foundation1"] > c["foundation1"])


def test_bad_integration_points_refused():
    from dytem_fast.errors import ValidationError

    with pytest.raises(ValidationError) as info:
        pair_stiffness(kubo1991(), [0.5], n_points=1)
    assert info.value.key == "n_points"
    with pytest.raises(ValidationError) as info:
        pair_stiffness(kubo1991(), [2.0])
    assert info.value.key == "xi"
