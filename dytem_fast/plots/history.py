"""Figures of one operating point (its recorded history) and of a mesh excitation."""

from __future__ import annotations

import numpy as np

from ._common import plt

REGIME_SHADES = {2: ("#f4a259", "separation"), 3: ("#d1495b", "back-side contact")}


def _shade_regimes(axes, x: np.ndarray, regime: np.ndarray) -> list[str]:
    """Shade the runs of separation and back-side contact in every panel; returns the
    regimes shaded."""
    shaded = []
    for reg, (colour, _) in REGIME_SHADES.items():
        inside = regime == reg
        if not inside.any():
            continue
        shaded.append(reg)
        edges = np.flatnonzero(np.diff(np.r_[0, inside.astype(int), 0]))
        dx = x[1] - x[0] if x.size > 1 else 1.0
        for a, b in zip(edges[::2], edges[1::2]):
            for ax in axes:
                ax.axvspan(x[a] - 0.5 * dx, x[b - 1] + 0.5 * dx, color=colour, alpha=0.22,
                           lw=0, gid=f"regime-{reg}")
    return shaded


def plot_history(response, axes=None, *, x: str = "cycles"):
    """The whole recording window of one operating point: mesh force (N, with W0), DTE
    (µm), bearing forces (N) and shaft torques (N·m; not in DYTE), against mesh cycles
    (``x="cycles"``) or time (``x="time"``, ms), separation and back-side contact shaded.
    Returns the Figure."""
    from ..errors import ValidationError

    h = response.history
    if h is None or h.empty:
        raise ValueError("the response holds no history (simulate(..., history=True))")
    if x not in ("cycles", "time"):
        raise ValidationError("x", x, "must be cycles or time")
    dyte = response.settings.model == "dyte"
    n_panels = 3 if dyte else 4
    if axes is None:
        fig, axes = plt().subplots(n_panels, 1, figsize=(10, 2.3 * n_panels + 0.6), sharex=True)
    else:
        axes = list(np.atleast_1d(axes))
        fig = axes[0].figure
    axes = list(axes)
    if x == "cycles":
        xs = h["position"].to_numpy() - h["position"].iloc[0]
        xlabel = (f"mesh cycles from the start of the recording window "
                  f"({response.settings.points_per_cycle} points per cycle)")
    else:
        xs = (h["time"].to_numpy() - h["time"].iloc[0]) * 1e3
        xlabel = "time from the start of the recording window (ms)"
    w0 = response.system.static_load
    ax = axes[0]
    ax.plot(xs, h["mesh_force"], lw=1.2, color="C0", label="mesh force W")
    ax.axhline(w0, color="0.5", lw=0.8, ls=":", label=f"static load W0 = {w0:.4g} N")
    ax.set_ylabel("mesh force (N)")
    ax = axes[1]
    ax.plot(xs, h["dte"] * 1e6, lw=1.2, color="C1", label="DTE x = R1 θ1 − R2 θ2")
    ax.plot(xs, h["static_te"] * 1e6, lw=0.9, ls="--", color="0.4", label="loaded STE x_s")
    ax.set_ylabel("transmission error (µm)")
    ax = axes[2]
    ax.plot(xs, h["bearing_force_pinion"], lw=1.1, color="C2", label="pinion bearing")
    ax.plot(xs, -h["bearing_force_gear"], lw=1.1, ls="--", color="C3",
            label="gear bearing (sign reversed)")
    ax.set_ylabel("bearing force (N)")
    if not dyte:
        ax = axes[3]
        ax.plot(xs, h["shaft_torque_pinion"], lw=1.1, color="C4", label="pinion shaft")
        ax.plot(xs, h["shaft_torque_gear"], lw=1.1, ls="--", color="C5", label="gear shaft")
        ax.set_ylabel("shaft torque (N·m)")
    shaded = _shade_regimes(axes[:n_panels], xs, h["regime"].to_numpy())
    for reg in shaded:
        colour, name = REGIME_SHADES[reg]
        axes[0].axvspan(np.nan, np.nan, color=colour, alpha=0.22, label=name)
    for ax in axes[:n_panels]:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7.5, loc="upper right", ncol=3)
    axes[n_panels - 1].set_xlabel(xlabel)
    s = response.system
    m = response.metrics
    fig.suptitle(f"{s.name or 'system'} at {response.rpm:g} rpm ({'DYTE' if dyte else 'DYTEM'}): "
                 f"df pinion {m.get('df_pinion', float('nan')):.3g}, gear "
                 f"{m.get('df_gear', float('nan')):.3g}, separation "
                 f"{100 * m.get('separation_fraction', 0):.0f} % of the window")
    fig.tight_layout()
    return fig


def plot_mesh(mesh, axes=None, *, title: str | None = None):
    """The mesh excitation over its period (top: mesh stiffness k_m in N/(mm·µm), loaded
    STE in µm, against the mesh position φ) and one tooth pair over its engagement ξ
    (bottom: the pair stiffness when the table was computed from geometry, its load
    share, the root stress per unit load of pinion and gear). Returns the Figure."""
    if axes is None:
        fig = plt().figure(figsize=(12, 7))
        gs = fig.add_gridspec(2, 6)
        axes = [fig.add_subplot(gs[0, 0:3]), fig.add_subplot(gs[0, 3:6]),
                fig.add_subplot(gs[1, 0:2]), fig.add_subplot(gs[1, 2:4]), fig.add_subplot(gs[1, 4:6])]
    else:
        axes = list(np.atleast_1d(axes))
        fig = axes[0].figure
    phi = np.linspace(0.0, mesh.period, max(400, 8 * mesh.samples), endpoint=False)
    k, x = mesh.evaluate(phi)
    to_n_mm_um = 1e-9  # N/m -> N/(mm·µm)
    axes[0].plot(phi, k * to_n_mm_um, lw=1.3)
    axes[0].axhline(mesh.mean_stiffness * to_n_mm_um, color="0.5", ls=":", lw=0.8,
                    label=f"mean {mesh.mean_stiffness * to_n_mm_um:.4g} N/(mm·µm)")
    axes[0].set_xlabel("mesh position φ (mesh cycles)")
    axes[0].set_ylabel("mesh stiffness k_m (N/(mm·µm))")
    axes[0].legend(fontsize=8)
    axes[1].plot(phi, x * 1e6, lw=1.3)
    axes[1].set_xlabel("mesh position φ (mesh cycles)")
    axes[1].set_ylabel(f"loaded STE x_s at {mesh.static_load:.4g} N (µm)")
    xi = np.linspace(0.0, mesh.contact_ratio, 400, endpoint=False)
    if mesh.rebuild is not None and mesh.rebuild.name == "from_geometry":
        from ..mesh.stiffness import pair_stiffness

        opts = mesh.rebuild.options
        ks = pair_stiffness(opts["pair"], xi, n_points=opts.get("n_points", 32))
        axes[2].plot(xi, ks * to_n_mm_um, lw=1.3)
        axes[2].set_ylabel("one tooth pair: stiffness (N/(mm·µm))")
    else:
        axes[2].text(0.5, 0.5, "pair stiffness: only for a mesh\ncomputed from geometry",
                     ha="center", va="center", transform=axes[2].transAxes, fontsize=8, color="0.4")
        axes[2].set_ylabel("one tooth pair: stiffness (N/(mm·µm))")
    share, s1, s2 = mesh.engagement(xi)
    axes[3].plot(xi, share, lw=1.3)
    axes[3].set_ylabel("one tooth pair: load share (-)")
    axes[4].plot(xi, s1 * 1e-3, lw=1.3, label="pinion")
    axes[4].plot(xi, s2 * 1e-3, lw=1.3, ls="--", label="gear")
    axes[4].set_ylabel("root stress per unit load (kPa/N)")
    axes[4].legend(fontsize=8)
    for ax in axes[2:5]:
        ax.set_xlabel("engagement ξ of one pair (mesh cycles)")
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(title or (f"Mesh excitation ({mesh.source}): period {mesh.period:g} mesh "
                           f"cycle(s), contact ratio {mesh.contact_ratio:.3f}, "
                           f"static load W0 = {mesh.static_load:.4g} N"), fontsize=10)
    fig.tight_layout()
    return fig
