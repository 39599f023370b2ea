"""Model "dytem-qs" (issue 14): DYTEM with quasi-static bearings, checked against the full
12-state model (itself checked against scipy and the analytic frequency response in the
other tests) and against the static solution written from MODEL.md."""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast import ValidationError, simulate, sweep
from dytem_fast.mesh.table import MeshTable
from dytem_fast.presets import ozguven1991

DF = ("df_pinion", "df_gear", "df_force")


@pytest.mark.parametrize("name,rpm", [("A", 9000.0), ("B", 14000.0)])
def test_dynamic_factors_match_the_full_model_on_stiff_bearings(name, rpm):
    s = ozguven1991(name)
    full = simulate(s, rpm, settle_cycles=60, record_cycles=20, history=False).metrics
    qs = simulate(s, rpm, model="dytem-qs", settle_cycles=60, record_cycles=20,
                  history=False).metrics
    assert qs["status"] == "ok" and full["status"] == "ok"
    for key in DF:
        assert qs[key] == pytest.approx(full[key], rel=1e-3)
    assert qs["dte_pp"] == pytest.approx(full["dte_pp"], rel=1e-3)
    # the point of the model: the bearing modes no longer limit the step
    assert qs["rhs_evals"] < full["rhs_evals"] / 5


def test_static_solution():
    """Constant mesh stiffness and STE: W = W0 at all times, the bearing deflections
    W0/k1, -W0/k2 (MODEL.md section 5) reported in the history, the bearing forces W0,
    and the DTE R1 th1 - R2 th2 = x_s + W0/k1 + W0/k2."""
    s = ozguven1991("A")
    k, w0 = s.mesh.mean_stiffness, s.static_load
    st = s.with_mesh(MeshTable.sinusoid(k, w0, stiffness_amplitude=0.0, te_amplitude=0.0))
    r = simulate(st, 8000.0, model="dytem-qs", settle_cycles=5, record_cycles=2)
    m, h = r.metrics, r.history
    assert m["max_mesh_force"] == pytest.approx(w0, rel=1e-9)
    assert m["min_mesh_force"] == pytest.approx(w0, rel=1e-9)
    assert m["max_bearing_force_pinion"] == pytest.approx(w0, rel=1e-9)
    assert m["max_bearing_force_gear"] == pytest.approx(w0, rel=1e-9)
    k1, k2 = st.bearing_stiffness_pinion, st.bearing_stiffness_gear
    np.testing.assert_allclose(h["y_pinion"], w0 / k1, rtol=1e-9)
    np.testing.assert_allclose(h["y_gear"], -w0 / k2, rtol=1e-9)
    xs = float(st.mesh.evaluate(0.0)[1])
    np.testing.assert_allclose(h["dte"], xs + w0 / k1 + w0 / k2, rtol=1e-9)


def test_sweep_rows_equal_simulate():
    s = ozguven1991("A")
    df = sweep({"A": s}, [9000.0, 12000.0], model="dytem-qs", settle_cycles=20,
               record_cycles=5, threads=1)
    for rpm, row in zip((9000.0, 12000.0), df.itertuples()):
        m = simulate(s, rpm, model="dytem-qs", settle_cycles=20, record_cycles=5,
                     history=False).metrics
        assert row.model == "dytem-qs"
        assert row.df_pinion == m["df_pinion"] and row.rhs_evals == m["rhs_evals"]


def test_refused_where_the_bearings_are_not_stiff():
    with pytest.raises(ValidationError) as e:
        simulate(ozguven1991("C"), 8000.0, model="dytem-qs")
    assert e.value.key == "model" and "20 x the mesh frequency" in str(e.value)
    with pytest.raises(ValidationError):  # the fastest speed of the grid decides
        sweep({"C": ozguven1991("C")}, [100.0, 8000.0], model="dytem-qs")
    with pytest.raises(ValidationError) as e:
        simulate(ozguven1991("A"), 8000.0, model="dytem-qs", start="shooting")
    assert "shooting" in str(e.value)


def test_sweep_results_do_not_depend_on_the_thread_count():
    systems = {"A": ozguven1991("A"), "B": ozguven1991("B")}
    rpm = [8000.0, 9500.0, 11000.0, 12500.0]
    one = sweep(systems, rpm, model="dytem-qs", settle_cycles=10, record_cycles=3, threads=1)
    two = sweep(systems, rpm, model="dytem-qs", settle_cycles=10, record_cycles=3, threads=2,
                block_size=1)
    for key in DF + ("max_mesh_force", "rhs_evals", "dte_rms"):
        np.testing.assert_array_equal(one[key].to_numpy(), two[key].to_numpy())
