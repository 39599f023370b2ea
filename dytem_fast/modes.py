"""Undamped natural frequencies and mode shapes of the linearised model.

With the mesh in contact and its stiffness at a constant value k_m, the six equations of
motion (MODEL.md eq. 1-6) are ``M q'' + K q = 0`` for ``q = (thD, th1, th2, thL, y1, y2)``
with ``M = diag(ID, I1, I2, IL, m1, m2)`` and

    K = kt1 a a^T + kt2 b b^T + k1 e5 e5^T + k2 e6 e6^T + k_m g g^T,
    a = e1 - e2,  b = e3 - e4,  g = R1 e2 - R2 e3 - e5 + e6

(g is the gradient of the mesh deflection delta = R1 th1 - R2 th2 + y2 - y1). The
generalised symmetric eigenproblem is solved in its mass-normalised form
``M^-1/2 K M^-1/2``, so the frequencies are real and ascending; the first is the
rigid-body zero.
"""

from __future__ import annotations

import numpy as np

from .system import GearSystem

DOF_NAMES = ("theta_drive", "theta_pinion", "theta_gear", "theta_load", "y_pinion", "y_gear")


def _coupling(shaft_pinion: float, shaft_gear: float, bearing_pinion: float,
              bearing_gear: float, mesh: float, r1: float, r2: float) -> np.ndarray:
    """The 6 x 6 matrix ``t1 a a^T + t2 b b^T + b1 e5 e5^T + b2 e6 e6^T + m g g^T`` of the
    module docstring: the stiffness matrix from stiffnesses, the damping matrix from
    dampings (shafts, bearings, mesh; base radii r1, r2)."""
    a = np.array([1.0, -1.0, 0, 0, 0, 0])
    b = np.array([0, 0, 1.0, -1.0, 0, 0])
    e5 = np.eye(6)[4]
    e6 = np.eye(6)[5]
    g = np.array([0, r1, -r2, 0, -1.0, 1.0])
    return (shaft_pinion * np.outer(a, a) + shaft_gear * np.outer(b, b)
            + bearing_pinion * np.outer(e5, e5) + bearing_gear * np.outer(e6, e6)
            + mesh * np.outer(g, g))


def mesh_stiffness_matrix(kt1: float, kt2: float, k1: float, k2: float, km: float,
                          r1: float, r2: float) -> np.ndarray:
    """The stiffness matrix of the linearised 6-DOF model (module docstring) from shaft
    stiffnesses kt1, kt2 (N m/rad), bearing stiffnesses k1, k2 and mesh stiffness km
    (N/m), base radii r1, r2 (m); dytem_fast.shooting builds its reduced space from it."""
    return _coupling(kt1, kt2, k1, k2, km, r1, r2)


def pair_stiffness_matrix(km: float, r1: float, r2: float) -> np.ndarray:
    """The 2 x 2 stiffness matrix of the gear pair alone (model DYTE, MODEL.md section
    10), q = (th1, th2): km g g^T, g = (r1, -r2)."""
    g = np.array([r1, -r2])
    return km * np.outer(g, g)


def matrices(system: GearSystem, mesh_stiffness: float | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mass, stiffness, damping) matrices of the linearised 6-DOF model; the damping uses
    the mesh damping at ``mesh_stiffness`` (default: the time mean of the mesh table)."""
    s = system
    km = s.mesh.mean_stiffness if mesh_stiffness is None else float(mesh_stiffness)
    mass = np.diag([s.inertia_drive, s.inertia_pinion, s.inertia_gear, s.inertia_load,
                    s.mass_pinion, s.mass_gear])
    ct1, ct2 = s.shaft_damping_values
    cm = s.mesh_damping if s.mesh_damping is not None else 2 * s.mesh_damping_ratio * np.sqrt(km * s.mesh_mass)
    stiffness = mesh_stiffness_matrix(s.shaft_stiffness_pinion, s.shaft_stiffness_gear,
                                      s.bearing_stiffness_pinion, s.bearing_stiffness_gear, km,
                                      s.base_radius_pinion, s.base_radius_gear)
    damping = _coupling(ct1, ct2, s.bearing_damping_pinion, s.bearing_damping_gear, cm,
                        s.base_radius_pinion, s.base_radius_gear)
    return mass, stiffness, damping


def modes(system: GearSystem, mesh_stiffness: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Natural frequencies (rad/s, ascending, 6) and mass-normalised mode shapes (6 x 6,
    one column per mode, ``phi^T M phi = I``), at the mean mesh stiffness by default."""
    mass, stiffness, _ = matrices(system, mesh_stiffness)
    minv_half = np.diag(1.0 / np.sqrt(np.diag(mass)))
    w2, v = np.linalg.eigh(minv_half @ stiffness @ minv_half)
    w2 = np.clip(w2, 0.0, None)
    return np.sqrt(w2), minv_half @ v


def natural_frequencies(system: GearSystem, mesh_stiffness: float | None = None) -> np.ndarray:
    """The 6 undamped natural frequencies in rad/s, ascending (the first is the rigid-body
    zero), at ``mesh_stiffness`` (N/m; default the time mean of the mesh table)."""
    return modes(system, mesh_stiffness)[0]


def resonance_speeds(system: GearSystem, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pinion speeds (rpm) at which each natural frequency ``omega`` (rad/s) is met by the
    mesh frequency z1 n/60 (first array), and by its second harmonic, i.e. the mesh
    frequency is half the natural frequency (second array: the "subharmonic" peaks the
    paper finds at half the resonance speed, e.g. System A near 6000 rpm)."""
    f = np.asarray(omega) / (2 * np.pi)
    n_mesh = 60.0 * f / system.teeth_pinion
    return n_mesh, 0.5 * n_mesh


def modal_damping(system: GearSystem, mesh_stiffness: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(natural frequencies |lambda| in rad/s, damping ratios -Re(lambda) / |lambda|) of the
    damped linearised model (issue 12), one per oscillatory mode in ascending frequency:
    the eigenvalues lambda of the first-order form [[0, I], [-M^-1 K, -M^-1 C]] with
    Im(lambda) > 0 (C with the mesh damping at ``mesh_stiffness``; the rigid-body and any
    overdamped modes have none). For light damping |lambda| is the undamped frequency of
    :func:`modes` to O(zeta^2) (Meirovitch, Elements of Vibration Analysis, 1986, 4.12)."""
    mass, stiffness, damping = matrices(system, mesh_stiffness)
    minv = np.diag(1.0 / np.diag(mass))
    n = mass.shape[0]
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ stiffness, -minv @ damping]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-9 * np.abs(lam).max()]
    lam = lam[np.argsort(np.abs(lam))]
    w = np.abs(lam)
    return w, -lam.real / w
