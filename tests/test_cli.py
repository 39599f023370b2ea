"""The command line: commands write what they say, bad input exits 2 with a message."""

import shutil
import subprocess
import sys
import textwrap

import pandas as pd
import pytest
from typer.testing import CliRunner

from dytem_fast.cli import app
from dytem_fast.results import read_results

runner = CliRunner()

SMALL_SWEEP = textwrap.dedent("""
    title = "small"
    output = "{out}"
    rpm = {{ start = 8000, stop = 12000, step = 2000 }}
    [settings]
    settle_cycles = 20
    record_cycles = 4
    [[case]]
    name = "C"
    system = "ozguven1991-C"
    [[case]]
    name = "C-DYTE"
    system = "ozguven1991-C"
    model = "dyte"
    [vary]
    backlash = ["0.05 mm", "0.1 mm"]
""")


@pytest.fixture
def small_sweep(tmp_path):
    out = tmp_path / "res.parquet"
    path = tmp_path / "small.toml"
    path.write_text(SMALL_SWEEP.format(out=out.as_posix()))
    return path, out


def test_sweep_writes_typed_parquet_and_plot(small_sweep, tmp_path):
    path, out = small_sweep
    res = runner.invoke(app, ["sweep", str(path), "--threads", "2"])
    assert res.exit_code == 0, res.output
    assert "12 points" in res.output and "0 failed" in res.output and str(out) in res.output
    df = read_results(out)
    assert len(df) == 12
    assert isinstance(df["system"].dtype, pd.CategoricalDtype)
    assert isinstance(df["status"].dtype, pd.CategoricalDtype)
    assert df["rpm"].dtype == "float64" and df["steps"].dtype == "int64"
    assert df["settled"].dtype == bool
    assert df.attrs["units"]["backlash"] == "m" and df.attrs["units"]["dte_pp"] == "m"
    assert df.attrs["sweep"] == path.read_text()
    assert df["backlash"].tolist()[:3] == [5e-5] * 3
    assert df[df["model"] == "dyte"]["max_shaft_torque_pinion"].isna().all()
    fig = tmp_path / "fig.png"
    res = runner.invoke(app, ["plot", str(out), "-o", str(fig)])
    assert res.exit_code == 0, res.output
    assert fig.stat().st_size > 10_000


def test_output_option_overrides_the_file(small_sweep, tmp_path):
    path, out = small_sweep
    other = tmp_path / "other.parquet"
    res = runner.invoke(app, ["sweep", str(path), "-o", str(other)])
    assert res.exit_code == 0, res.output
    assert other.exists() and not out.exists()


@pytest.mark.parametrize("edit, key", [
    (("settle_cycles = 20", "settle_cycles = -3"), "settle_cycles"),
    (("[[case]]", "colour = 'red'\n[[case]]"), "settings.colour"),
    (("title = \"small\"", "title = \"small\"\nspeed = 3"), "speed"),
    (('backlash = ["0.05 mm", "0.1 mm"]', 'backlash = ["-1 mm"]'), "backlash"),
    (('backlash = ["0.05 mm", "0.1 mm"]', 'bacclash = [1]'), "vary.bacclash"),
    (('system = "ozguven1991-C"', 'system = "ozguven1991-Q"'), "case[0].system"),
    (("step = 2000", "step = 0"), "rpm.step"),
    (('backlash = ["0.05 mm", "0.1 mm"]', 'backlash = ["3 kg"]'), "vary.backlash"),
])
def test_invalid_sweep_file_exits_2_with_the_key(small_sweep, edit, key):
    path, out = small_sweep
    path.write_text(path.read_text().replace(*edit, 1))
    res = runner.invoke(app, ["sweep", str(path)])
    assert res.exit_code == 2
    assert f"error: {key}" in res.output
    assert "Traceback" not in res.output
    assert not out.exists()


def test_broken_toml_and_missing_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("rpm = [1, 2\n")
    res = runner.invoke(app, ["sweep", str(bad)])
    assert res.exit_code == 2 and "not valid TOML" in res.output
    res = runner.invoke(app, ["sweep", str(tmp_path / "nope.toml")])
    assert res.exit_code == 2 and "file not found" in res.output


def test_run_and_modes(tmp_path):
    hist = tmp_path / "h.parquet"
    res = runner.invoke(app, ["run", "ozguven1991-C", "--rpm", "9000", "--settle-cycles", "20",
                              "--record-cycles", "3", "-o", str(hist), "--plot", str(tmp_path / "h.png")])
    assert res.exit_code == 0, res.output
    assert "df_pinion" in res.output and " N" in res.output
    assert len(read_results(hist)) == 150
    res = runner.invoke(app, ["run", "ozguven1991-C", "--rpm", "-5"])
    assert res.exit_code == 2 and "error: rpm" in res.output
    res = runner.invoke(app, ["modes", "ozguven1991-C"])
    assert res.exit_code == 0 and "27889" in res.output.replace(".", " ").replace(",", "")


def test_system_file_errors_name_the_key(tmp_path):
    sysf = tmp_path / "s.toml"
    sysf.write_text('preset = "ozguven1991-C"\nbearing_stiffness = "-2 N/m"\n')
    res = runner.invoke(app, ["modes", str(sysf)])
    assert res.exit_code == 2 and "bearing_stiffness" in res.output and "> 0" in res.output
    sysf.write_text('bearing_stiffness = 1e9\n')
    res = runner.invoke(app, ["modes", str(sysf)])
    assert res.exit_code == 2 and "missing" in res.output


def test_version_does_not_import_numba():
    code = ("import sys\nsys.argv = ['dytem', '--version']\nfrom dytem_fast.cli import main\n"
            "try:\n    main()\nexcept SystemExit:\n    pass\nprint('numba' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["dytem_fast", "0.1.0", "False"]


@pytest.mark.skipif(shutil.which("dytem") is None, reason="console script not installed")
def test_installed_console_script():
    out = subprocess.run(["dytem", "--version"], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout.startswith("dytem_fast ")
    out = subprocess.run(["dytem", "modes", "ozguven1991-Z"], capture_output=True, text=True)
    assert out.returncode == 2 and "error: system = 'ozguven1991-Z'" in out.stderr and "Traceback" not in out.stderr
