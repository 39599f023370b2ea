"""What every figure shares: the backend, line styles, engineering units, legends,
titles from the sweep, and provenance (footer and file metadata)."""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..ownership import FIGURE_CREATOR, figure_metadata
from ..schema import GRID_COLUMNS, varied_columns  # noqa: F401 (plots re-exports them)

FACTOR_NAMES = {"df_pinion": "dynamic factor, pinion (stress based)",
                "df_gear": "dynamic factor, gear (stress based)",
                "df_force": "dynamic factor (force based)"}
#: speed axes of the dynamic-factor plots: column -> axis label
SPEED_AXES = {"rpm": "pinion speed n1 (rpm)",
              "resonance_ratio": "resonance ratio N = n1 / n_E1 (ISO 6336-1) (-)"}

#: SI unit -> (factor to the unit shown, unit shown): engineering units on the axes
DISPLAY_UNITS = {"m": (1e6, "µm"), "N/m": (1e-9, "N/(mm·µm)"), "N": (1.0, "N"),
                 "N*m": (1.0, "N·m"), "N*m/rad": (1.0, "N·m/rad"), "N*s/m": (1.0, "N·s/m"),
                 "N*m*s/rad": (1.0, "N·m·s/rad"), "kg*m^2": (1.0, "kg·m²"), "kg": (1.0, "kg"),
                 "Pa": (1e-6, "MPa"), "s": (1e3, "ms"), "-": (1.0, "-"), "": (1.0, "-")}

#: short names of the override keys in legends and axis labels
SHORT_NAMES = {"bearing_stiffness": "k_bearing", "bearing_stiffness_pinion": "k_bearing,1",
               "bearing_stiffness_gear": "k_bearing,2", "bearing_damping": "c_bearing",
               "bearing_damping_pinion": "c_bearing,1", "bearing_damping_gear": "c_bearing,2",
               "shaft_stiffness": "k_shaft", "shaft_stiffness_pinion": "k_shaft,1",
               "shaft_stiffness_gear": "k_shaft,2", "shaft_damping_ratio": "ζ_shaft",
               "mesh_damping_ratio": "ζ_mesh", "mesh_stiffness": "k_mesh", "backlash": "backlash",
               "drive_torque": "T_D", "load_torque": "T_L", "tip_relief": "tip relief"}

LINESTYLES = ("-", "--", "-.", ":")


def plt():
    """matplotlib.pyplot, on the Agg backend where no display is available (servers, CI)."""
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as pyplot

    return pyplot


def _has_display() -> bool:
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def style(i: int, n: int) -> dict:
    """Line style of curve ``i`` of ``n``: the 10 tab colours, then the same colours
    dashed, dash-dotted, dotted (40 distinct), then with markers: never a repeat."""
    colour = f"C{i % 10}"
    ls = LINESTYLES[(i // 10) % len(LINESTYLES)]
    marker = None if i < 40 else "ox^sv+*dp<>"[(i // 40 - 1) % 11]
    return dict(color=colour, ls=ls, marker=marker, markevery=0.1 if marker else None)


def display(unit: str) -> tuple[float, str]:
    """(factor, unit) to show an SI quantity of ``unit`` in engineering units."""
    return DISPLAY_UNITS.get(unit, (1.0, unit.replace("*", "·")))


def short_name(col: str) -> str:
    return SHORT_NAMES.get(col, col.replace("_", " "))


# ---------------------------------------------------------------- the sweep behind a table
def sweep_data(df: pd.DataFrame) -> dict:
    """The sweep file of a results table, parsed (``attrs["sweep"]``; {} if none)."""
    text = df.attrs.get("sweep")
    if not text:
        return {}
    import tomllib

    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        return {}


def sweep_title(df: pd.DataFrame) -> str | None:
    title = sweep_data(df).get("title")
    return str(title) if title else None


def base_values(df: pd.DataFrame) -> dict[str, dict[str, float]]:
    """system name -> {varied key: its value in the case's system before the variation},
    read from the sweep behind the table ({} where its systems cannot be loaded, e.g. a
    system file relative to a folder the table no longer knows). Also
    ``"mesh_stiffness"``: the case's mean mesh stiffness (N/m), for k/k_mesh axes."""
    data = sweep_data(df)
    varied = varied_columns(df)
    if not data or "case" not in data:
        return {}
    from ..config import load_system
    from ..errors import ValidationError

    folder = Path(df.attrs.get("sweep_path") or ".").parent
    out = {}
    for case in data.get("case", []):
        try:
            s = load_system(case["system"], folder, key="system")
            if case.get("set"):
                s = s.replace(**case["set"])
        except (ValidationError, KeyError, TypeError, OSError):
            continue
        vals = {"mesh_stiffness": float(s.mesh.mean_stiffness)}
        for key in varied:
            v = getattr(s, key, None)
            if isinstance(v, (int, float)) and v:
                vals[key] = float(v)
        out[str(case.get("name", case["system"]))] = vals
    return out


def _fmt_value(value, unit: str) -> str:
    f, shown = display(unit)
    if isinstance(value, (float, np.floating)):
        v = float(value) * f
        return f"{v:.4g} {shown}" if shown != "-" else f"{v:.4g}"
    return str(value)


def _factor(v: float) -> str:
    return f"×{v:.3g}"


def curve_label(keys: list[str], vals: tuple, units: dict, base: dict, only_one_system: bool) -> str:
    """Legend text of one curve: the system (unless there is only one), and each varied
    key as a factor of the system's own value where that is known (``k_shaft ×10``;
    keys varied together by one factor are named once: ``k_shaft,1, k_shaft,2 ×10``),
    else its value in engineering units."""
    named = dict(zip(keys, vals))
    parts = []
    system = str(named.get("system", ""))
    if system and not only_one_system:
        parts.append(system)
    if "model" in named:
        parts.append("DYTE (gear pair only)" if str(named["model"]) == "dyte" else "DYTEM (6 DOF)")
    sys_base = base.get(system, {})
    factors = {}
    for k in keys:
        if k in ("system", "model"):
            continue
        if k in sys_base and isinstance(named[k], (float, int, np.floating)):
            factors.setdefault(round(float(named[k]) / sys_base[k], 9), []).append(k)
        else:
            parts.append(f"{short_name(k)} = {_fmt_value(named[k], units.get(k, ''))}")
    for f, ks in factors.items():
        parts.append(f"{', '.join(short_name(k) for k in ks)} {_factor(f)}")
    return ", ".join(parts) or "all points"


def curves(df: pd.DataFrame) -> list[tuple[str, pd.DataFrame]]:
    """(legend label, rows sorted by speed) of every curve of a results table: one per
    system / model / varied-parameter value."""
    units = df.attrs.get("units", {})
    keys = ["system"] if "system" in df else []
    if keys and "model" in df and (df.groupby("system", observed=True)["model"].nunique() > 1).any():
        keys.append("model")  # one system under both models: name the model
    keys += varied_columns(df)
    if not keys:
        return [("", df.sort_values("rpm"))]
    base = base_values(df) if varied_columns(df) else {}
    one = "system" in df and df["system"].nunique() <= 1 and len(keys) > 1
    out = []
    for vals, sub in df.groupby(keys, sort=False, observed=True):
        vals = vals if isinstance(vals, tuple) else (vals,)
        out.append((curve_label(keys, vals, units, base, one), sub.sort_values("rpm")))
    return out


def legend(axes, *, outside_above: int = 6, fontsize: float = 8) -> None:
    """One legend for all panels (the first panel's handles): inside the first panel for
    a few curves, outside to the right of the last panel when it would cover the data."""
    handles, labels = axes[0].get_legend_handles_labels()
    if not handles:
        return
    if len(handles) <= outside_above:
        axes[0].legend(handles, labels, fontsize=fontsize)
    else:
        axes[-1].legend(handles, labels, fontsize=fontsize, loc="upper left",
                        bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0,
                        ncol=1 if len(handles) <= 24 else 2)


# ------------------------------------------------------------------------- provenance
def provenance(df: pd.DataFrame | None = None, **extra) -> dict:
    """What a figure file records about its origin: the package version, and for a
    results table the sweep file, the SHA-256 of its text and the sweep's content hash."""
    from .. import __version__

    prov = {"dytem_fast": __version__}
    if df is not None:
        text = df.attrs.get("sweep")
        if df.attrs.get("sweep_path"):
            prov["sweep"] = str(df.attrs["sweep_path"])
        if text:
            prov["sweep_sha256"] = hashlib.sha256(text.encode()).hexdigest()
        if df.attrs.get("content_hash"):
            prov["content_hash"] = str(df.attrs["content_hash"])
        if df.attrs.get("results_path"):
            prov["results"] = str(df.attrs["results_path"])
    prov.update({k: str(v) for k, v in extra.items() if v is not None})
    return prov


def footer_text(prov: dict) -> str:
    parts = [f"dytem_fast {prov.get('dytem_fast', '?')}"]
    if "sweep" in prov:
        parts.append(f"sweep {Path(prov['sweep']).name}")
    if "sweep_sha256" in prov:
        parts.append(f"sha256 {prov['sweep_sha256'][:12]}")
    for key in ("results", "system", "rpm"):
        if key in prov:
            parts.append(f"{key} {Path(prov[key]).name if key == 'results' else prov[key]}")
    return " · ".join(parts)


def add_footer(fig, prov: dict) -> None:
    """The provenance as a small grey line at the bottom left of the figure."""
    for t in fig.texts:
        if t.get_gid() == "dytem-provenance":
            t.remove()
    fig.text(0.005, 0.004, footer_text(prov), fontsize=6, color="0.45", ha="left", va="bottom",
             gid="dytem-provenance")


def save_figure(fig, path, prov: dict | None = None, *, dpi: int = 130):
    """Save ``fig`` to ``path`` (.png, .pdf, .svg) with the provenance as a footer and in
    the file's metadata (PNG text chunks ``Software``, ``Source``, ``Description`` (JSON);
    PDF ``Creator``/``Subject``; SVG ``Creator``/``Description``). Returns the path."""
    prov = prov or provenance()
    add_footer(fig, prov)
    path = Path(path)
    title = fig.get_suptitle()
    # the creator mark (dytem_fast.ownership) lets a later run replace this file, and only it
    software = f"{FIGURE_CREATOR} {prov.get('dytem_fast', '')}"
    desc = json.dumps(prov, sort_keys=True)
    ext = path.suffix.lower()
    if ext == ".png":
        meta = {"Software": software, "Description": desc, "Title": title,
                "Source": prov.get("sweep", prov.get("system", ""))}
    elif ext == ".pdf":
        meta = {"Creator": software, "Subject": desc, "Title": title}
    elif ext == ".svg":
        meta = {"Creator": software, "Description": desc, "Title": title}
    else:
        meta = figure_metadata(path)
    fig.savefig(path, dpi=dpi, metadata=meta, bbox_inches="tight")
    return path


def mark_points(ax, sub: pd.DataFrame, x: str, metric: str, colour) -> tuple[int, int]:
    """Unsettled points as open circles on the curve, failed points as red crosses on
    the speed axis; returns (unsettled, failed) counts."""
    status = sub["status"].astype(str) if "status" in sub else pd.Series("ok", index=sub.index)
    failed = sub[status != "ok"]
    ok = sub[status == "ok"]
    unsettled = ok[~ok["settled"].astype(bool)] if "settled" in ok else ok.iloc[:0]
    if len(unsettled):
        ax.plot(unsettled[x], unsettled[metric], "o", mfc="none", mec=colour, ms=6, mew=1.1,
                ls="none", gid="unsettled")
    if len(failed):
        ax.plot(failed[x], np.zeros(len(failed)), "x", color="red", ms=7, mew=1.5, ls="none",
                transform=ax.get_xaxis_transform(), clip_on=False, gid="failed")
    return len(unsettled), len(failed)
