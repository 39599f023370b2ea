"""Figures against pinion speed: dynamic factors (with ISO K_v, unsettled and failed
points, jumps, critical speeds), continuation branches, heat maps of 2-D sweeps, and the
order amplitudes (against speed, and as a waterfall)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ._common import (FACTOR_NAMES, SPEED_AXES, base_values, curves, display, legend,
                      mark_points, plt, short_name, style, sweep_title, varied_columns)

#: a step of a dynamic factor between neighbouring speeds above this, and this many times
#: larger than the steps on either side, is marked as a jump
JUMP_MARK = 0.3
JUMP_ISOLATION = 2.5


def _speed_column(df: pd.DataFrame, x: str) -> str:
    from ..errors import ValidationError

    if x not in SPEED_AXES:
        raise ValidationError("--x", x, f"must be one of {', '.join(SPEED_AXES)}")
    if x != "rpm" and (x not in df or not np.isfinite(df[x].to_numpy(float)).any()):
        raise ValidationError("--x", x, "the results have no ISO 6336-1 view (a mesh from [gears] is needed)")
    return x


def _panels(axes, n: int, width: float = 6.0, height: float = 4.3, sharey: bool = True):
    if axes is None:
        fig, axes = plt().subplots(1, n, figsize=(width * n, height), sharey=sharey, squeeze=False)
        return fig, list(axes[0])
    axes = list(np.atleast_1d(axes))
    return axes[0].figure, axes


def _iso_axis(ax, df: pd.DataFrame) -> None:
    """The ISO 6336-1 resonance ratio N = n1 / n_E1 as a second speed axis on top, when
    the whole table has one n_E1."""
    if "n_E1" not in df:
        return
    n_e1 = np.unique(df["n_E1"].to_numpy(float))
    n_e1 = n_e1[np.isfinite(n_e1)]
    if n_e1.size != 1:
        return
    ne = float(n_e1[0])
    sec = ax.secondary_xaxis("top", functions=(lambda n: n / ne, lambda r: r * ne))
    sec.set_xlabel(f"resonance ratio N = n1 / n_E1 (ISO 6336-1, n_E1 = {ne:.0f} rpm) (-)", fontsize=8)


def mark_critical_speeds(ax, crossings: pd.DataFrame, *, min_mesh_energy: float = 0.05) -> None:
    """Vertical dotted lines at the critical speeds of a Campbell diagram
    (:func:`dytem_fast.campbell.campbell` ``.crossings``), labelled ``order×mode``, for
    the modes with at least ``min_mesh_energy`` of their strain energy in the mesh."""
    lo, hi = ax.get_xlim()
    for _, c in crossings[crossings["mesh_energy"] >= min_mesh_energy].iterrows():
        if not lo <= c["rpm"] <= hi:
            continue
        ax.axvline(c["rpm"], color="0.35", ls=(0, (1, 2)), lw=0.8, gid="critical-speed")
        ax.text(c["rpm"], 0.99, f" {c['order']:g}× mode {int(c['mode'])}\n {c['rpm']:.0f} rpm",
                transform=ax.get_xaxis_transform(), fontsize=6.5, color="0.3", va="top",
                ha="left", rotation=0)
    ax.set_xlim(lo, hi)


def _mark_jumps(ax, sub: pd.DataFrame, x: str, metric: str, colour) -> None:
    ok = sub[sub["status"].astype(str) == "ok"] if "status" in sub else sub
    if len(ok) < 2:
        return
    step = np.diff(ok[metric].to_numpy(float))
    i = int(np.nanargmax(np.abs(step)))
    # a jump is a step that stands out from its neighbours (a steep but smooth flank
    # of a resonance peak does not)
    if not 0 < i < step.size - 1:  # at the end of the speed range it cannot be told apart
        return
    near = max(abs(step[i - 1]), abs(step[i + 1]))
    if abs(step[i]) < JUMP_MARK or abs(step[i]) < JUMP_ISOLATION * near:
        return
    key = (ok["rpm"].iloc[i], ok["rpm"].iloc[i + 1])
    done = ax.__dict__.setdefault("_dytem_jumps", set())  # one label per speed pair
    xa, xb = ok[x].iloc[i], ok[x].iloc[i + 1]
    ya, yb = ok[metric].iloc[i], ok[metric].iloc[i + 1]
    ax.annotate("", (xb, yb), (xa, ya), arrowprops=dict(arrowstyle="->", color=colour, lw=1.0))
    if key in done:
        return
    done.add(key)
    # labels of several curves' jumps stacked, not printed over each other
    ax.annotate(f"jump {ok['rpm'].iloc[i]:.0f}–{ok['rpm'].iloc[i + 1]:.0f} rpm",
                (0.5 * (xa + xb), max(ya, yb)), xytext=(0, 3 + 9 * (len(done) - 1)),
                textcoords="offset points", fontsize=6.5, color=colour, ha="center",
                va="bottom", gid="jump")


def plot_dynamic_factors(df: pd.DataFrame, axes=None, *, metrics=("df_pinion", "df_gear"),
                         title: str | None = None, x: str = "rpm", kv: bool = True,
                         critical: pd.DataFrame | None = None, iso_axis: bool = True):
    """Dynamic factor against pinion speed (``x="rpm"``, with the ISO resonance ratio on
    a second axis where the table has one n_E1, unless ``iso_axis`` is False) or the ISO
    resonance ratio (``x="resonance_ratio"``): one panel per metric, one curve per
    system / model / varied value (legend: the system, the varied key as a factor of its
    base value), the ISO 6336-1 method B K_v dash-dotted in the curve's colour (``kv``),
    unsettled points as open circles, failed ones as red crosses on the axis, the largest
    jump of each curve (an inner step above 0.3 and 2.5 times the steps beside it) as an arrow,
    and ``critical`` speeds (a Campbell diagram's crossings) as dotted lines. Title:
    ``title``, else the sweep's. Returns the Figure."""
    x = _speed_column(df, x)
    fig, axes = _panels(axes, len(metrics))
    groups = curves(df)
    ok_all = df[df["status"].astype(str) == "ok"] if "status" in df else df
    draw_kv = kv and "kv_iso" in df and np.isfinite(ok_all["kv_iso"].to_numpy(float)).any()
    n_unsettled = n_failed = 0
    for ax, metric in zip(axes, metrics):
        kv_labelled = False
        for i, (label, sub) in enumerate(groups):
            st = style(i, len(groups))
            if "model" in sub and (sub["model"].astype(str) == "dyte").all():
                st["ls"] = ":"  # the gear-pair-only model, drawn over the 6-DOF curve
            ok = sub[sub["status"].astype(str) == "ok"] if "status" in sub else sub
            line, = ax.plot(ok[x], ok[metric], lw=1.4, label=label or None, **st)
            u, f = mark_points(ax, sub, x, metric, line.get_color())
            if ax is axes[0]:
                n_unsettled += u
                n_failed += f
            if draw_kv and st["ls"] != ":" and np.isfinite(ok["kv_iso"].to_numpy(float)).any():
                ax.plot(ok[x], ok["kv_iso"], "-.", lw=0.9, color=line.get_color(),
                        label=None if kv_labelled else "K_v, ISO 6336-1 method B (dash-dot)")
                kv_labelled = True
            if len(groups) <= 6:
                _mark_jumps(ax, sub, x, metric, line.get_color())
        ax.set_xlabel(SPEED_AXES[x])
        ax.set_ylabel(FACTOR_NAMES.get(metric, metric) + " (-)")
        ax.grid(alpha=0.3)
        if x == "rpm" and iso_axis:
            _iso_axis(ax, df)
            if critical is not None:
                mark_critical_speeds(ax, critical)
    # legend entries for the marks, once
    if n_unsettled:
        axes[0].plot([], [], "o", mfc="none", mec="0.3", ls="none", label=f"not settled ({n_unsettled})")
    if n_failed:
        axes[0].plot([], [], "x", color="red", ls="none", label=f"failed ({n_failed})")
    legend(axes)
    title = title or sweep_title(df)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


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


#: how a branch of orbits ends (continuation's ``branch_end``), as labelled in figures
END_LABELS = {"fold": "fold", "branch-point": "branch point", "period-doubling":
              "period doubling", "neimark-sacker": "torus (NS)", "ended": "ends"}


def _mark_branch_ends(ax, rows: pd.DataFrame, br: str, metric: str, colour) -> None:
    """The last orbit of each branch of periodic orbits (``branch_end``): a diamond on
    it and, at the top of the axes, how the branch ends and the located speed (a dashed
    line there). A branch end is not a jump: after a torus bifurcation the response
    can stay near the orbit's amplitude (continuation.py)."""
    if "branch_end" not in rows:
        return
    kinds = rows["branch_end"].astype("string")
    for i in np.flatnonzero(kinds.notna().to_numpy()):
        kind = str(kinds.iloc[i])
        x, y = rows["rpm"].iloc[i], rows[metric].iloc[i]
        at = rows["branch_end_rpm"].iloc[i] if "branch_end_rpm" in rows else np.nan
        ax.plot([x], [y], "D", ms=4.5, mfc="white", mec=colour, zorder=4)
        xl = at if np.isfinite(at) else x
        ax.axvline(xl, color=colour, ls="--", lw=0.7, alpha=0.6)
        speed = f"{at:.0f} rpm" if np.isfinite(at) else f"after {x:.0f} rpm"
        # to the right of the line: the high side of a softening resonance curve lies
        # left of its branch ends
        ax.text(xl, 0.99, f" {br}: {END_LABELS.get(kind, kind)}\n {speed} ", color=colour,
                fontsize=7, transform=ax.get_xaxis_transform(), va="top", ha="left")


def plot_branches(df: pd.DataFrame, axes=None, *, metrics=("df_pinion", "df_gear"),
                  title: str | None = None):
    """Dynamic factor against pinion speed for a continuation sweep
    (:func:`dytem_fast.continuation.continuation_sweep`): every branch (up, down, the
    middle orbit), stable orbits solid, unstable ones dashed, rows without a periodic
    orbit (time-marched) as crosses, each jump (where the amplitude jumps) as a dotted
    arrow from the last speed before it to where the sweep lands, with its speeds on the
    axis, and each branch end (the last orbit of a branch: fold, period doubling, torus)
    as a diamond with its kind and located speed at the top.
    Colours: one per branch for one curve, else one per system / varied value. Returns
    the Figure."""
    fig, axes = _panels(axes, len(metrics), width=6.5, height=4.6)
    ok = df[df["status"].astype(str) == "ok"] if "status" in df else df
    groups = curves(ok)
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
                    ax.text(x0, 0.01, f" {br} jump\n {x0:.0f}→{x1:.0f} rpm", color=colour,
                            fontsize=7, transform=ax.get_xaxis_transform(), va="bottom",
                            ha="left" if br == "up" else "right")
                _mark_branch_ends(ax, rows, br, metric, colour)
            if "kv_iso" in sub and np.isfinite(sub["kv_iso"].to_numpy(float)).any():
                first = sub.drop_duplicates("rpm").sort_values("rpm")  # K_v: one value per speed
                ax.plot(first["rpm"], first["kv_iso"], "-.", lw=0.9,
                        color="0.3" if len(groups) == 1 else f"C{g % 10}",
                        label=f"{prefix}K_v, ISO 6336-1 method B")
        ax.set_xlabel(SPEED_AXES["rpm"])
        ax.set_ylabel(FACTOR_NAMES.get(metric, metric) + " (-)")
        ax.grid(alpha=0.3)
    legend(axes, outside_above=8, fontsize=7)
    title = title or sweep_title(df)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    return fig


# ---------------------------------------------------------------------------- heat maps
def _param_axis(df: pd.DataFrame, param: str) -> tuple[np.ndarray, str, bool]:
    """(values shown, axis label, is a ratio) of a varied parameter: a stiffness as a
    multiple of the mean mesh stiffness where the sweep's system is known (the quantity
    a bearing or shaft study is about), else in engineering units."""
    units = df.attrs.get("units", {})
    raw = np.asarray(sorted(df[param].unique()), dtype=float)
    unit = units.get(param, "-")
    if unit == "N/m":
        base = base_values(df)
        km = [v["mesh_stiffness"] for v in base.values()]
        if len(set(km)) == 1:
            return raw / km[0], f"{short_name(param)} / k_mesh (-)", True
    f, shown = display(unit)
    return raw * f, f"{short_name(param)} ({shown})", False


def plot_heatmap(df: pd.DataFrame, param: str, ax=None, *, metric: str = "df_pinion",
                 log: bool | None = None, title: str | None = None):
    """Heat map of ``metric`` over pinion speed x ``param`` (a 2-D sweep of one system);
    a stiffness is shown as k / k_mesh where the system is known. Returns the Figure."""
    if ax is None:
        _, ax = plt().subplots(figsize=(8, 4.5))
    table = df.pivot_table(index=param, columns="rpm", values=metric, observed=True)
    y, ylabel, _ = _param_axis(df, param)
    x = table.columns.to_numpy(float)
    if log is None:
        log = y.size > 2 and np.all(y > 0) and y.max() / y.min() > 20
    mesh = ax.pcolormesh(x, y, table.to_numpy(), shading="nearest", cmap="viridis")
    if log:
        ax.set_yscale("log")
    ax.set_xlabel(SPEED_AXES["rpm"])
    ax.set_ylabel(ylabel)
    name = FACTOR_NAMES.get(metric, metric.replace("_", " "))
    ax.figure.colorbar(mesh, ax=ax, label=f"{name} (-)")
    ax.set_title(title or name)
    return ax.figure


# --------------------------------------------------------------------- order amplitudes
SIGNALS = {"dte": ("DTE", "m"), "force": ("mesh force", "N")}


def order_columns_of(df: pd.DataFrame, signal: str) -> list[tuple[float, str]]:
    """(order, column) of the order-amplitude columns of ``signal`` in the table."""
    from ..errors import ValidationError

    if signal not in SIGNALS:
        raise ValidationError("signal", signal, f"must be one of {', '.join(SIGNALS)}")
    out = []
    for col in df.columns:
        if col.startswith(f"{signal}_order_"):
            out.append((float(col[len(signal) + 7:].replace("_", ".")), col))
    if not out:
        raise ValidationError("results", "no order columns", "the table has no dte_order_* "
                              "columns (a time-marching sweep with orders >= 1 writes them)")
    return sorted(out)


def _pick_orders(df, signal, orders):
    from ..errors import ValidationError

    have = dict(order_columns_of(df, signal))
    if orders is None:
        return [(o, c) for o, c in have.items() if o in (0.5, 1.0, 2.0, 3.0)]
    picked = []
    for o in orders:
        if float(o) not in have:
            raise ValidationError("orders", o, f"not in the table (orders {', '.join(f'{k:g}' for k in have)})")
        picked.append((float(o), have[float(o)]))
    return picked


def plot_orders(df: pd.DataFrame, axes=None, *, signal: str = "dte", orders=None,
                title: str | None = None, critical: pd.DataFrame | None = None):
    """Order amplitudes against pinion speed: one panel per mesh order (default 0.5, 1, 2,
    3), one curve per system / varied value; ``signal`` ``"dte"`` (µm) or ``"force"``
    (mesh force, N). Returns the Figure."""
    picked = _pick_orders(df, signal, orders)
    if axes is None and len(picked) == 4:  # a 2 x 2 grid reads better than a strip
        fig, grid = plt().subplots(2, 2, figsize=(11, 7.5))
        axes = list(grid.ravel())
    fig, axes = _panels(axes, len(picked), width=4.6, height=4.0, sharey=False)
    name, unit = SIGNALS[signal]
    f, shown = display(unit)
    groups = curves(df)
    for ax, (order, col) in zip(axes, picked):
        for i, (label, sub) in enumerate(groups):
            ok = sub[sub["status"].astype(str) == "ok"] if "status" in sub else sub
            st = style(i, len(groups))
            if "model" in sub and (sub["model"].astype(str) == "dyte").all():
                st["ls"] = ":"  # the gear-pair-only model, drawn over the 6-DOF curve
            ax.plot(ok["rpm"], ok[col] * f, lw=1.3, label=label or None, **st)
        ax.set_title(f"order {order:g}" + (" (subharmonic)" if order % 1 else ""), fontsize=10)
        ax.set_xlabel(SPEED_AXES["rpm"])
        ax.set_ylabel(f"{name} amplitude, order {order:g} ({shown})")
        ax.grid(alpha=0.3)
        if critical is not None:
            mark_critical_speeds(ax, critical[critical["order"] == order])
    legend(axes, outside_above=4)
    fig.suptitle(title or f"{name} by mesh order: {sweep_title(df) or 'sweep'}")
    fig.tight_layout()
    return fig


def plot_waterfall(df: pd.DataFrame, ax=None, *, signal: str = "dte", curve: int = 0,
                   title: str | None = None):
    """Waterfall of the order spectrum against speed: for each speed of one curve (the
    ``curve``-th system / varied value) its amplitudes at the recorded half orders
    0.5 ... N, drawn upwards from that speed (hidden lines removed). Returns the Figure."""
    from ..errors import ValidationError

    cols = order_columns_of(df, signal)
    groups = curves(df)
    if not 0 <= curve < len(groups):
        raise ValidationError("curve", curve, f"must be 0 .. {len(groups) - 1}")
    label, sub = groups[curve]
    sub = sub[sub["status"].astype(str) == "ok"] if "status" in sub else sub
    name, unit = SIGNALS[signal]
    f, shown = display(unit)
    if ax is None:
        _, ax = plt().subplots(figsize=(7.5, 6.5))
    orders = np.array([o for o, _ in cols])
    amp = sub[[c for _, c in cols]].to_numpy(float) * f
    rpm = sub["rpm"].to_numpy(float)
    step = float(np.median(np.diff(rpm))) if rpm.size > 1 else 1.0
    top = float(np.nanmax(amp)) if np.isfinite(amp).any() and np.nanmax(amp) > 0 else 1.0
    scale = 3.0 * step / top  # the largest peak spans three speed steps
    # hidden lines: the spectra are drawn from the highest speed down, each filled white
    # below its line and in front of the ones above it
    for k in np.argsort(rpm)[::-1]:
        n = rpm[k]
        y = n + np.nan_to_num(amp[k]) * scale
        z = 2 + (rpm.max() - n) / step
        ax.fill_between(orders, n, y, color="white", zorder=z)
        ax.plot(orders, y, color="C0", lw=1.0, zorder=z + 0.1)
        ax.vlines(orders, n, y, color="C0", lw=0.6, alpha=0.5, zorder=z + 0.05)
    ax.set_xticks(orders[orders % 1 == 0])
    ax.set_xticks(orders, minor=True)
    ax.set_xlabel("mesh order (-)")
    ax.set_ylabel(SPEED_AXES["rpm"])
    ax.grid(alpha=0.3)
    ax.text(0.99, 0.01, f"height above each speed: {name} amplitude, {top:.3g} {shown} = {3 * step:.0f} rpm",
            transform=ax.transAxes, ha="right", va="bottom", fontsize=7.5,
            bbox=dict(fc="white", ec="0.7", alpha=0.85))
    ax.set_title(title or f"{name} order spectrum against speed: {label or sweep_title(df) or 'sweep'}",
                 fontsize=10)
    return ax.figure


# ------------------------------------------------------------------ the natural figure
KINDS = ("auto", "factors", "heatmap", "branches", "orders", "waterfall", "bifurcation")


def plot_results(df: pd.DataFrame, path=None, *, title: str | None = None, x: str = "rpm",
                 kv: bool = True, kind: str = "auto", signal: str = "dte", orders=None,
                 critical: pd.DataFrame | None = None, iso_axis: bool = True):
    """The figure of a result table. ``kind="auto"``: heat maps (pinion, gear) for a 2-D
    sweep of one system over speed x one parameter with more than 6 values, both
    branches of a continuation sweep (:func:`plot_branches`), else dynamic factors
    (:func:`plot_dynamic_factors`); or ``"factors"``, ``"heatmap"``, ``"branches"``,
    ``"orders"`` (:func:`plot_orders`), ``"waterfall"`` (:func:`plot_waterfall`),
    ``"bifurcation"`` (:func:`dytem_fast.plots.bifurcation.plot_bifurcation`; the auto kind
    of a table with Poincaré samples). Saves
    to ``path`` when given, with the provenance footer and metadata; returns the Figure."""
    from ..errors import ValidationError
    from ._common import provenance, save_figure

    if kind not in KINDS:
        raise ValidationError("kind", kind, f"must be one of {', '.join(KINDS)}")
    varied = varied_columns(df)
    two_d = len(varied) == 1 and df["system"].nunique() == 1 and df[varied[0]].nunique() > 6
    if kind == "auto":
        kind = ("bifurcation" if "poincare_dte" in df.columns else "branches" if "converged" in df.columns
                else "heatmap" if two_d else "factors")
    if kind == "bifurcation":  # issue 12: Poincare samples against speed
        from .bifurcation import plot_bifurcation

        fig = plot_bifurcation(df, signal=signal, title=title)
    elif kind == "branches":
        if "converged" not in df.columns:
            raise ValidationError("kind", kind, "needs a continuation sweep (start = \"shooting\")")
        fig = plot_branches(df, title=title)
    elif kind == "heatmap":
        if len(varied) != 1 or df["system"].nunique() != 1:
            raise ValidationError("kind", kind, "needs a sweep of one system over speed x one parameter")
        fig, axes = plt().subplots(1, 2, figsize=(13, 4.5))
        for ax, metric in zip(axes, ("df_pinion", "df_gear")):
            plot_heatmap(df, varied[0], ax, metric=metric)
        fig.suptitle(title or sweep_title(df) or "")
        fig.tight_layout()
    elif kind == "orders":
        fig = plot_orders(df, signal=signal, orders=orders, title=title, critical=critical)
    elif kind == "waterfall":
        fig = plot_waterfall(df, signal=signal, title=title)
    else:
        fig = plot_dynamic_factors(df, title=title, x=x, kv=kv, critical=critical, iso_axis=iso_axis)
    if path is not None:
        save_figure(fig, path, provenance(df))
    return fig
