"""Campbell (interference) diagram: where the mesh orders meet the natural frequencies.

The linearised model (:mod:`dytem_fast.modes`) has no speed-dependent terms (no
gyroscopic coupling in a torsional/translational spur-gear model), so its natural
frequencies are horizontal lines against pinion speed n1. The excitation of order k
(k times the mesh frequency f_m = z1 n1 / 60) is the line f = k z1 n1 / 60 through the
origin; it crosses mode i at the critical speed

    n_ik = 60 f_i / (k z1)   (rev/min),

the order-1 values being those of ``dytem modes`` and the order-2 ones its "f_mesh = f/2"
column (VDI 3720; ISO 6336-1, 6.5: the main resonance n_E1 is the order-1 crossing of the
mesh mode). The mesh stiffness varies over the mesh cycle between single- and
double-tooth contact, so each natural frequency is drawn as a band: the frequencies at
the lowest and the highest stiffness of the mesh table (single and double contact for
1 < contact ratio < 2), the line at its time mean. A crossing is listed with its band of
speeds, and with the mode's share of strain energy in the mesh: modes with little mesh
participation are barely excited by the mesh, however exactly an order meets them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from .errors import ValidationError
from .modes import DOF_NAMES, matrices, modes
from .system import GearSystem

DEFAULT_ORDERS = (1.0, 2.0, 3.0)


@dataclass(frozen=True)
class Campbell:
    """Natural frequencies (rad/s, rigid-body mode left out; ``mode`` numbers as in
    ``dytem modes``, 1 being the rigid body), at the mean, lowest and highest mesh
    stiffness, the orders drawn, and the crossings within ``rpm_range``."""

    system: GearSystem
    orders: tuple[float, ...]
    rpm_range: tuple[float, float]
    mode: np.ndarray  # (m,) mode numbers, 2..6
    omega: np.ndarray  # (m,) at the mean mesh stiffness (rad/s)
    omega_single: np.ndarray  # (m,) at the lowest stiffness of the table (single contact)
    omega_double: np.ndarray  # (m,) at the highest stiffness (double contact)
    mesh_energy: np.ndarray  # (m,) share of the mode's strain energy in the mesh spring
    dof: tuple[str, ...]  # (m,) the coordinate with the largest kinetic energy share
    crossings: pd.DataFrame

    def critical_speeds(self, min_mesh_energy: float = 0.0) -> pd.DataFrame:
        """The crossings of modes with at least ``min_mesh_energy`` mesh participation."""
        return self.crossings[self.crossings["mesh_energy"] >= min_mesh_energy]


def contact_stiffness(system: GearSystem) -> tuple[float, float, float]:
    """(lowest, mean, highest) mesh stiffness of the system's mesh table (N/m): single
    contact, time mean, double contact for a contact ratio between 1 and 2."""
    k = np.asarray(system.mesh.mesh_stiffness, dtype=float)
    return float(k.min()), float(system.mesh.mean_stiffness), float(k.max())


def _mode_data(system: GearSystem):
    omega, shapes = modes(system)
    M, K, _ = matrices(system)
    g = np.array([0, system.base_radius_pinion, -system.base_radius_gear, 0, -1.0, 1.0])
    km = system.mesh.mean_stiffness
    keep = np.flatnonzero(omega > 1e-6 * omega[-1])  # the rigid-body rotation has none
    energy = np.array([km * (g @ shapes[:, i]) ** 2 / (shapes[:, i] @ K @ shapes[:, i]) for i in keep])
    sqrt_m = np.sqrt(np.diag(M))
    dof = tuple(DOF_NAMES[int(np.argmax(np.abs(shapes[:, i]) * sqrt_m))] for i in keep)
    return keep, omega[keep], energy, dof


def critical_speed(system: GearSystem, omega, order) -> np.ndarray:
    """Pinion speed (rpm) at which order ``order`` of the mesh frequency equals ``omega``
    (rad/s): n = 60 omega / (2 pi order z1)."""
    return 60.0 * np.asarray(omega, dtype=float) / (2 * np.pi * float(order) * system.teeth_pinion)


def campbell(system: GearSystem, orders=DEFAULT_ORDERS, rpm_range: tuple[float, float] | None = None) -> Campbell:
    """The Campbell diagram of ``system``: natural frequencies at the mean, single- and
    double-contact mesh stiffness, and every crossing of a mode with a mesh order within
    ``rpm_range`` (default: up to 1.25 times the order-1 critical speed of the mode with
    the largest mesh participation, the mesh mode)."""
    orders = tuple(float(o) for o in np.atleast_1d(orders))
    if not orders or any(not np.isfinite(o) or o <= 0 for o in orders):
        raise ValidationError("orders", list(orders), "must be positive numbers (mesh orders, e.g. 0.5,1,2,3)")
    k_lo, _, k_hi = contact_stiffness(system)
    keep, omega, energy, dof = _mode_data(system)
    omega_lo = modes(system, k_lo)[0][keep]
    omega_hi = modes(system, k_hi)[0][keep]
    if rpm_range is None:
        mesh_mode = int(np.argmax(energy))
        rpm_range = (0.0, 1.25 * float(critical_speed(system, omega[mesh_mode], 1.0)))
    lo, hi = (float(v) for v in rpm_range)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0 <= lo < hi):
        raise ValidationError("rpm_range", [lo, hi], "must be 0 <= rpm_min < rpm_max (rev/min)")
    rows = []
    for order in orders:
        for i in range(omega.size):
            n = float(critical_speed(system, omega[i], order))
            if lo <= n <= hi:
                rows.append({"order": order, "mode": int(keep[i]) + 1, "omega": float(omega[i]),
                             "frequency": float(omega[i] / (2 * np.pi)), "rpm": n,
                             "rpm_single": float(critical_speed(system, omega_lo[i], order)),
                             "rpm_double": float(critical_speed(system, omega_hi[i], order)),
                             "mesh_energy": float(energy[i]), "dof": dof[i]})
    cols = ["order", "mode", "omega", "frequency", "rpm", "rpm_single", "rpm_double", "mesh_energy", "dof"]
    crossings = pd.DataFrame(rows, columns=cols).sort_values(["rpm", "order"], ignore_index=True)
    crossings.attrs["units"] = {"order": "-", "mode": "-", "omega": "rad/s", "frequency": "Hz",
                                "rpm": "rev/min", "rpm_single": "rev/min", "rpm_double": "rev/min",
                                "mesh_energy": "-", "dof": "-"}
    return Campbell(system, orders, (lo, hi), keep + 1, omega, omega_lo, omega_hi, energy, dof,
                    crossings)
