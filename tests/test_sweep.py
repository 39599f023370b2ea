"""Sweeps: agreement with simulate(), thread independence, failure isolation, and the
paper's qualitative findings (MODEL.md section 9) on a coarse speed grid."""

import numpy as np
import pytest

from dytem_fast import simulate, sweep
from dytem_fast.errors import ValidationError
from dytem_fast.presets import ozguven1991

SHORT = dict(settle_cycles=30, record_cycles=5)


def numeric(df):
    return df.select_dtypes("number").to_numpy()


def test_sweep_rows_equal_simulate():
    sys_c = ozguven1991("C")
    rpm = [7000.0, 11000.0]
    df = sweep({"C": sys_c}, rpm, vary={"backlash": [0.0, 1e-4]}, **SHORT)
    assert len(df) == 4
    for _, row in df.iterrows():
        resp = simulate(sys_c.replace(backlash=row["backlash"]), row["rpm"], history=False, **SHORT)
        for key, val in resp.metrics.items():
            if key in ("status", "message"):
                continue
            assert row[key] == val or (np.isnan(val) and np.isnan(row[key])), key
    assert list(df["rpm"]) == [7000.0, 11000.0, 7000.0, 11000.0]
    assert set(df["status"].astype(str)) == {"ok"}
    assert np.allclose(df["mesh_frequency"], df["rpm"] * 25 / 60)


def test_results_do_not_depend_on_threads_or_blocks():
    systems = {"A": ozguven1991("A"), "D": ozguven1991("D")}
    rpm = np.linspace(5000, 15000, 5)
    ref = sweep(systems, rpm, threads=1, block_size=10, **SHORT)
    for threads, block in ((2, 1), (2, 3), (3, 2)):
        other = sweep(systems, rpm, threads=threads, block_size=block, **SHORT)
        assert np.array_equal(numeric(ref), numeric(other), equal_nan=True)
        assert ref["system"].astype(str).tolist() == other["system"].astype(str).tolist()


def test_failing_point_is_isolated():
    # A fixed step of 2.4 us is unstable for the bearing mode of 3.5e12 N/m (omega about
    # 1.9e6 rad/s, h*omega > 3.3) but stable for 2.6e9 N/m: one row fails, the other not.
    base = ozguven1991("C")
    df = sweep(base, [10000.0], vary={"bearing_stiffness": [3.50254e12, 2.58662e9]},
               solver="fixed", substeps=2, settle_cycles=20, record_cycles=2)
    bad, good = df.iloc[0], df.iloc[1]
    assert bad["status"] == "non_finite" and "non-finite" in bad["message"]
    assert np.isnan(bad["df_pinion"])
    assert good["status"] == "ok" and good["message"] == ""
    alone = sweep(base.replace(bearing_stiffness=2.58662e9), [10000.0], solver="fixed",
                  substeps=2, settle_cycles=20, record_cycles=2)
    cols = alone.select_dtypes("number").columns
    assert np.array_equal(df.iloc[[1]][cols].to_numpy(), alone[cols].to_numpy(), equal_nan=True)


def test_vary_together_and_units():
    sys_a = ozguven1991("A")
    df = sweep(sys_a, [9000.0], vary={"shaft_stiffness_pinion+shaft_stiffness_gear":
                                      [("1.7e4 lbf*in/rad", "3e4 lbf*in/rad"), (1e5, 2e5)]}, **SHORT)
    assert len(df) == 2
    assert df["shaft_stiffness_pinion"].iloc[0] == pytest.approx(1920.742, rel=1e-5)
    assert df["shaft_stiffness_gear"].iloc[1] == 2e5
    assert df.attrs["units"]["shaft_stiffness_pinion"] == "N*m/rad"
    assert df.attrs["units"]["max_mesh_force"] == "N"


def test_bad_sweep_input_names_the_key():
    with pytest.raises(ValidationError, match="vary.bearing_stifness"):
        sweep(ozguven1991("A"), [5000.0], vary={"bearing_stifness": [1e9]})
    with pytest.raises(ValidationError, match="bearing_stiffness_pinion"):
        sweep(ozguven1991("A"), [5000.0], vary={"bearing_stiffness": [-1.0]})
    with pytest.raises(ValidationError, match="rpm"):
        sweep(ozguven1991("A"), [5000.0, float("nan")])
    with pytest.raises(ValidationError, match="model"):
        sweep(ozguven1991("A"), [5000.0], model="dytm")


@pytest.fixture(scope="module")
def paper_curves():
    """Systems A, C, D, E on a 250 rpm grid: coarse, but enough to place the peaks (with
    the geometry-based mesh, A peaks at 10 000 rpm and C at 9750: a 500 rpm grid puts
    both on 10 000)."""
    systems = {k: ozguven1991(k) for k in "ACDE"}
    rpm = np.arange(4000.0, 16001.0, 250.0)
    return sweep(systems, rpm, settle_cycles=60, record_cycles=10)


def _peak(df, name):
    d = df[df["system"] == name]
    i = d["df_pinion"].idxmax()
    return d.loc[i, "rpm"], d.loc[i, "df_pinion"]


def test_paper_findings_bearing_compliance(paper_curves):
    df = paper_curves
    assert (df["status"].astype(str) == "ok").all()
    rpm_a, peak_a = _peak(df, "A")
    rpm_c, peak_c = _peak(df, "C")
    rpm_d, peak_d = _peak(df, "D")
    rpm_e, peak_e = _peak(df, "E")
    # Softer bearings (C) lower the mesh-governed frequency: the peak moves down in speed.
    assert rpm_c < rpm_a
    # Much softer bearings (D) move the major peak above A's, and lower it.
    assert rpm_d > rpm_a
    assert peak_d < peak_a
    # Ten times the bearing damping (E vs C) lowers the peak.
    assert peak_e < peak_c
    # The mesh-governed peaks sit near the mesh resonance speeds of the modes (rpm where
    # z1 n / 60 = omega / 2 pi): A's third mode 31 524 rad/s -> 12 041 rpm (the
    # non-linear jump bends it to lower speed), within 20 %.
    assert 0.8 * 12041 < rpm_a < 1.05 * 12041


def test_stiff_bearings_carry_the_mesh_force(paper_curves):
    # Stiff bearings (A): bearing force ~ mesh force. Compliant bearings (C): they differ
    # considerably. The rectangular mesh wave makes W jump at the contact-zone changes,
    # and the stiff bearing rings at ~1.9e6 rad/s after each jump, so "~" is a median
    # statement: typical |max bearing / max mesh force - 1| below 5 % for A; for C the
    # difference exceeds 20 % somewhere in the speed range.
    df = paper_curves
    a = df[df["system"] == "A"]
    c = df[df["system"] == "C"]
    ratio_a = a["max_bearing_force_pinion"] / a["max_mesh_force"]
    ratio_c = c["max_bearing_force_pinion"] / c["max_mesh_force"]
    assert np.median(np.abs(ratio_a - 1)) < 0.05
    assert np.max(np.abs(ratio_c - 1)) > 0.20
    assert np.median(np.abs(ratio_c - 1)) > np.median(np.abs(ratio_a - 1))


def test_chunked_sweep_equals_one_chunk(monkeypatch):
    """sweep() runs large grids in chunks (SWEEP_CHUNK points; reductions held for one
    chunk at a time): the table must be the same, types and categories included."""
    import dytem_fast.sweeper as sw

    systems = {"C": ozguven1991("C"), "E": ozguven1991("E")}
    kw = dict(vary={"backlash": [0.0, 1e-4]}, settle_cycles=2, record_cycles=1)
    rpm = np.linspace(4000.0, 16000.0, 7)
    whole = sweep(systems, rpm, **kw)
    monkeypatch.setattr(sw, "SWEEP_CHUNK", 5)
    seen = []
    chunked = sweep(systems, rpm, progress=lambda d, t: seen.append((d, t)), **kw)
    assert chunked.equals(whole) and chunked.dtypes.equals(whole.dtypes)
    assert list(chunked["system"].cat.categories) == ["C", "E"]
    assert seen[-1] == (len(whole), len(whole))
