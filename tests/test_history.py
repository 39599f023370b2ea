"""Response.history (issue 14): kept as the kernel's array and built into a DataFrame only
on first access; the table, the array and the metrics describe the same run."""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.presets import ozguven1991
from dytem_fast.simulation import HISTORY_UNITS


@pytest.fixture(scope="module")
def response():
    return simulate(ozguven1991("C"), 12000.0, settle_cycles=10, record_cycles=4,
                    points_per_cycle=25)


def test_table_is_built_lazily_and_once(response):
    r = simulate(ozguven1991("C"), 12000.0, settle_cycles=2, record_cycles=1)
    assert "history" not in r.__dict__  # simulate() did not build the table
    h = r.history
    assert r.history is h  # built once


def test_table_matches_array_and_metrics(response):
    r = response
    h = r.history
    assert list(h.columns) == list(HISTORY_UNITS)
    assert h.attrs["units"] == HISTORY_UNITS
    assert len(h) == 4 * 25 == r.history_array.shape[0]
    assert h["regime"].dtype == np.int8
    for j, name in enumerate(HISTORY_UNITS):
        np.testing.assert_array_equal(h[name].to_numpy(), r.history_array[:, j])
        np.testing.assert_array_equal(r.history_column(name), r.history_array[:, j])
    # the recording window's reductions are the extremes of the recorded mesh force
    assert h["mesh_force"].max() == r.metrics["max_mesh_force"]
    assert h["mesh_force"].min() == r.metrics["min_mesh_force"]
    # output times: whole spacing steps after the settle cycles
    fm = r.system.mesh_frequency(12000.0)
    np.testing.assert_allclose(h["time"].to_numpy(), (10 * 25 + np.arange(100)) / (25 * fm),
                               rtol=1e-12)


def test_table_owns_its_data(response):
    h = response.history
    assert not np.shares_memory(h["mesh_force"].to_numpy(), response.history_array)


def test_history_column_errors_and_no_history():
    r = simulate(ozguven1991("C"), 12000.0, settle_cycles=2, record_cycles=1, history=False)
    assert r.history is None and r.history_array is None
    with pytest.raises(ValueError, match="no history"):
        r.history_column("mesh_force")
    r = simulate(ozguven1991("C"), 12000.0, settle_cycles=2, record_cycles=1)
    with pytest.raises(KeyError, match="not a history column"):
        r.history_column("force")
    with pytest.raises(ValueError):  # a read-only view
        r.history_column("dte")[0] = 0.0
