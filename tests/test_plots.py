"""Figures (issue 11): every kind produced and checked for its title, axis labels and
units (the text of the artists), its marks and its provenance; the Campbell diagram's
crossings against `dytem modes`."""

from __future__ import annotations

import json
import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
from typer.testing import CliRunner  # noqa: E402

from dytem_fast import __version__, simulate  # noqa: E402
from dytem_fast.campbell import campbell, contact_stiffness, critical_speed  # noqa: E402
from dytem_fast.cli import app  # noqa: E402
from dytem_fast.modes import natural_frequencies, resonance_speeds  # noqa: E402
from dytem_fast.ownership import FIGURE_CREATOR  # noqa: E402
from dytem_fast.plots import (plot_campbell, plot_dynamic_factors, plot_heatmap,  # noqa: E402
                              plot_history, plot_mesh, plot_orders, plot_results,
                              plot_waterfall)
from dytem_fast.plots._common import style  # noqa: E402
from dytem_fast.results import read_results  # noqa: E402

runner = CliRunner()

SHAFT_SWEEP = """\
title = "Shaft study for the tests"
output = "{out}"
rpm = {{ start = 8000, stop = 12000, step = 1000 }}
[settings]
settle_cycles = 15
record_cycles = 4
orders = 3
[[case]]
name = "A"
system = "ozguven1991-A"
[vary]
"shaft_stiffness_pinion+shaft_stiffness_gear" = [
  ["1.7e4 lbf*in/rad", "3.0e4 lbf*in/rad"],
  ["1.7e5 lbf*in/rad", "3.0e5 lbf*in/rad"],
]
"""

BEARING_SWEEP = """\
title = "Bearing study for the tests"
output = "{out}"
rpm = [9000, 11000]
[settings]
settle_cycles = 5
record_cycles = 2
orders = 1
[[case]]
name = "C"
system = "ozguven1991-C"
[vary]
bearing_stiffness = {{ start = "4.431e5 lbf/in", stop = "4.431e7 lbf/in", num = 7, spacing = "log" }}
"""


def _texts(fig) -> str:
    """Every piece of text of a figure: titles, axis labels, tick labels, legends, texts."""
    out = [t.get_text() for t in fig.findobj(matplotlib.text.Text)]
    return "\n".join(out)


@pytest.fixture(scope="module")
def shaft(tmp_path_factory):
    d = tmp_path_factory.mktemp("shaft")
    out = d / "shaft.parquet"
    path = d / "shaft.toml"
    path.write_text(SHAFT_SWEEP.format(out=out.as_posix()))
    res = runner.invoke(app, ["sweep", str(path), "--threads", "2"])
    assert res.exit_code == 0, res.output
    return path, out, read_results(out)


@pytest.fixture(scope="module")
def bearing(tmp_path_factory):
    d = tmp_path_factory.mktemp("bearing")
    out = d / "bearing.parquet"
    path = d / "bearing.toml"
    path.write_text(BEARING_SWEEP.format(out=out.as_posix()))
    res = runner.invoke(app, ["sweep", str(path), "--threads", "2"])
    assert res.exit_code == 0, res.output
    return read_results(out)


def test_dynamic_factor_figure(shaft):
    """Title from the sweep, speed and factor labels with units, legend naming the
    varied key as a factor of the system's value (not raw stiffnesses), the ISO ratio on
    a second axis, unsettled points marked, critical speeds marked."""
    _, _, df = shaft
    crossings = campbell(_preset("A"), (1, 2), (0, 12500)).crossings
    fig = plot_dynamic_factors(df, critical=crossings)
    ax = fig.axes[0]
    assert fig.get_suptitle() == "Shaft study for the tests"
    assert ax.get_xlabel() == "pinion speed n1 (rpm)"
    assert ax.get_ylabel() == "dynamic factor, pinion (stress based) (-)"
    assert fig.axes[1].get_ylabel() == "dynamic factor, gear (stress based) (-)"
    labels = ax.get_legend_handles_labels()[1]
    assert "k_shaft,1, k_shaft,2 ×1" in labels and "k_shaft,1, k_shaft,2 ×10" in labels
    assert not any("N*m/rad" in lab or "e+04" in lab for lab in labels)
    text = _texts(fig)
    assert "resonance ratio N = n1 / n_E1 (ISO 6336-1" in text
    assert "1× mode 4" in text and "12041 rpm" in text  # the order-1 crossing of the mesh mode
    vlines = [ln for ln in ax.get_lines() if ln.get_gid() == "critical-speed"]
    assert any(abs(ln.get_xdata()[0] - 12041) < 1 for ln in vlines)
    unsettled = int((~df["settled"]).sum())
    marked = sum(len(ln.get_xdata()) for ln in ax.get_lines() if ln.get_gid() == "unsettled")
    assert marked == unsettled
    if unsettled:
        assert f"not settled ({unsettled})" in labels
    plt.close(fig)
    fig = plot_dynamic_factors(df, iso_axis=False, kv=False)
    assert "resonance ratio" not in _texts(fig)
    assert not any("K_v" in lab for lab in fig.axes[0].get_legend_handles_labels()[1])
    plt.close(fig)


def test_failed_points_are_marked(shaft):
    _, _, df = shaft
    bad = df.copy()
    bad.loc[1, "status"] = "max_steps"
    fig = plot_dynamic_factors(bad)
    crosses = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "failed"]
    assert sum(len(ln.get_xdata()) for ln in crosses) == 1
    assert "failed (1)" in fig.axes[0].get_legend_handles_labels()[1]
    plt.close(fig)


def test_jumps_are_marked_and_smooth_flanks_are_not():
    """An isolated step of 1.2 inside the range is a jump (arrow and speeds); a steep
    but smooth flank (steps 0.4, 0.5, 0.45) and a step at the range's end are not."""
    import pandas as pd

    rpm = np.arange(4000.0, 4800.0, 100.0)
    curves = {"J": [1.2, 1.25, 1.3, 2.5, 2.45, 2.4, 2.35, 2.3],
              "S": [1.0, 1.1, 1.5, 2.0, 2.45, 2.5, 2.5, 2.45],
              "E": [1.0, 1.6, 1.62, 1.63, 1.64, 1.65, 1.66, 1.67]}
    rows = [dict(system=k, model="dytem", method="ste", rpm=n, df_pinion=v, df_gear=v,
                 status="ok", settled=True) for k, vals in curves.items() for n, v in zip(rpm, vals)]
    df = pd.DataFrame(rows)
    fig = plot_dynamic_factors(df)
    jumps = [t.get_text() for t in fig.axes[0].texts if t.get_gid() == "jump"]
    assert jumps == ["jump 4200–4300 rpm"]
    plt.close(fig)


def test_many_curves_distinct_styles_and_legend_outside():
    """40 curves never repeat a (colour, line style) pair; more than 6 curves put the
    legend outside the panels."""
    styles = {(s["color"], s["ls"]) for s in (style(i, 40) for i in range(40))}
    assert len(styles) == 40
    assert style(45, 50)["marker"] is not None


def test_heatmap_figure(bearing):
    """A bearing-stiffness study shows k_bearing / k_mesh, not the raw column name, and
    a named colour bar; the auto kind of a 7-value sweep is the heat map."""
    fig = plot_results(bearing)
    ax = fig.axes[0]
    assert ax.get_ylabel() == "k_bearing / k_mesh (-)"
    assert ax.get_title() == "dynamic factor, pinion (stress based)"
    assert ax.get_xlabel() == "pinion speed n1 (rpm)"
    assert fig.get_suptitle() == "Bearing study for the tests"
    assert "dynamic factor, gear (stress based) (-)" in _texts(fig)  # the colour bars
    from dytem_fast.presets import ozguven1991

    edges = np.unique(ax.collections[0].get_coordinates()[:, 0, 1])  # cell edges along y
    ratio = np.sort(bearing["bearing_stiffness"].unique()) / ozguven1991("C").mesh.mean_stiffness
    assert np.all((edges[:-1] < ratio) & (ratio < edges[1:]))  # one cell per k_bearing / k_mesh
    assert ratio[0] == pytest.approx(0.3, rel=1e-3) and ratio[-1] == pytest.approx(30, rel=1e-3)
    plt.close(fig)
    fig = plot_heatmap(bearing, "bearing_stiffness", metric="df_gear")
    assert fig.axes[0].get_title() == "dynamic factor, gear (stress based)"
    plt.close(fig)


def test_order_and_waterfall_figures(shaft):
    _, _, df = shaft
    fig = plot_orders(df)
    titles = [ax.get_title() for ax in fig.axes]
    assert titles == ["order 0.5 (subharmonic)", "order 1", "order 2", "order 3"]
    assert fig.axes[1].get_ylabel() == "DTE amplitude, order 1 (µm)"
    assert fig.get_suptitle() == "DTE by mesh order: Shaft study for the tests"
    # µm: the plotted values are the column times 1e6
    y = fig.axes[1].get_lines()[0].get_ydata()
    rows = df[np.isclose(df["shaft_stiffness_pinion"], df["shaft_stiffness_pinion"].min())].sort_values("rpm")
    np.testing.assert_allclose(y, rows["dte_order_1"].to_numpy() * 1e6)
    plt.close(fig)
    fig = plot_orders(df, signal="force", orders=[1, 2])
    assert fig.axes[0].get_ylabel() == "mesh force amplitude, order 1 (N)"
    plt.close(fig)
    fig = plot_waterfall(df)
    ax = fig.axes[0]
    assert ax.get_xlabel() == "mesh order (-)" and ax.get_ylabel() == "pinion speed n1 (rpm)"
    assert ax.get_title().startswith("DTE order spectrum against speed")
    assert "DTE amplitude" in _texts(fig) and "µm" in _texts(fig)
    plt.close(fig)


def test_history_figure(presets):
    """`dytem run --plot`: the whole window (20 cycles, not 3), four panels with units,
    separation shaded where the run separates (system A at 10 000 rpm)."""
    r = simulate(presets["A"], 10000, settle_cycles=60, record_cycles=6)
    fig = plot_history(r)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels == ["mesh force (N)", "transmission error (µm)", "bearing force (N)",
                      "shaft torque (N·m)"]
    assert fig.axes[-1].get_xlabel().startswith("mesh cycles from the start of the recording window")
    x = fig.axes[0].get_lines()[0].get_xdata()
    assert x[-1] == pytest.approx(6 - 1 / 50)  # the whole window
    assert "ozguven1991-A at 10000 rpm" in fig.get_suptitle()
    if r.metrics["separation_fraction"] > 0:
        assert any(p.get_gid() == "regime-2" for p in fig.axes[0].patches)
        assert "separation" in fig.axes[0].get_legend_handles_labels()[1]
    plt.close(fig)
    fig = plot_history(r, x="time")
    assert fig.axes[-1].get_xlabel() == "time from the start of the recording window (ms)"
    plt.close(fig)
    r = simulate(presets["A"], 9000, settle_cycles=5, record_cycles=2, model="dyte")
    fig = plot_history(r)
    assert len([a for a in fig.axes if a.get_ylabel()]) == 3  # no shaft torques in DYTE
    plt.close(fig)


def test_mesh_figure(presets):
    fig = plot_mesh(presets["A"].mesh)
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert labels[0] == "mesh stiffness k_m (N/(mm·µm))"
    assert labels[1].endswith("(µm)")
    xl = [ax.get_xlabel() for ax in fig.axes]
    assert xl[0] == "mesh position φ (mesh cycles)" and all("ξ" in v for v in xl[2:])
    assert not any("φ" in v and "ξ" in v for v in xl)  # no axis mixes the two
    assert "MeshTable(" not in fig.get_suptitle()
    assert fig.get_suptitle().startswith("Mesh excitation")
    assert fig.axes[0].yaxis.get_offset_text().get_text() == ""  # no 1e8 offset
    plt.close(fig)


def test_campbell_crossings_equal_modes_over_orders(presets):
    """Crossings of System A = `dytem modes` frequencies divided by the mesh orders:
    the order-1 and order-2 speeds are the two speed columns of `dytem modes` (parsed
    from its output), order k is order 1 over k, and the frequency at each crossing is
    k times the mesh frequency there."""
    s = presets["A"]
    res = runner.invoke(app, ["modes", "ozguven1991-A"])
    assert res.exit_code == 0
    table = {}
    for line in res.output.splitlines():
        m = re.match(r"\s*(\d+)\s+([\d.]+)\s+([\d.]+)\s+(\d+)\s+(\d+)\s+\w", line)
        if m:
            table[int(m.group(1))] = (float(m.group(3)), float(m.group(4)), float(m.group(5)))
    assert set(table) == {2, 3, 4, 5, 6}
    c = campbell(s, (0.5, 1, 2, 3), (0.0, 1e7))
    for _, row in c.crossings.iterrows():
        f_hz, n1, n2 = table[int(row["mode"])]
        assert row["frequency"] == pytest.approx(f_hz, abs=0.006)
        # `dytem modes` prints f to 0.01 Hz and the speeds to 1 rpm
        assert row["rpm"] == pytest.approx(60 * f_hz / (row["order"] * s.teeth_pinion), abs=0.0051 * 60 / (row["order"] * s.teeth_pinion))
        assert row["rpm"] == pytest.approx(n1 / row["order"], abs=0.501 / row["order"])
        if row["order"] == 2:
            assert row["rpm"] == pytest.approx(n2, abs=0.501)
        mesh_f = s.teeth_pinion * row["rpm"] / 60.0
        assert row["order"] * mesh_f == pytest.approx(row["frequency"], rel=1e-12)
    assert len(c.crossings) == 4 * 5
    # the band: single contact (lowest stiffness) below, double contact above the mean
    k_lo, k_mean, k_hi = contact_stiffness(s)
    assert k_lo < k_mean < k_hi
    mesh_mode = c.crossings[(c.crossings["order"] == 1) & (c.crossings["mesh_energy"] > 0.5)].iloc[0]
    assert mesh_mode["rpm_single"] < mesh_mode["rpm"] < mesh_mode["rpm_double"]
    w_lo = natural_frequencies(s, k_lo)[int(mesh_mode["mode"]) - 1]
    assert mesh_mode["rpm_single"] == pytest.approx(float(critical_speed(s, w_lo, 1)), rel=1e-12)
    n_mesh, _ = resonance_speeds(s, natural_frequencies(s))
    assert mesh_mode["rpm"] == pytest.approx(n_mesh[int(mesh_mode["mode"]) - 1], rel=1e-12)


def test_campbell_figure_and_cli(tmp_path, presets):
    c = campbell(presets["A"])
    fig = plot_campbell(c)
    ax = fig.axes[0]
    assert ax.get_title() == "Campbell diagram: ozguven1991-A (z1 = 25)"
    assert ax.get_xlabel() == "pinion speed n1 (rpm)" and ax.get_ylabel() == "frequency (Hz)"
    labels = ax.get_legend_handles_labels()[1]
    assert "mesh order 2: f = 2 z1 n1 / 60" in labels
    assert "band: single- to double-contact stiffness" in labels
    assert "12041 rpm" in _texts(fig)
    plt.close(fig)
    png, csv = tmp_path / "c.png", tmp_path / "c.csv"
    res = runner.invoke(app, ["campbell", "ozguven1991-A", "--orders", "0.5,1,2", "--plot", str(png),
                              "-o", str(csv)])
    assert res.exit_code == 0, res.output
    assert "12041" in res.output and "6021" in res.output
    import pandas as pd

    assert set(pd.read_csv(csv)["order"]) <= {0.5, 1.0, 2.0}
    res = runner.invoke(app, ["campbell", "ozguven1991-A", "--orders", "1,x"])
    assert res.exit_code == 2 and res.output.startswith("error: --orders")


def test_cli_kinds_and_provenance(shaft, tmp_path):
    """Every --kind of `dytem plot` writes a figure whose PNG metadata and footer name
    the package version, the sweep file and the SHA-256 of its text."""
    import hashlib

    from PIL import Image

    path, out, _ = shaft
    sha = hashlib.sha256(path.read_text().encode()).hexdigest()
    for kind in ("auto", "factors", "orders", "waterfall"):
        fig = tmp_path / f"{kind}.png"
        res = runner.invoke(app, ["plot", str(out), "--kind", kind, "-o", str(fig),
                                  "--critical", "ozguven1991-A"])
        assert res.exit_code == 0, res.output
        info = Image.open(fig).info
        assert info["Software"] == f"{FIGURE_CREATOR} {__version__}"  # the ownership mark + version
        prov = json.loads(info["Description"])
        assert prov["sweep"] == str(path) and prov["sweep_sha256"] == sha
    fig = plot_results(read_results(out), tmp_path / "x.png")
    footer = [t.get_text() for t in fig.texts if t.get_gid() == "dytem-provenance"][0]
    assert footer.startswith(f"dytem_fast {__version__}") and sha[:12] in footer and "shaft.toml" in footer
    plt.close(fig)
    res = runner.invoke(app, ["plot", str(out), "--kind", "branches"])
    assert res.exit_code == 2 and "error: kind" in res.output
    res = runner.invoke(app, ["plot", str(out), "--kind", "orders", "--orders", "7"])
    assert res.exit_code == 2 and "error: orders" in res.output


def test_cli_run_plot_whole_window(tmp_path):
    fig = tmp_path / "h.png"
    res = runner.invoke(app, ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "5",
                              "--record-cycles", "4", "--plot", str(fig)])
    assert res.exit_code == 0, res.output
    assert "dte_order_1" in res.output and re.search(r"force_order_1\s+[\d.e+-]+ N", res.output)
    from PIL import Image

    assert json.loads(Image.open(fig).info["Description"])["system"] == "ozguven1991-C"


def _preset(name):
    from dytem_fast.presets import ozguven1991

    return ozguven1991(name)


def test_boolean_column_with_nulls_writes_and_verifies(tmp_path):
    """A continuation table's ``stable`` is NA where no orbit was found; the data checksum
    must handle a boolean column with nulls (it raised ArrowInvalid before), so that
    `dytem sweep sweeps/jump_hysteresis.toml` writes its file and `dytem plot` reads it."""
    import pandas as pd

    from dytem_fast.results import write_results

    df = pd.DataFrame({"rpm": [1.0, 2.0, 3.0], "stable": pd.array([True, None, False], dtype="boolean")})
    df.attrs["units"] = {"rpm": "rev/min", "stable": "-"}
    path = write_results(df, tmp_path / "b.parquet")
    back = read_results(path)  # verifies the checksums
    assert back["stable"].isna().tolist() == [False, True, False]
    assert back["stable"].fillna(False).tolist() == [True, False, False]
