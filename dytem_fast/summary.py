"""Peaks of dynamic-factor curves: the numbers a report quotes, read off a results table.

:func:`peaks` groups a sweep result into curves (one per system, model, varied-parameter
value and, for continuation sweeps, branch), and gives for each the speed and value of the
maximum of each dynamic factor, plus the speed of the largest jump between neighbouring
speeds and the points that failed or did not settle. ``dytem peaks RESULTS`` prints it;
the README's numbers come from it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .schema import varied_columns

FACTORS = ("df_pinion", "df_gear", "df_force")


def curve_keys(df: pd.DataFrame) -> list[str]:
    """The columns that identify one curve against speed."""
    keys = [c for c in ("system", "model", "method") if c in df and df[c].nunique() > 1]
    if "system" in df and "system" not in keys:
        keys.insert(0, "system")
    keys += varied_columns(df)
    if "branch" in df:
        keys.append("branch")
    return keys


def peaks(df: pd.DataFrame, *, rpm_min: float | None = None, rpm_max: float | None = None,
          factors=FACTORS) -> pd.DataFrame:
    """One row per curve: ``<factor>_max`` and ``<factor>_rpm`` for each dynamic factor
    (failed points left out), ``jump_rpm`` and ``jump`` (the speed after the largest change
    of ``df_pinion`` between neighbouring speeds, and that change), ``points``, ``failed``
    and ``unsettled`` (the speeds of points whose ``settled`` is false). ``rpm_min``,
    ``rpm_max`` limit the speed range (e.g. to find a second, lower peak). Where the table
    has the ISO 6336-1 view (issue 10), also ``kv_iso_max`` and ``kv_iso_rpm`` (the first
    speed of ISO's K_v maximum: the start of its main resonance range) and ``n_E1``."""
    d = df
    iso = "kv_iso" in df and bool(np.isfinite(df["kv_iso"].to_numpy(float)).any())
    if rpm_min is not None:
        d = d[d["rpm"] >= rpm_min]
    if rpm_max is not None:
        d = d[d["rpm"] <= rpm_max]
    keys = curve_keys(d)
    rows = []
    groups = d.groupby(keys, sort=False, observed=True) if keys else [((), d)]
    for vals, sub in groups:
        vals = vals if isinstance(vals, tuple) else (vals,)
        sub = sub.sort_values("rpm")
        ok = sub[sub["status"].astype(str) == "ok"] if "status" in sub else sub
        row = dict(zip(keys, vals))
        for f in factors:
            if f in ok and len(ok):
                i = int(np.argmax(ok[f].to_numpy()))
                row[f"{f}_max"] = float(ok[f].iloc[i])
                row[f"{f}_rpm"] = float(ok["rpm"].iloc[i])
        if iso and np.isfinite(ok["kv_iso"].to_numpy(float)).any():
            i = int(np.nanargmax(ok["kv_iso"].to_numpy(float)))
            row["kv_iso_max"] = float(ok["kv_iso"].iloc[i])
            row["kv_iso_rpm"] = float(ok["rpm"].iloc[i])
            row["n_E1"] = float(ok["n_E1"].iloc[i])
        if "df_pinion" in ok and len(ok) > 1:
            step = np.diff(ok["df_pinion"].to_numpy())
            i = int(np.argmax(np.abs(step)))
            row["jump_rpm"] = float(ok["rpm"].iloc[i + 1])
            row["jump"] = float(step[i])
        row["points"] = len(sub)
        row["failed"] = len(sub) - len(ok)
        if "settled" in ok:
            row["unsettled"] = ", ".join(f"{r:g}" for r in ok.loc[~ok["settled"].astype(bool), "rpm"])
        rows.append(row)
    return pd.DataFrame(rows)
