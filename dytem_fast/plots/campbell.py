"""The Campbell (interference) diagram of :mod:`dytem_fast.campbell`."""

from __future__ import annotations

import numpy as np

from ._common import SPEED_AXES, plt


def plot_campbell(c, ax=None, *, title: str | None = None, label_min_energy: float = 0.05):
    """Natural frequencies (Hz) against pinion speed: each mode a line at the mean mesh
    stiffness inside its band between single- and double-contact stiffness, the
    mesh-order lines f = k z1 n1 / 60, and the crossings (critical speeds) as circles,
    labelled with their speed for modes with at least ``label_min_energy`` of their
    strain energy in the mesh (the others drawn faint). ``c``: a
    :class:`dytem_fast.campbell.Campbell`. Returns the Figure."""
    if ax is None:
        _, ax = plt().subplots(figsize=(8.5, 6))
    lo, hi = c.rpm_range
    n = np.array([lo, hi])
    z1 = c.system.teeth_pinion
    # up to the highest order line: modes above it are out of reach of the orders drawn
    f_top = 1.1 * max(c.orders) * z1 * hi / 60.0
    last_label = -np.inf
    strong_modes = np.flatnonzero(c.mesh_energy >= label_min_energy)
    first = int(strong_modes[0]) if strong_modes.size else 0  # the legend entry's mode
    for i in range(c.omega.size):
        f = c.omega[i] / (2 * np.pi)
        strong = c.mesh_energy[i] >= label_min_energy
        alpha = 1.0 if strong else 0.35
        ax.fill_between(n, c.omega_single[i] / (2 * np.pi), c.omega_double[i] / (2 * np.pi),
                        color="C0", alpha=0.18 * alpha, lw=0,
                        label="band: single- to double-contact stiffness" if i == first else None)
        ax.axhline(f, color="C0", lw=1.3 if strong else 0.8, alpha=alpha,
                   label="natural frequency at the mean mesh stiffness" if i == first else None)
        if f < f_top and (strong or f - last_label > 0.03 * f_top):  # no overprinting
            ax.text(hi, f, f" mode {int(c.mode[i])} ({c.dof[i]}, mesh {100 * c.mesh_energy[i]:.0f} %)",
                    fontsize=7, va="center", ha="left", color="C0", alpha=alpha)
            last_label = f
    for j, order in enumerate(c.orders):
        ax.plot(n, order * z1 * n / 60.0, color=f"C{(j + 1) % 10}", lw=1.2,
                label=f"mesh order {order:g}: f = {order:g} z1 n1 / 60")
    cr = c.crossings
    for _, row in cr.iterrows():
        strong = row["mesh_energy"] >= label_min_energy
        ax.plot(row["rpm"], row["frequency"], "o", ms=6 if strong else 4, mfc="white" if strong else "none",
                mec="k", mew=1.2 if strong else 0.6, alpha=1.0 if strong else 0.5, gid="crossing")
        ax.hlines(row["frequency"], row["rpm_double"], row["rpm_single"], color="k", lw=2.5,
                  alpha=0.5 if strong else 0.2)
        if strong:
            ax.annotate(f"{row['rpm']:.0f} rpm", (row["rpm"], row["frequency"]), xytext=(4, 4),
                        textcoords="offset points", fontsize=7)
    ax.plot([], [], "o", mfc="white", mec="k", ls="none",
            label="critical speed (bar: single to double contact)")
    ax.set_xlim(lo, hi)
    ax.set_ylim(0, f_top)
    ax.set_xlabel(SPEED_AXES["rpm"])
    ax.set_ylabel("frequency (Hz)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7.5, loc="upper left")
    ax.set_title(title or f"Campbell diagram: {c.system.name or 'system'} (z1 = {z1})")
    ax.figure.tight_layout()
    return ax.figure
