"""Continuation sweeps (dytem_fast.continuation): both branches of System A's jump, the
unstable middle orbit, jump speeds, and independence of the thread count.

Anchors are physical, not golden numbers: the mesh-governed natural frequency of System
A (``modes``) locates the resonance; contact loss softens the mesh, so the resonance
curve leans to lower speeds and the up-sweep jumps up below the linear resonance speed.
Stability is checked independently of the Floquet multipliers by time marching from the
orbits.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dytem_fast.continuation import continuation_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.modes import natural_frequencies, resonance_speeds
from dytem_fast.periodmap import PeriodMap, reduction

from kernel_point import Point

#: 250 rpm steps: coarse for CI time, fine enough for continuation to stay on a branch.
RPM = np.arange(5500.0, 11001.0, 250.0)


@pytest.fixture(scope="module")
def system_a(presets):
    return presets["A"]


@pytest.fixture(scope="module")
def both(system_a):
    return continuation_sweep(system_a, RPM, direction="both", threads=2)


def _branch(df, name):
    sub = df[df["branch"] == name]
    return sub.set_index("rpm")


def test_rows_and_columns(both):
    up, down = _branch(both, "up"), _branch(both, "down")
    assert list(up.index) == list(RPM) and list(down.index) == list(RPM)
    for col in ("branch", "converged", "newton_iterations", "shooting_residual", "floquet_max",
                "stable", "orbit_cycles", "coexisting", "jump"):
        assert col in both.columns and col in both.attrs["units"]
    assert both.attrs["orbit_states"].shape == (len(both), 12)
    conv = both[both["converged"]]
    assert (conv["shooting_residual"] <= 1e-6).all()
    assert (both["status"].astype(str) == "ok").all()


def test_up_and_down_differ_around_the_resonance_and_agree_away(system_a, both):
    """The two sweeps coexist on one interval of speeds, below the linear mesh resonance
    (softening), where the down branch is far above the up branch; elsewhere the two
    give the same orbit (Newton tolerance 1e-6 in the energy norm: 1e-4 relative on the
    dynamic factors is generous)."""
    n_res = resonance_speeds(system_a, natural_frequencies(system_a))[0][3]  # mesh mode
    up, down = _branch(both, "up"), _branch(both, "down")
    co = up["coexisting"].to_numpy()
    assert co.sum() >= 5
    speeds = RPM[co]
    # one contiguous interval
    assert np.array_equal(speeds, RPM[(RPM >= speeds.min()) & (RPM <= speeds.max())])
    assert speeds.max() < n_res
    assert (down.loc[speeds, "df_pinion"] > 1.3 * up.loc[speeds, "df_pinion"]).all()
    away = RPM[~co]
    assert away.min() < speeds.min() and away.max() > speeds.max()  # both sides seen
    np.testing.assert_allclose(up.loc[away, "df_pinion"], down.loc[away, "df_pinion"], rtol=1e-4)
    np.testing.assert_allclose(up.loc[away, "df_gear"], down.loc[away, "df_gear"], rtol=1e-4)


def test_jump_speeds(both):
    """The up branch ends where it jumps up to the resonant branch (the last speed of the
    coexisting interval); the down branch ends at the low-speed end of the interval."""
    up, down = _branch(both, "up"), _branch(both, "down")
    speeds = RPM[up["coexisting"].to_numpy()]
    jumps = both.attrs["jump_speeds"]
    ups = [j for j in jumps if j["branch"] == "up"]
    downs = [j for j in jumps if j["branch"] == "down"]
    assert len(ups) == 1 and len(downs) == 1
    ju, jd = ups[0], downs[0]
    assert ju["rpm"] == speeds.max() and ju["to_rpm"] == ju["rpm"] + 250.0
    assert ju["df_pinion_to"] > 1.3 * ju["df_pinion_from"] and ju["to_converged"]
    assert jd["rpm"] == speeds.min() and jd["to_rpm"] == jd["rpm"] - 250.0
    assert jd["df_pinion_to"] < jd["df_pinion_from"]
    # the rows say the same
    assert list(up.index[up["jump"]]) == [ju["rpm"]]
    assert list(down.index[down["jump"]]) == [jd["rpm"]]
    assert ju["df_pinion_from"] == pytest.approx(up.loc[ju["rpm"], "df_pinion"])


def test_branches_are_stable_and_the_middle_one_is_not(both):
    up, down, mid = _branch(both, "up"), _branch(both, "down"), _branch(both, "middle")
    for br in (up, down):
        conv = br[br["converged"]]
        assert conv["stable"].all() and (conv["floquet_max"] < 1).all()
    speeds = RPM[up["coexisting"].to_numpy()]
    assert len(mid) >= len(speeds) // 2  # found at most coexisting speeds
    assert set(mid.index) <= set(speeds)
    assert (~mid["stable"]).all() and (mid["floquet_max"] > 1.01).all()
    # between the two stable orbits
    lo, hi = up.loc[mid.index, "df_pinion"], down.loc[mid.index, "df_pinion"]
    assert ((mid["df_pinion"] > lo) & (mid["df_pinion"] < hi)).all()


def _march(system, rpm, z0, cycles):
    """Max mesh force over the last cycle of a time march of ``cycles`` from z0 (N)."""
    st = Settings(start="shooting")
    pm = PeriodMap(params_vector(system, rpm, st), table_arrays(system.mesh), st, None, 1)
    status, out = pm.run(z0, cycles - 1, 1)
    assert status == L.OK
    return out[L.R_MAX_W]


def test_stability_flags_agree_with_time_marching(system_a, both):
    """Independent of the multipliers: a time march from each stable orbit stays on it;
    from the middle orbit, perturbed by 1e-4 of the static energy, it leaves (to one of
    the stable orbits)."""
    mid = both[both["branch"] == "middle"]
    i = mid.index[len(mid) // 2]
    rpm = float(both.loc[i, "rpm"])
    rows = {b: both.index[(both["rpm"] == rpm) & (both["branch"] == b)][0]
            for b in ("up", "down", "middle")}
    z = {b: both.attrs["orbit_states"][r] for b, r in rows.items()}
    w_orbit = {b: both.loc[r, "max_mesh_force"] for b, r in rows.items()}
    w0 = system_a.static_load
    for b in ("up", "down"):
        assert _march(system_a, rpm, z[b], 60) == pytest.approx(w_orbit[b], abs=1e-3 * w0)
    # the perturbation: 1e-2 energy units (1e-4 of the static mesh energy), spread over
    # every reduced coordinate
    st = Settings(start="shooting")
    red = reduction(params_vector(system_a, rpm, st), initial_state(system_a, st))
    u = red.coords(z["middle"]) + 1e-2 / np.sqrt(red.n)
    w_end = _march(system_a, rpm, red.state(u), 60)
    assert abs(w_end - w_orbit["middle"]) > 0.1 * w0
    assert min(abs(w_end - w_orbit["up"]), abs(w_end - w_orbit["down"])) < 0.02 * w0


def test_results_do_not_depend_on_the_thread_count(presets):
    """DYTE (cheap: 2 reduced coordinates) across its jump, both directions and the
    middle orbit: bit-for-bit identical tables on 1 and 3 threads."""
    rpm = np.arange(9400.0, 10201.0, 200.0)
    a = continuation_sweep(presets["A"], rpm, direction="both", model="dyte", threads=1,
                           segments=2)
    b = continuation_sweep(presets["A"], rpm, direction="both", model="dyte", threads=3,
                           segments=2)
    assert a["coexisting"].any() and a.attrs["segments"] == b.attrs["segments"]
    pd.testing.assert_frame_equal(a, b, check_exact=True)
    np.testing.assert_array_equal(a.attrs["orbit_states"], b.attrs["orbit_states"])
    assert a.attrs["jump_speeds"] == b.attrs["jump_speeds"]


@pytest.mark.parametrize("segments", [3, 7, 23])
def test_speed_segments_join_into_the_sequential_branches(system_a, both, segments):
    """Speed segments per branch, each from its own fresh start, joined: the same
    branches, jumps, coexistence and stability as the sequential sweep, and rows equal
    to the shooting tolerance (1e-6 in energy units, ~1e-6 relative in the dynamic
    factors; measured 2e-8). 3: a fresh start inside the hysteresis band lands on the
    other branch, so joining must recompute a segment (more solves than boundaries). 7:
    a segment starts just before the up-jump (its second speed is the fold), which a
    join that only compared orbits lost. 23: one speed a segment, all recomputed."""
    seg = continuation_sweep(system_a, RPM, direction="both", threads=2, segments=segments)
    boundaries = 2 * (segments - 1)
    assert seg.attrs["segments"]["per_branch"] == segments
    assert seg.attrs["segments"]["joining_solves"] >= boundaries
    if segments == 3:
        assert seg.attrs["segments"]["joining_solves"] > boundaries
    for col in ("branch", "rpm", "jump", "coexisting", "converged"):
        assert seg[col].tolist() == both[col].tolist(), col
    assert seg["stable"].fillna(False).tolist() == both["stable"].fillna(False).tolist()
    assert seg["stable"].isna().tolist() == both["stable"].isna().tolist()
    for col in ("df_pinion", "df_gear", "max_mesh_force", "dte_pp", "max_bearing_force_pinion"):
        np.testing.assert_allclose(seg[col], both[col], rtol=1e-5, err_msg=col)
    key = [(j["branch"], j["rpm"], j["to_rpm"]) for j in both.attrs["jump_speeds"]]
    assert [(j["branch"], j["rpm"], j["to_rpm"]) for j in seg.attrs["jump_speeds"]] == key
    assert both.attrs["segments"] == {"per_branch": 1, "joining_solves": 0}


def test_single_directions_and_none(presets):
    """"up" and "none" give one row per speed; without continuation every speed starts
    from the static state, which at the coexisting speed 9000 rpm reaches the low orbit,
    the same one the up sweep follows."""
    rpm = [8800.0, 9000.0]
    up = continuation_sweep(presets["A"], rpm, direction="up", model="dyte", threads=1)
    none = continuation_sweep(presets["A"], rpm, direction="none", model="dyte", threads=1)
    assert list(up["branch"].astype(str)) == ["up", "up"]
    assert list(none["branch"].astype(str)) == ["none", "none"]
    assert not up["coexisting"].any() and not up["jump"].any()
    np.testing.assert_allclose(up["df_pinion"], none["df_pinion"], rtol=1e-4)


@pytest.mark.parametrize("kwargs, key", [
    ({"direction": "sideways"}, "direction"),
    ({"start": "steady"}, "start"),
    ({"middle": "yes"}, "middle"),
    ({"shooting": {"tol": -1}}, "shooting.tol"),
    ({"threads": 0}, "threads"),
    ({"segments": 0}, "segments"),
    ({"segments": 1.5}, "segments"),
    ({"settle_cycle": 10}, "settle_cycle"),
    ({"record_cycles": 0}, "record_cycles"),
])
def test_bad_arguments_are_refused(presets, kwargs, key):
    with pytest.raises(ValidationError) as err:
        continuation_sweep(presets["A"], [9000.0], **kwargs)
    assert err.value.key == key


# ------------------------------------------------------------- sweep files and the CLI
SHOOTING_SWEEP = """
title = "jump, small"
output = "{out}"
rpm = {{ start = 9400, stop = 10200, step = 200 }}
[settings]
start = "shooting"
direction = "both"
model = "dyte"
[settings.shooting]
tol = 1e-7
[[case]]
name = "A"
system = "ozguven1991-A"
"""


@pytest.fixture
def shooting_sweep(tmp_path):
    out = tmp_path / "jump.parquet"
    path = tmp_path / "jump.toml"
    path.write_text(SHOOTING_SWEEP.format(out=out.as_posix()))
    return path, out


def test_sweep_file_settings(shooting_sweep, tmp_path):
    from dytem_fast.config import load_sweep

    path, _ = shooting_sweep
    spec = load_sweep(path)
    assert spec.continuation == {"direction": "both", "middle": True, "segments": None,
                                 "shooting": {"tol": 1e-7}}
    seg = path.read_text().replace('direction = "both"\n', 'direction = "both"\nsegments = 3\n')
    (tmp_path / "seg.toml").write_text(seg)
    assert load_sweep(tmp_path / "seg.toml").continuation["segments"] == 3
    assert spec.settings["start"] == "shooting" and "direction" not in spec.settings
    # start = "shooting" alone: every speed on its own
    alone = path.read_text().replace('direction = "both"\n', "")
    (tmp_path / "alone.toml").write_text(alone)
    assert load_sweep(tmp_path / "alone.toml").continuation["direction"] == "none"
    # a time-marching file has none
    plain = path.read_text().replace('start = "shooting"\ndirection = "both"\n', "")
    plain = plain.replace("[settings.shooting]\ntol = 1e-7\n", "")
    (tmp_path / "plain.toml").write_text(plain)
    assert load_sweep(tmp_path / "plain.toml").continuation is None


@pytest.mark.parametrize("old, new, key", [
    ('direction = "both"', 'direction = "sideways"', "settings.direction"),
    ('direction = "both"', "middle = 1", "settings.middle"),
    ('direction = "both"', "segments = 0", "settings.segments"),
    ('direction = "both"', "segments = 2.5", "settings.segments"),
    ("tol = 1e-7", "tol = -1.0", "settings.shooting.tol"),
    ("tol = 1e-7", "tolerance = 1e-7", "settings.shooting.tolerance"),
    ('start = "shooting"', 'start = "steady"', "settings.direction"),
])
def test_bad_sweep_file_settings_are_refused(shooting_sweep, tmp_path, old, new, key):
    from dytem_fast.config import load_sweep

    path, _ = shooting_sweep
    bad = tmp_path / "bad.toml"
    bad.write_text(path.read_text().replace(old, new))
    with pytest.raises(ValidationError) as err:
        load_sweep(bad)
    assert err.value.key == key


def test_cli_sweep_writes_branches_and_jumps_and_plots_them(shooting_sweep, tmp_path):
    from typer.testing import CliRunner

    from dytem_fast.cli import app
    from dytem_fast.results import read_results

    runner = CliRunner()
    path, out = shooting_sweep
    res = runner.invoke(app, ["sweep", str(path), "--threads", "2"])
    assert res.exit_code == 0, res.output
    assert "jump: A, up branch 9800 rpm" in res.output
    # the up branch's last orbit is at 9800 rpm; it ends at a fold located between the
    # grid speeds (the multiplier +1 crossing), where the sweep jumps
    assert "branch end: A, up branch, last orbit 9800 rpm: fold at " in res.output
    df = read_results(out)
    assert set(df["branch"].astype(str)) >= {"up", "down"}
    for col in ("coexisting", "jump", "stable", "floquet_max", "response", "branch_end",
                "branch_end_rpm"):
        assert col in df.columns
    assert df["coexisting"].any() and df["jump"].any()
    assert df.attrs["jump_speeds"] and df.attrs["jump_speeds"][0]["system"] == "A"
    ends = [e for e in df.attrs["branch_ends"] if e["branch"] == "up"]
    assert len(ends) == 1 and ends[0]["kind"] == "fold" and 9800 < ends[0]["at_rpm"] < 10000
    assert df.attrs["settings"]["direction"] == "both"
    fig = tmp_path / "jump.png"
    res = runner.invoke(app, ["plot", str(out), "-o", str(fig)])
    assert res.exit_code == 0 and fig.stat().st_size > 10_000
    # continuation sweeps run through the store (issue 13): a resume of the finished
    # output has nothing to compute; they are written as one file, never a dataset
    res = runner.invoke(app, ["sweep", str(path), "--resume"])
    assert res.exit_code == 0 and "1 of 1 parts were already done" in res.output, res.output
    res = runner.invoke(app, ["sweep", str(path), "--layout", "dataset"])
    assert res.exit_code == 2 and "error: layout" in res.output, res.output


def test_cli_run_start_shooting():
    from typer.testing import CliRunner

    from dytem_fast.cli import app

    res = CliRunner().invoke(app, ["run", "ozguven1991-A", "--rpm", "9000", "--start",
                                   "shooting", "--model", "dyte"])
    assert res.exit_code == 0, res.output
    assert "converged" in res.output and "floquet_max" in res.output


def test_plot_shows_branches_stability_and_jumps(both):
    from dytem_fast.plots import plot_branches

    ax = plot_branches(both, metrics=("df_pinion",)).axes[0]
    styles = {(ln.get_color(), ln.get_linestyle()) for ln in ax.get_lines()}
    assert ("C0", "-") in styles and ("C3", "-") in styles  # stable up and down: solid
    assert ("0.45", "--") in styles  # the unstable middle orbit: dashed
    labels = ax.get_legend_handles_labels()[1]
    assert "up, stable" in labels and "middle, unstable" in labels
    vlines = {ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == ":"}
    assert {j["rpm"] for j in both.attrs["jump_speeds"]} <= vlines  # jump speeds marked
    # branch ends: a dashed line at the located speed and its kind at the top
    dashed = {ln.get_xdata()[0] for ln in ax.get_lines() if ln.get_linestyle() == "--"
              and len(ln.get_xdata()) == 2 and ln.get_xdata()[0] == ln.get_xdata()[1]}
    ends = both.attrs["branch_ends"]
    assert ends and {e["at_rpm"] for e in ends} <= dashed
    texts = " ".join(t.get_text() for t in ax.texts)
    assert "up: fold" in texts and "down: torus (NS)" in texts
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def test_every_converged_row_is_a_closed_orbit_of_the_kernel(system_a, both):
    """Independent of the shooting code (no PeriodMap, no reduced coordinates): one mesh
    period of the kernel itself from each converged row's z(0) (``attrs["orbit_states"]``)
    must come back to z(0). Tolerance: 1e-4 of the state's deviation from the static
    state, per component group (angles, speeds, bearing displacements and speeds);
    measured <= 2e-6 (Newton tolerance 1e-6 in the energy norm), while a 1 % error in one
    speed of z(0) gives 1e-3 to 3e-2."""
    s = Settings(start="shooting")
    base = initial_state(system_a, Settings())
    states = both.attrs["orbit_states"]
    conv = np.flatnonzero(both["converged"].to_numpy())
    assert conv.size > 0
    for i in conv[:: max(1, conv.size // 12)]:  # a dozen rows over both branches
        rpm = float(both["rpm"].iloc[i])
        z0 = np.ascontiguousarray(states[i])
        st, red, _ = Point(system_a, rpm, s, y0=z0).run(n_settle=0, n_record=1, locate=1,
                                                        use_bp=1)
        assert st == L.OK
        zT = red[L.R_Y_END:L.R_Y_END + 12]
        for group in ([0, 2, 4, 6], [1, 3, 5, 7], [8, 10], [9, 11]):
            scale = np.max(np.abs(z0[group] - base[group])) + 1e-300
            assert np.max(np.abs(zT[group] - z0[group])) <= 1e-4 * scale, (rpm, group)


def test_down_sweep_ends_its_branch_at_a_torus_and_jumps_later(system_a):
    """Issue 12: run down in 50 rpm steps, A's resonant orbit loses stability by a
    complex pair of multipliers (Neimark-Sacker) between 6450 and 6400 rpm; the
    response then stays on the high level, with no periodic orbit, and drops to the low
    branch only between 5900 and 5850 rpm. The branch end is reported at the last
    orbit (6450 rpm, located where the pair crosses the unit circle), the jump where
    the amplitude drops -- not at the branch end."""
    rpm = np.arange(5800.0, 11001.0, 50.0)
    df = continuation_sweep(system_a, rpm, direction="down", threads=2)
    w0 = system_a.static_load
    ends = df.attrs["branch_ends"]
    assert len(ends) == 1
    e = ends[0]
    assert e["branch"] == "down" and e["kind"] == "neimark-sacker" and e["rpm"] == 6450.0
    assert 6400.0 < e["at_rpm"] < 6450.0
    mu = complex(e["multiplier_real"], e["multiplier_imag"])
    assert abs(abs(mu) - 1.0) < 1e-4 and abs(mu.imag) > 0.3
    row = df[df["rpm"] == 6450.0].iloc[0]
    assert row["branch_end"] == "neimark-sacker" and row["branch_end_rpm"] == e["at_rpm"]
    assert not row["jump"]
    jumps = df.attrs["jump_speeds"]
    assert [(j["rpm"], j["to_rpm"]) for j in jumps] == [(5900.0, 5850.0)]
    assert jumps[0]["to_converged"] and jumps[0]["df_pinion_to"] < 0.5 * jumps[0]["df_pinion_from"]
    torus = df[(df["rpm"] >= 5900.0) & (df["rpm"] <= 6400.0)]
    assert (~torus["converged"]).all()
    # the marched rows carry the classified response (shooting.march_response): a
    # sustained torus line from 6400 to 6250 rpm; below, the march still decays or grows
    # (the drop to the low branch follows at 5850 rpm)
    kinds = dict(zip(torus["rpm"], torus["response"]))
    assert all(kinds[r] == "quasi-periodic" for r in (6250.0, 6300.0, 6350.0, 6400.0))
    assert all(kinds[r] == "unsettled" for r in np.arange(5900.0, 6201.0, 50.0))
    assert (torus["max_mesh_force"] > 5.0 * w0).all()  # still the high level
    assert list(df.loc[df["jump"], "rpm"]) == [5900.0]
    assert df["branch_end"].notna().sum() == 1
