"""Bifurcation diagrams (issue 12): the Poincaré samples of every point against speed,
coloured by the point's response type (:mod:`dytem_fast.response`)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from ._common import SPEED_AXES, plt

#: colours of the response types (period-k beyond 4: one colour for all)
RESPONSE_COLOURS = {"period-1": "C0", "period-2": "C1", "period-3": "C2", "period-4": "C4",
                    "period-k": "C5", "quasi-periodic": "C3", "chaotic": "k",
                    "unsettled": "0.6", "failed": "r"}
SIGNALS = {"dte": ("poincare_dte", 1e6, "Poincaré DTE (µm)"),
           "force": ("poincare_force", 1e-3, "Poincaré mesh force (kN)")}


def _colour(label: str) -> tuple[str, str]:
    """(colour, legend group) of a response label."""
    if label in RESPONSE_COLOURS:
        return RESPONSE_COLOURS[label], label
    return RESPONSE_COLOURS["period-k"], "period-k (k > 4)"


def plot_bifurcation(df: pd.DataFrame, axes=None, *, signal: str = "dte",
                     title: str | None = None):
    """One panel per system and branch (``up`` / ``down`` of a run-up / run-down, or the
    one sweep): every Poincaré sample of every point at its speed, coloured by the
    point's ``response``; a failed point is a red cross on the speed axis. ``signal``:
    ``dte`` (µm) or ``force`` (mesh force, kN). Returns the Figure."""
    from ..errors import ValidationError

    if signal not in SIGNALS:
        raise ValidationError("signal", signal, f"must be one of {', '.join(SIGNALS)}")
    col, scale, ylabel = SIGNALS[signal]
    missing = [c for c in (col, "response", "rpm", "system") if c not in df.columns]
    if missing:
        raise ValidationError("kind", "bifurcation", f"needs Poincaré samples (poincare > 0 in "
                              f"[settings]); the table has no column {missing[0]}")
    branches = (list(df["branch"].astype(str).unique()) if "branch" in df.columns else [None])
    systems = list(df["system"].astype(str).unique())
    if axes is None:
        fig, axes = plt().subplots(len(systems), len(branches), squeeze=False, sharey="row",
                                   figsize=(6.2 * len(branches), 3.8 * len(systems)))
    axes = np.atleast_2d(np.asarray(axes, dtype=object))
    fig = axes[0, 0].figure
    for r, system in enumerate(systems):
        for c, branch in enumerate(branches):
            ax = axes[r, c]
            sub = df[df["system"].astype(str) == system]
            if branch is not None:
                sub = sub[sub["branch"].astype(str) == branch]
            _panel(ax, sub, col, scale)
            name = system if branch is None else f"{system}, run {branch}"
            ax.set_title(name, fontsize=10)
            ax.set_xlabel(SPEED_AXES["rpm"])
            if c == 0:
                ax.set_ylabel(ylabel)
            ax.grid(alpha=0.3)
    handles, labels = [], []
    for ax in axes.flat:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            if lab not in labels:
                handles.append(h)
                labels.append(lab)
    fig.suptitle(title or "Bifurcation diagram: Poincaré samples once per excitation period",
                 y=0.995)
    fig.legend(handles, labels, loc="upper center", bbox_to_anchor=(0.5, 0.955),
               ncol=min(len(labels), 8), fontsize=8, markerscale=4, frameon=False)
    top = 1.0 - 0.09 / len(systems)
    fig.tight_layout(rect=(0, 0.03, 1, top))
    return fig


def _panel(ax, sub: pd.DataFrame, col: str, scale: float) -> None:
    groups: dict[str, tuple[list, list, str]] = {}
    for rpm, label, values in zip(sub["rpm"].to_numpy(float), sub["response"].astype(str),
                                  sub[col]):
        v = np.asarray(values, dtype=float) * scale
        v = v[np.isfinite(v)]
        colour, group = _colour(label)
        if label == "failed" or v.size == 0:
            ax.plot(rpm, 0.0, "x", color="r", ms=5, label="failed")
            continue
        xs, ys, _ = groups.setdefault(group, ([], [], colour))
        xs.append(np.full(v.size, rpm))
        ys.append(v)
    order = list(RESPONSE_COLOURS) + [g for g in groups if g not in RESPONSE_COLOURS]
    for group in sorted(groups, key=order.index):
        xs, ys, colour = groups[group]
        ax.plot(np.concatenate(xs), np.concatenate(ys), ".", ms=1.5, ls="none",
                color=colour, label=group)
