"""Tooth-root stress per unit load at the ISO 6336-3 critical section.

ISO 6336-3:2006 (method B) puts the critical section of an external tooth where the
tangent to the fillet makes 30 deg with the tooth centre line. On the trochoidal fillet
of :meth:`.tooth.ToothGeometry.fillet` the fillet normal turns by ``gamma + phi``
with ``phi = -(v_c tan(gamma) + u_c) / r``, so the 30 deg point solves

    gamma = pi/3 - pi/z + u_c / r + (v_c / r) tan(gamma)

which is ISO 6336-3 method B's ``theta = (2G/z) tan(theta) - H`` with ``G = v_c/m`` and
``H = 2/z (pi/2 - E/m) - pi/3`` (E = u_c for unthinned teeth). There (ISO's closed forms,
here from the curve itself) the chordal root thickness ``s_Fn = 2 y_c`` and the fillet
radius of curvature rho_F.

For a unit normal force at involute radius r, the load angle is ``beta = tan(alpha_r) -
psi_b`` (ISO alpha_Fen) and the force line crosses the centre line at ``x_M = r_b /
cos(beta)``; the bending arm is ``h_F = x_M - x_c`` (ISO h_Fe, for the actual load
point instead of the outer point of single contact). The nominal root stress
(ISO 6336-3, ``sigma_F0 = F_t / (b m) Y_F Y_S`` with ``F_t = F cos(alpha)``)
per unit normal force is then

    sigma / F = 6 h_F cos(beta) / (b s_Fn^2) * Y_S                    (Pa/N)

with the form factor ``Y_F = 6 (h_F/m) cos(beta) / ((s_Fn/m)^2 cos(alpha))``
and the stress correction factor (ISO 6336-3, method B)

    Y_S = (1.2 + 0.13 L) q_s^(1 / (1.21 + 2.3 / L)),  L = s_Fn / h_F,  q_s = s_Fn / (2 rho_F)

(stated valid for 1 <= q_s < 8). As in ISO, the compressive part of the normal force
is not added separately (Y_S, fitted to measured and computed stresses, covers it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ValidationError
from .geometry import GearPair
from .tooth import ToothGeometry, bisect


@dataclass(frozen=True)
class CriticalSection:
    """ISO 6336-3 30 deg critical section of one tooth (SI)."""

    gamma: float  # (rad) rack normal angle of the fillet point (ISO theta)
    x: float  # (m) distance of the section from the gear centre along the centre line
    thickness: float  # (m) chordal root thickness s_Fn
    fillet_radius: float  # (m) radius of curvature rho_F of the fillet there


def critical_section(tooth: ToothGeometry) -> CriticalSection:
    """The 30 deg tangent point of the fillet (see the module docstring)."""
    u_c, v_c = tooth.rack_centre
    r = tooth.reference_radius

    def residual(gamma: float) -> float:
        return math.pi / 3 - math.pi / tooth.z + u_c / r + (v_c / r) * math.tan(gamma) - gamma

    lo, hi = 0.0, tooth.fillet_end
    if not residual(lo) > 0 > residual(hi):
        raise ValidationError("rack_tip_radius_coefficient", tooth.rack_tip_radius / tooth.module,
                              "the 30 deg tangent point is not on the fillet of this tooth")
    gamma = bisect(residual, lo, hi)
    x, y, _, _, rho = tooth.fillet(np.array([gamma]))
    return CriticalSection(gamma=gamma, x=float(x[0]), thickness=2.0 * float(y[0]), fillet_radius=float(rho[0]))


def stress_correction(thickness, arm, fillet_radius):
    """ISO 6336-3 stress correction factor Y_S = (1.2 + 0.13 L) q_s^(1/(1.21 + 2.3/L)) (-); inputs in m."""
    ell = np.asarray(thickness) / np.asarray(arm)
    q_s = np.asarray(thickness) / (2.0 * np.asarray(fillet_radius))
    return (1.2 + 0.13 * ell) * q_s ** (1.0 / (1.21 + 2.3 / ell))


@dataclass(frozen=True)
class RootStress:
    """Root-stress terms for unit normal loads at the radii ``radius`` (m)."""

    radius: np.ndarray  # (m) load point radius
    load_angle: np.ndarray  # (rad) beta = ISO alpha_Fen
    arm: np.ndarray  # (m) bending arm h_F
    form_factor: np.ndarray  # (-) ISO Y_F
    stress_correction: np.ndarray  # (-) ISO Y_S
    stress_per_load: np.ndarray  # (Pa/N) sigma / F_normal


def root_stress(tooth: ToothGeometry, r_load, face_width: float) -> RootStress:
    """Root stress per unit normal load (Pa/N) for loads at involute radii ``r_load`` (m) on a
    tooth of face width ``face_width`` (m); see the module docstring."""
    r = np.asarray(r_load, dtype=float)
    if np.any(r < tooth.base_radius) or np.any(r > tooth.tip_radius * (1 + 1e-9)):
        raise ValidationError("r_load", r.tolist(), "load radii must lie on the involute")
    cs = critical_section(tooth)
    beta = tooth.load_angle(r)
    arm = tooth.base_radius / np.cos(beta) - cs.x
    m, s = tooth.module, cs.thickness
    y_f = 6.0 * (arm / m) * np.cos(beta) / ((s / m) ** 2 * math.cos(tooth.pressure_angle))
    y_s = stress_correction(s, arm, cs.fillet_radius)
    sigma = 6.0 * arm * np.cos(beta) / (face_width * s * s) * y_s
    return RootStress(radius=r, load_angle=beta, arm=arm, form_factor=y_f, stress_correction=y_s,
                      stress_per_load=sigma)


def engagement_stress(pair: GearPair, xi) -> tuple[np.ndarray, np.ndarray]:
    """Root stress per unit tooth-pair load (Pa/N) of the pinion and the gear tooth, with the
    pair at engagement positions ``xi`` (mesh cycles, 0 = entering at A)."""
    xi = np.clip(np.asarray(xi, dtype=float), 0.0, pair.contact_ratio)
    r1, r2 = pair.radii_at(pair.path.A + xi * pair.base_pitch)
    return (root_stress(pair.gear(1), r1, pair.face_width).stress_per_load,
            root_stress(pair.gear(2), r2, pair.face_width).stress_per_load)


__all__ = ["CriticalSection", "critical_section", "stress_correction", "RootStress", "root_stress",
           "engagement_stress"]
