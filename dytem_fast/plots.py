"""Figures: dynamic factor against speed, heat maps of 2-D sweeps, time histories.

Every function takes results and an optional ``ax`` (or ``axes``), returns the Axes and
never calls ``show()``; axes carry units. The Agg backend is used when no display is
available, so the functions work on servers and in CI.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

GRID_COLUMNS = ("system", "model", "method", "rpm", "mesh_frequency", "branch")
FACTOR_NAMES = {"df_pinion": "dynamic factor, pinion (stress based)",
                "df_gear": "dynamic factor, gear (stress based)",
                "df_force": "dynamic factor (force based)"}


#: speed axes of the dynamic-factor plots: column -> axis label
SPEED_AXES = {"rpm": "pinion speed (rev/min)",
              "resonance_ratio": "resonance ratio N = n1 / n_E1 (ISO 6336-1) (-)"}


def _speed_column(df: pd.DataFrame, x: str) -> str:
    from .errors import ValidationError

    if x not in SPEED_AXES:
        raise ValidationError("--x", x, f"must be one of {', '.join(SPEED_AXES)}")
    if x != "rpm" and (x not in df or not np.isfinite(df[x].to_numpy(float)).any()):
        raise ValidationError("--x", x, "the results have no ISO 6336-1 view (a mesh from [gears] is needed)")
    return x


def _finish_speed_axes(axes, metrics, title, legend_size, x: str = "rpm"):
    """Labels, grid, legend and title of the dynamic-factor-against-speed panels."""
    for ax, metric in zip(axes, metrics):
        ax.set_xlabel(SPEED_AXES[x])
        ax.set_ylabel(FACTOR_NAMES.get(metric, metric) + " (-)")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=legend_size)
    if title:
        axes[0].figure.suptitle(title)
    axes[0].figure.tight_layout()


def _plt():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _has_display() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def varied_columns(df: pd.DataFrame) -> list[str]:
    """The varied-parameter columns of a sweep result (between ``method`` and ``rpm``)."""
    cols = list(df.columns)
    if "method" in cols and "rpm" in cols:
        return [c for c in cols[cols.index("method") + 1: cols.index("rpm")] if c not in GRID_COLUMNS]
    return []


def _fmt(value, unit: str) -> str:
    if isinstance(value, float) and unit == "m" and abs(value) < 1e-3:
        return f"{value * 1e6:.4g} um"  # tip relief, backlash: micrometres
    if isinstance(value, float):
        return f"{value:.4g} {unit}".strip() if unit not in ("-", "") else f"{value:.4g}"
    return str(value)


def _groups(df: pd.DataFrame, units: dict) -> list[tuple[str, pd.DataFrame]]:
    keys = ["system"] + ([] if df["model"].nunique() <= 1 else ["model"]) if "system" in df else []
    keys += varied_columns(df)
    if not keys:
        return [("", df)]
    out = []
    for vals, sub in df.groupby(keys, sort=False, observed=True):
        vals = vals if isinstance(vals, tuple) else (vals,)
        label = ", ".join(_fmt(v, units.get(k, "")) if k not in ("system", "model") else str(v)
                          for k, v in zip(keys, vals))
        out.append((label, sub.sort_values("rpm")))
    return out


def plot_dynamic_factors(df: pd.DataFrame, axes=None, *, metrics=("df_pinion", "df_gear"),
                         title: str | None = None, x: str = "rpm", kv: bool = True):
    """Dynamic factor against pinion speed (``x="rpm"``) or the ISO resonance ratio
    (``x="resonance_ratio"``): one panel per metric (pinion, gear), one curve per system /
    model / varied-parameter value, and, with ``kv``, the ISO 6336-1 method B K_v of the same
    points dash-dotted in the curve's colour. Failed points are left out."""
    plt = _plt()
    x = _speed_column(df, x)
    units = df.attrs.get("units", {})
    if axes is None:
        fig, axes = plt.subplots(1, len(metrics), figsize=(6 * len(metrics), 4.2), sharey=True,
                                 squeeze=False)
        axes = axes[0]
    ok = df[df["status"].astype(str) == "ok"] if "status" in df else df
    draw_kv = kv and "kv_iso" in ok and np.isfinite(ok["kv_iso"].to_numpy(float)).any()
    for ax, metric in zip(axes, metrics):
        kv_labelled = False
        for label, sub in _groups(ok, units):
            style = "--" if "branch" in sub and (sub["branch"] == "down").all() else "-"
            dyte = "model" in sub and (sub["model"].astype(str) == "dyte").all()
            if dyte:
                style = ":"  # the gear-pair-only model, drawn over the 6-DOF curve
            line, = ax.plot(sub[x], sub[metric], style, lw=1.4, label=label)
            if draw_kv and not dyte and np.isfinite(sub["kv_iso"].to_numpy(float)).any():
                ax.plot(sub[x], sub["kv_iso"], "-.", lw=0.9, color=line.get_color(),
                        label=None if kv_labelled else "K_v, ISO 6336-1 method B (dash-dot)")
                kv_labelled = True
    _finish_speed_axes(axes, metrics, title, 8, x)
    return axes


# ------------------------------------------ continuation sweeps (branch, stable, jump columns)
BRANCH_COLOURS = {"up": "C0", "down": "C3", "middle": "0.45", "none": "C2"}


def _segments(sub: pd.DataFrame, speeds: np.ndarray) -> list[pd.DataFrame]:
    """Runs of rows of one branch (sorted by rpm) to draw as one line: consecutive grid
    speeds, the same stability (stable, unstable, no orbit), and no jump in between."""
    pos = np.searchsorted(speeds, sub["rpm"].to_numpy())
    stable = sub["stable"].fillna(False).to_numpy(bool)
    stab = np.where(sub["converged"].to_numpy(bool), stable.astype(int), -1)
    jump = sub["jump"].to_numpy()
    down = (sub["branch"].astype(str) == "down").to_numpy()
    cuts = [0]
    for k in range(1, len(sub)):
        # a jump row is the last of its branch in the sweep direction: up -> the next
        # speed, down -> the previous speed is the landing point
        jumped = (jump[k - 1] and not down[k - 1]) or (jump[k] and down[k])
        if pos[k] != pos[k - 1] + 1 or stab[k] != stab[k - 1] or jumped:
            cuts.append(k)
    cuts.append(len(sub))
    return [sub.iloc[a:b] for a, b in zip(cuts[:-1], cuts[1:])]


def plot_branches(df: pd.DataFrame, axes=None, *, metrics=("df_pinion", "df_gear"),
                  title: str | None = None):
    """Dynamic factor against pinion speed for a continuation sweep
    (:func:`dytem_fast.continuation.continuation_sweep`): every branch (up, down, the
    middle orbit), stable orbits solid, unstable ones dashed, rows without a periodic
    orbit (time-marched) as crosses, and each jump as a dotted arrow from the last speed
    of its branch to where the sweep lands, with the jump speed marked on the axis.
    Colours: one per branch for one curve, else one per system / varied value."""
    plt = _plt()
    units = df.attrs.get("units", {})
    if axes is None:
        fig, axes = plt.subplots(1, len(metrics), figsize=(6.5 * len(metrics), 4.6),
                                 sharey=True, squeeze=False)
        axes = axes[0]
    ok = df[df["status"].astype(str) == "ok"] if "status" in df else df
    groups = _groups(ok, units)
    for ax, metric in zip(axes, metrics):
        for g, (label, sub) in enumerate(groups):
            speeds = np.unique(sub["rpm"].to_numpy())
            prefix = f"{label}: " if len(groups) > 1 and label else ""
            seen = set()
            for br in [b for b in BRANCH_COLOURS if b in set(sub["branch"].astype(str))]:
                rows = sub[sub["branch"].astype(str) == br].sort_values("rpm")
                colour = BRANCH_COLOURS[br] if len(groups) == 1 else f"C{g % 10}"
                for seg in _segments(rows, speeds):
                    conv = bool(seg["converged"].iloc[0])
                    stable = conv and bool(seg["stable"].iloc[0])
                    kind = "stable" if stable else ("unstable" if conv else "no periodic orbit")
                    lab = f"{prefix}{br}, {kind}" if (br, kind) not in seen else None
                    seen.add((br, kind))
                    if not conv:
                        ax.plot(seg["rpm"], seg[metric], "x", ms=4, color=colour, label=lab)
                    else:
                        # up drawn wide under down: where the two agree both show
                        ax.plot(seg["rpm"], seg[metric], "-" if stable else "--",
                                lw={"up": 2.6, "middle": 1.1}.get(br, 1.4), color=colour,
                                label=lab, marker="." if len(seg) == 1 else None,
                                zorder={"up": 2, "down": 3}.get(br, 2.5))
                # the jumps of this branch: arrow to the landing point, speed on the axis
                for i in np.flatnonzero(rows["jump"].to_numpy()):
                    j = i - 1 if br == "down" else i + 1
                    if not 0 <= j < len(rows):
                        continue
                    x0, y0 = rows["rpm"].iloc[i], rows[metric].iloc[i]
                    x1, y1 = rows["rpm"].iloc[j], rows[metric].iloc[j]
                    ax.annotate("", (x1, y1), (x0, y0), arrowprops=dict(
                        arrowstyle="->", ls=":", color=colour, lw=1.2))
                    ax.axvline(x0, color=colour, ls=":", lw=0.8, alpha=0.7)
                    ax.text(x0, 0.01, f" {br} jump\n {x0:.0f} rpm", color=colour, fontsize=7,
                            transform=ax.get_xaxis_transform(), va="bottom",
                            ha="left" if br == "up" else "right")
            if "kv_iso" in sub and np.isfinite(sub["kv_iso"].to_numpy(float)).any():
                first = sub.drop_duplicates("rpm").sort_values("rpm")  # K_v: one value per speed
                ax.plot(first["rpm"], first["kv_iso"], "-.", lw=0.9, color="0.3" if len(groups) == 1 else f"C{g % 10}",
                        label=f"{prefix}K_v, ISO 6336-1 method B")
    _finish_speed_axes(axes, metrics, title, 7)
    return axes


def plot_heatmap(df: pd.DataFrame, param: str, ax=None, *, metric: str = "df_pinion",
                 log: bool | None = None):
    """Heat map of ``metric`` over pinion speed x ``param`` (a 2-D sweep of one system)."""
    plt = _plt()
    units = df.attrs.get("units", {})
    table = df.pivot_table(index=param, columns="rpm", values=metric, observed=True)
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 4.5))
    y = table.index.to_numpy(float)
    x = table.columns.to_numpy(float)
    if log is None:
        log = y.size > 2 and np.all(y > 0) and y.max() / y.min() > 20
    mesh = ax.pcolormesh(x, y, table.to_numpy(), shading="nearest", cmap="viridis")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel("pinion speed (rev/min)")
    ax.set_ylabel(f"{param} ({units.get(param, '-')})")
    ax.figure.colorbar(mesh, ax=ax, label=f"{metric} ({units.get(metric, '-')})")
    return ax


def save_figure(fig, path) -> None:
    """Save at 130 dpi with dytem_fast's creator mark in the file's metadata
    (:mod:`dytem_fast.ownership`: the mark lets a later run replace the file)."""
    from .ownership import figure_metadata

    fig.savefig(path, dpi=130, metadata=figure_metadata(Path(path)))


def plot_results(df: pd.DataFrame, path=None, *, title: str | None = None, x: str = "rpm",
                 kv: bool = True):
    """The natural figure of a result table: heat maps (pinion, gear) for a 2-D sweep of
    one system over speed x one parameter with more than 6 values, both branches of a
    continuation sweep (a ``branch`` column: :func:`plot_branches`), else curves (with the
    ISO K_v and the speed axis ``x`` of :func:`plot_dynamic_factors`). Saves to ``path``
    when given; returns the Figure."""
    plt = _plt()
    if "branch" in df.columns:  # a continuation sweep (issue 7)
        axes = plot_branches(df, title=title)
        if path is not None:
            save_figure(axes[0].figure, path)
        return axes[0].figure
    varied = varied_columns(df)
    two_d = (len(varied) == 1 and df["system"].nunique() == 1 and df[varied[0]].nunique() > 6)
    if two_d:
        fig, axes = plt.subplots(1, 2, figsize=(13, 4.5))
        for ax, metric in zip(axes, ("df_pinion", "df_gear")):
            plot_heatmap(df, varied[0], ax, metric=metric)
            ax.set_title(metric)
        if title:
            fig.suptitle(title)
        fig.tight_layout()
    else:
        axes = plot_dynamic_factors(df, title=title, x=x, kv=kv)
        fig = axes[0].figure
    if path is not None:
        save_figure(fig, path)
    return fig


def plot_history(response, ax=None, *, cycles: int | None = 3):
    """Mesh force and bearing forces against contact point over the last ``cycles`` mesh
    cycles of the recording window (all of it for None), as the paper's Figures 6-8:
    x is the output point index, ``points_per_cycle`` per mesh cycle."""
    plt = _plt()
    h = response.history
    if h is None or h.empty:
        raise ValueError("the response holds no history (simulate(..., history=True))")
    if cycles is not None:
        h = h.iloc[-cycles * response.settings.points_per_cycle:]
    if ax is None:
        _, ax = plt.subplots(figsize=(9, 4))
    x = np.arange(len(h))
    ax.plot(x, h["mesh_force"], lw=1.4, label="mesh force W")
    ax.plot(x, h["bearing_force_pinion"], lw=1.0, label="bearing force, pinion")
    ax.plot(x, -h["bearing_force_gear"], lw=1.0, ls="--", label="bearing force, gear (sign reversed)")
    ax.axhline(response.system.static_load, color="0.5", lw=0.8, ls=":", label="static load W0")
    ppc = response.settings.points_per_cycle
    ax.set_xlabel(f"contact point ({ppc} per mesh cycle)")
    ax.set_ylabel("force (N)")
    ax.set_title(f"{response.system.name or 'system'} at {response.rpm:g} rev/min")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    return ax


def plot_mesh(mesh, axes=None):
    """The mesh excitation over its period: mesh stiffness k_m, loaded STE x_s, and for one
    tooth pair over its engagement the load share and the root stress per unit load of
    pinion and gear (and the pair stiffness when the table was computed from geometry)."""
    plt = _plt()
    if axes is None:
        fig, axes = plt.subplots(2, 2, figsize=(11, 7))
        axes = axes.ravel()
    phi = np.linspace(0.0, mesh.period, max(400, 8 * mesh.samples), endpoint=False)
    k, x = mesh.evaluate(phi)
    axes[0].plot(phi, k, lw=1.3, label="mesh stiffness k_m")
    xi = np.linspace(0.0, mesh.contact_ratio, 400, endpoint=False)
    if mesh.rebuild is not None and mesh.rebuild[0] == "from_geometry":
        from .mesh.stiffness import pair_stiffness

        opts = mesh.rebuild[1]
        axes[0].plot(xi, pair_stiffness(opts["pair"], xi, n_points=opts.get("n_points", 32)),
                     lw=1.0, ls="--", label="one tooth pair (against xi)")
    axes[0].set_xlabel("mesh position phi, engagement xi (mesh cycles)")
    axes[0].set_ylabel("stiffness (N/m)")
    axes[0].legend(fontsize=8)
    axes[1].plot(phi, x * 1e6, lw=1.3)
    axes[1].set_xlabel("mesh position phi (mesh cycles)")
    axes[1].set_ylabel(f"loaded STE x_s at {mesh.static_load:.4g} N (um)")
    share, s1, s2 = mesh.engagement(xi)
    axes[2].plot(xi, share, lw=1.3)
    axes[2].set_xlabel("engagement xi (mesh cycles)")
    axes[2].set_ylabel("load share of one pair (-)")
    axes[3].plot(xi, s1 * 1e-3, lw=1.3, label="pinion")
    axes[3].plot(xi, s2 * 1e-3, lw=1.3, ls="--", label="gear")
    axes[3].set_xlabel("engagement xi (mesh cycles)")
    axes[3].set_ylabel("root stress per unit load (kPa/N)")
    axes[3].legend(fontsize=8)
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].figure.suptitle(repr(mesh), fontsize=9)
    axes[0].figure.tight_layout()
    return axes
