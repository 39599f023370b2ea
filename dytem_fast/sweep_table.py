"""The result table of a sweep: one row per grid point, the row labels, every metric of
the kernel's reductions, the ISO 6336-1 view, the response type, the status, and the
unit of every column (``attrs["units"]``)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from .kernel import layout as L
from .kernel.pack import dyte_nan, metrics_from_reductions, order_amplitudes
from .options import Settings
from .schema import METRIC_UNITS, STATUS_MESSAGES, STATUS_NAMES
from .system import OVERRIDES


#: Units of the grid columns of a sweep result (metric units in METRIC_UNITS).
GRID_UNITS = {"system": "-", "model": "-", "method": "-", "rpm": "rev/min",
              "mesh_frequency": "Hz", "message": "-"}


#: The ISO 6336-1 view of every point (issue 10; NaN where the mesh is not computed from
#: gear geometry): resonance speed n_E1 of the pair, resonance ratio N = n1/n_E1, and
#: K_v by method B (dytem_fast.iso6336).
ISO_UNITS = {"n_E1": "rev/min", "resonance_ratio": "-", "kv_iso": "-"}


def results_frame(grid, red: np.ndarray, status: np.ndarray) -> pd.DataFrame:
    """The result table: grid labels, metrics, status and message (points not run are
    dropped)."""
    ran = status >= 0
    labels = grid.labels[ran].reset_index(drop=True)
    st = status[ran]
    m = metrics_from_reductions(red[ran], st, grid.w0[ran], grid.static[ran])
    m.update(order_amplitudes(red[ran], grid.settings, grid.periods[ran], st))
    m.update(iso_columns(grid.viso, grid.variant[ran], labels["rpm"].to_numpy()))
    m.update(response_columns(red[ran], grid.settings, st, grid.fmesh[ran]))
    return assemble(labels, m, st, max_period=grid.settings.max_period)


#: Units of the response columns (issue 12; only with ``poincare`` > 0)
RESPONSE_UNITS = {"response": "-", "response_frequency": "-", "poincare_dte": "m",
                  "poincare_force": "N"}


#: the response columns that hold lists (Poincare samples, float64 each)
LIST_COLUMNS = ("poincare_dte", "poincare_force")


def response_columns(red: np.ndarray, settings: Settings, status: np.ndarray,
                     fmesh: np.ndarray) -> dict[str, np.ndarray]:
    """The response type columns (dytem_fast.response) of reduction rows, with
    ``poincare`` > 0 only: ``response``, ``response_frequency`` (rotation number of a
    quasi-periodic point, cycles per excitation period), and the Poincare samples
    ``poincare_dte`` (m) and ``poincare_force`` (N) as lists (time order, the last
    ``poincare`` of the recording window)."""
    if settings.poincare == 0:
        return {}
    from .response import classify_rows, poincare_samples

    red = np.atleast_2d(red)
    samples = poincare_samples(red, settings)
    ok = np.asarray(status) == L.OK
    labels, rho = classify_rows(samples, red[:, L.R_MAX_X] - red[:, L.R_MIN_X], fmesh, ok,
                                settings.max_period)
    dte = np.empty(red.shape[0], dtype=object)
    force = np.empty(red.shape[0], dtype=object)
    for i in range(red.shape[0]):
        dte[i] = samples[i, :, 0].copy()
        force[i] = samples[i, :, 2].copy()
    return {"response": labels, "response_frequency": rho, "poincare_dte": dte,
            "poincare_force": force}


def iso_columns(viso: tuple, variant: np.ndarray, rpm: np.ndarray) -> dict[str, np.ndarray]:
    """The ISO_UNITS columns of points (variant index, pinion speed): n_E1, N = n1/n_E1 and
    K_v method B of each point's variant (NaN where it has no ISO view)."""
    out = {k: np.full(rpm.shape, np.nan) for k in ISO_UNITS}
    for v in np.unique(variant) if len(viso) else ():
        view = viso[v]
        if view is None:
            continue
        rows = variant == v
        out["n_E1"][rows] = view.n_E1
        out["resonance_ratio"][rows] = rpm[rows] / view.n_E1
        out["kv_iso"][rows] = view.kv(rpm[rows])
    return out


def assemble(labels: pd.DataFrame, metrics: dict, status: np.ndarray,
             max_period: int = 8) -> pd.DataFrame:
    """The result table from its parts, without copying the metric columns (a
    column-wise concat; pandas copy-on-write keeps each array as its own block).
    ``max_period``: the categories of a ``response`` column (dytem_fast.response)."""
    dyte_nan(metrics, labels["model"].to_numpy())
    codes = np.asarray(status, dtype=np.int64)  # the status codes are 0, 1, 2, 3
    tail = dict(metrics)
    if "response" in tail:  # one fixed set of categories: every part has the same schema
        from .response import response_values

        tail["response"] = pd.Categorical(tail["response"], categories=list(response_values(max_period)))
    tail["status"] = pd.Categorical.from_codes(codes, categories=list(STATUS_NAMES.values()))
    messages = np.array([STATUS_MESSAGES[c] for c in STATUS_NAMES], dtype=object)
    tail["message"] = pd.array(messages[codes], dtype="string")
    head = {c: labels[c].astype("category") if c in ("system", "model", "method") else labels[c]
            for c in labels.columns}
    df = pd.concat([pd.DataFrame(head, copy=False), pd.DataFrame(tail, copy=False)], axis=1)
    df.attrs["units"] = column_units(df)
    return df


def column_units(df: pd.DataFrame) -> dict[str, str]:
    units = {}
    for col in df.columns:
        if col in GRID_UNITS:
            units[col] = GRID_UNITS[col]
        elif col in METRIC_UNITS:
            units[col] = METRIC_UNITS[col]
        elif col in ISO_UNITS:
            units[col] = ISO_UNITS[col]
        elif col in RESPONSE_UNITS:
            units[col] = RESPONSE_UNITS[col]
        elif col.startswith(("dte_order_", "force_order_")):  # order amplitudes (issue 11)
            units[col] = "m" if col.startswith("dte") else 'N'
        elif col in OVERRIDES:
            units[col] = OVERRIDES[col][0] or "-"
        else:
            units[col] = "-"
    return units
