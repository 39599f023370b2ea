"""Tooth-pair stiffness along the path of contact by the potential-energy method.

Each tooth is a variable-section cantilever on its actual profile (involute above the
form circle, trochoidal fillet below it, see :mod:`.geometry`), clamped at the root
circle on an elastic gear body. A normal force F at the contact point (radius r, load
angle beta = angle between the force and the perpendicular to the tooth centre line)
has the components F cos(beta) across and F sin(beta) along the centre line; the line
of the force crosses the centre line at ``x_M = r_b / cos(beta)``. With the section at
distance x from the gear centre, half-thickness y(x), area ``A = 2 y b`` and second
moment ``I = (2y)^3 b / 12`` (Yang & Lin 1987, J. Mech. Transm. Autom. Des. 109,
189-196; Tian 2004, MSc thesis, Univ. of Alberta, ch. 2; Chaari, Fakhfakh & Haddar
2009, Eur. J. Mech. A/Solids 28, 461-468, section 2), the strain
energies ``U = F^2 / (2 k)`` give the compliances (m/N)

    1/k_b = integral cos^2(beta) (x_M - x)^2 / (E' I(x)) dx       bending
    1/k_s = integral 1.2 cos^2(beta) / (G A(x)) dx                 shear (factor 1.2)
    1/k_a = integral sin^2(beta) / (E' A(x)) dx                    axial compression

from the root circle to the load point. ``E' = E / (1 - nu^2)`` for the plane-strain
state of a wide tooth (Cornell 1981, J. Mech. Des. 103, 447-459), or E with
``plane_strain=False``; ``G = E / (2 (1 + nu))``. The integrals are evaluated with
Gauss-Legendre quadrature in the curve parameters (rack normal angle on the fillet,
radius on the involute), ``n_points`` nodes on each of the two segments, so the
infinite slope dy/dx of the fillet at the root circle does not spoil convergence.

Fillet-foundation (gear body) compliance, Sainsot, Velex & Duverger 2004, J. Mech. Des.
126, 748-752 (their analytical formula and coefficient table):

    1/k_f = cos^2(beta) / (E b) * [L* (u_f/S_f)^2 + M* (u_f/S_f) + P* (1 + Q* tan^2(beta))]

with ``u_f = x_M - r_f`` (distance from the root circle to where the force line crosses
the centre line), ``S_f = 2 r_f theta_f`` (root arc thickness), and L*, M*, P*, Q* the
polynomials ``A/theta_f^2 + B h_f^2 + C h_f/theta_f + D/theta_f + E h_f + F`` in
``h_f = r_f / r_int`` (r_int the bore radius) and theta_f (root half angle). The fits
grow with h_f: the body is supported at its bore, so a smaller bore (more body under
the tooth) is *more* compliant; thin rims (h_f near 1) are outside the fits' scope.

Hertzian contact (Yang & Lin 1987, generalised to two materials through the
contact modulus): ``1/k_h = 2 / (pi b E*)``, ``1/E* = (1-nu1^2)/E1 + (1-nu2^2)/E2``;
load independent, so the pair stiffness is linear and the loaded STE solve of
:mod:`.ste` is exact.

Pair: both teeth and the contact in series,
``1/k = 1/k_h + sum over the two gears of (1/k_b + 1/k_s + 1/k_a + 1/k_f)`` (N/m, force
and deflection along the line of action). Mesh stiffness = sum over the pairs in contact.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import ValidationError
from .geometry import GearPair
from .tooth import ToothGeometry

#: Sainsot, Velex & Duverger 2004, coefficient table: rows L*, M*, P*, Q*; columns A..F.
SAINSOT_COEFFICIENTS = np.array([
    [-5.574e-5, -1.9986e-3, -2.3015e-4, 4.7702e-3, 0.0271, 6.8045],
    [60.111e-5, 28.100e-3, -83.431e-4, -9.9256e-3, 0.1624, 0.9086],
    [-50.952e-5, 185.50e-3, 0.0538e-4, 53.300e-3, 0.2895, 0.9236],
    [-6.2042e-5, 9.0889e-3, -4.0964e-4, 7.8297e-3, -0.1472, 0.6904],
])

SHEAR_FACTOR = 1.2  # (-) rectangular section (Yang & Lin 1987)


def _gauss(n_points: int) -> tuple[np.ndarray, np.ndarray]:
    if isinstance(n_points, bool) or not isinstance(n_points, (int, np.integer)) or not 2 <= n_points <= 1000:
        raise ValidationError("n_points", n_points, "must be an integer in [2, 1000] (Gauss points per segment)")
    return np.polynomial.legendre.leggauss(int(n_points))


def _beam_integrand(x, y, dx, x_m, beta, b, e_beam, g_shear):
    """Compliance density (m/N per unit curve parameter) of the three beam terms."""
    c2, s2 = np.cos(beta) ** 2, np.sin(beta) ** 2
    area = 2.0 * y * b
    inertia = b * (2.0 * y) ** 3 / 12.0
    bend = c2 * (x_m - x) ** 2 / (e_beam * inertia)
    shear = SHEAR_FACTOR * c2 / (g_shear * area)
    axial = s2 / (e_beam * area)
    return bend * dx, shear * dx, axial * dx


def tooth_compliance(tooth: ToothGeometry, r_load, face_width: float, *, n_points: int = 32,
                     plane_strain: bool = True) -> dict[str, np.ndarray]:
    """Compliance (m/N) of one tooth for a unit normal force at involute radius ``r_load`` (m).

    Returns ``{"bending", "shear", "axial", "foundation"}`` arrays shaped like r_load (see
    the module docstring for the formulas). ``face_width`` in m.
    """
    r = np.atleast_1d(np.asarray(r_load, dtype=float))
    if np.any(r < tooth.form_radius * (1 - 1e-9)) or np.any(r > tooth.tip_radius * (1 + 1e-9)):
        raise ValidationError("r_load", r.tolist(), f"must lie on the involute, in [{tooth.form_radius}, "
                              f"{tooth.tip_radius}] m")
    t, w = _gauss(n_points)
    e, nu = tooth.youngs_modulus, tooth.poisson
    e_beam = e / (1.0 - nu * nu) if plane_strain else e
    g_shear = e / (2.0 * (1.0 + nu))
    beta = tooth.load_angle(r)[:, None]
    x_m = tooth.base_radius / np.cos(beta)

    # fillet: gamma in [0, pi/2 - alpha], the same nodes for every load point
    half = 0.5 * tooth.fillet_end
    gamma = half * (1.0 + t)
    xf, yf, dxf, _, _ = tooth.fillet(gamma)
    parts_f = _beam_integrand(xf[None, :], yf[None, :], dxf[None, :], x_m, beta, face_width, e_beam, g_shear)
    parts_f = [half * (p @ w) for p in parts_f]

    # involute: radius in [r_F, r_load], nodes mapped per load point
    r_f = tooth.form_radius
    half_r = 0.5 * (r - r_f)[:, None]
    rr = r_f + half_r * (1.0 + t[None, :])
    xi, yi, dxi, _ = tooth.involute_point(rr)
    parts_i = _beam_integrand(xi, yi, dxi, x_m, beta, face_width, e_beam, g_shear)
    parts_i = [(half_r * p) @ w for p in parts_i]

    out = {name: (pf + pi).reshape(np.shape(r_load)) for name, pf, pi in
           zip(("bending", "shear", "axial"), parts_f, parts_i)}
    out["foundation"] = foundation_compliance(tooth, r, face_width).reshape(np.shape(r_load))
    return out


def foundation_compliance(tooth: ToothGeometry, r_load, face_width: float) -> np.ndarray:
    """Fillet-foundation compliance (m/N) after Sainsot, Velex & Duverger 2004.

    ``r_load`` (m) the contact radius, ``face_width`` (m). See the module docstring.
    """
    r = np.asarray(r_load, dtype=float)
    beta = tooth.load_angle(r)
    theta_f = tooth.root_half_angle
    r_root = tooth.root_radius
    h_f = r_root / tooth.bore_radius
    basis = np.array([1.0 / theta_f ** 2, h_f ** 2, h_f / theta_f, 1.0 / theta_f, h_f, 1.0])
    l_s, m_s, p_s, q_s = SAINSOT_COEFFICIENTS @ basis
    u_f = tooth.base_radius / np.cos(beta) - r_root
    s_f = 2.0 * r_root * theta_f
    ratio = u_f / s_f
    return np.cos(beta) ** 2 / (tooth.youngs_modulus * face_width) * (
        l_s * ratio ** 2 + m_s * ratio + p_s * (1.0 + q_s * np.tan(beta) ** 2))


def hertz_compliance(pair: GearPair) -> float:
    """Linearised Hertzian contact compliance 1/k_h = 2 / (pi b E*) (m/N), Yang & Lin 1987."""
    g1, g2 = pair.gear(1), pair.gear(2)
    inv_e_star = (1 - g1.poisson ** 2) / g1.youngs_modulus + (1 - g2.poisson ** 2) / g2.youngs_modulus
    return 2.0 * inv_e_star / (math.pi * pair.face_width)


def pair_compliance(pair: GearPair, xi, *, n_points: int = 32, plane_strain: bool = True) -> dict[str, np.ndarray]:
    """Compliance terms (m/N) of one tooth pair at engagement positions ``xi`` (mesh cycles).

    ``xi = 0`` where the pair enters contact (point A), ``xi = eps_alpha`` where it leaves
    (E); the contact point is ``g = g_A + xi p_b`` on the line of action. Keys:
    ``bending1, shear1, axial1, foundation1`` (pinion), the same with 2 (gear),
    ``hertz`` and ``total``.
    """
    xi = np.asarray(xi, dtype=float)
    eps = pair.contact_ratio
    if np.any(xi < -1e-9) or np.any(xi > eps + 1e-9):
        raise ValidationError("xi", float(xi.min() if np.any(xi < 0) else xi.max()),
                              f"engagement positions must lie in [0, {eps:.6g}] mesh cycles")
    xi = np.clip(xi, 0.0, eps)
    g = pair.path.A + xi * pair.base_pitch
    r1, r2 = pair.radii_at(g)
    out: dict[str, np.ndarray] = {}
    total = np.full(xi.shape, hertz_compliance(pair))
    out["hertz"] = total.copy()
    for i, r in ((1, r1), (2, r2)):
        parts = tooth_compliance(pair.gear(i), r, pair.face_width, n_points=n_points, plane_strain=plane_strain)
        for name, value in parts.items():
            out[f"{name}{i}"] = value
            total = total + value
    out["total"] = total
    return out


def pair_stiffness(pair: GearPair, xi, *, n_points: int = 32, plane_strain: bool = True) -> np.ndarray:
    """Stiffness (N/m) of one tooth pair along the line of action at engagement ``xi`` (mesh cycles)."""
    return 1.0 / pair_compliance(pair, xi, n_points=n_points, plane_strain=plane_strain)["total"]


def mesh_stiffness(pair: GearPair, phi, *, n_points: int = 32, plane_strain: bool = True) -> np.ndarray:
    """Mesh stiffness k_m(phi) (N/m) of perfect gears: the sum over the pairs in contact.

    ``phi`` in mesh cycles; the pair that entered at the integer ``N`` is in contact for
    ``0 <= phi - N < eps_alpha`` (each cycle starts with the double-contact zone, as in
    :meth:`MeshTable.rectangular`).
    """
    phi = np.asarray(phi, dtype=float)
    eps = pair.contact_ratio
    frac = np.mod(phi, 1.0)
    total = np.zeros(phi.shape)
    for q in range(int(math.ceil(eps)) + 1):
        xi = frac + q
        inside = xi < eps
        if np.any(inside):
            total[inside] += pair_stiffness(pair, xi[inside], n_points=n_points, plane_strain=plane_strain)
    return total


__all__ = ["tooth_compliance", "foundation_compliance", "hertz_compliance", "pair_compliance",
           "pair_stiffness", "mesh_stiffness", "SAINSOT_COEFFICIENTS"]
