"""Time-marched run-up and run-down (issue 12, dytem_fast.runup), the sweep-file keys of
Poincaré sweeps and the bifurcation figure."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from dytem_fast import sweep
from dytem_fast.errors import ValidationError
from dytem_fast.kernel import layout as L
from dytem_fast.options import Settings
from dytem_fast.runup import run_one
from dytem_fast.sweeper import build_grid


def test_each_speed_starts_from_the_end_state_of_the_one_before(presets):
    """A run-up's second point equals a kernel run started from the first point's end
    state (and not from the static state), bit for bit; a run-down visits the speeds in
    reverse; results do not depend on the thread count."""
    s = presets["B"]
    rpm = [7600.0, 7650.0]
    kw = dict(settle_cycles=30, record_cycles=10, poincare=8)
    df = sweep(s, rpm, march="both", threads=1, **kw)
    assert list(df["branch"].astype(str)) == ["up", "up", "down", "down"]
    assert list(df["rpm"]) == [7600.0, 7650.0, 7650.0, 7600.0]
    settings = Settings(**kw)
    grid = build_grid(s, rpm, settings=settings)
    first = np.empty(settings.reduction_size)
    assert run_one(grid, 0, grid.y0(0).copy(), first) == L.OK
    second = np.empty(settings.reduction_size)
    run_one(grid, 1, first[L.R_Y_END:L.R_Y_END + 12].copy(), second)
    fresh = sweep(s, [7650.0], threads=1, **kw)
    assert df["max_mesh_force"].iloc[1] == pytest.approx(second[L.R_MAX_W], rel=0, abs=0)
    assert df["max_mesh_force"].iloc[1] != fresh["max_mesh_force"].iloc[0]
    two = sweep(s, rpm, march="both", threads=2, **kw)
    for col in ("df_pinion", "max_mesh_force", "dte_pp"):
        assert np.array_equal(df[col].to_numpy(), two[col].to_numpy()), col


def test_run_down_stays_on_the_resonant_branch(presets):
    """System B's resonance of its 20 734 rad/s mode leans to lower speeds (tooth
    separation softens the mesh): run down from 7700 rpm the response stays on the
    resonant branch at 7600 rpm (dynamic factor above 4), run up from 7500 rpm it is on
    the low branch there (about 2): hysteresis, as on a rig."""
    df = sweep(presets["B"], [7500.0, 7550.0, 7600.0, 7650.0, 7700.0], march="both",
               settle_cycles=150, record_cycles=20)
    at = df[df["rpm"] == 7600.0].set_index(df[df["rpm"] == 7600.0]["branch"].astype(str))
    assert at.loc["up", "df_pinion"] < 2.5
    assert at.loc["down", "df_pinion"] > 4.0


@pytest.mark.parametrize("kwargs, key", [(dict(march="sideways"), "march"),
                                         (dict(march="up", rpm=[7000.0, 7000.0]), "rpm"),
                                         (dict(march="up", start="shooting"), "march"),
                                         (dict(march="up", direction="up"), "march")])
def test_bad_march_is_refused(presets, kwargs, key):
    rpm = kwargs.pop("rpm", [7000.0, 7100.0])
    with pytest.raises(ValidationError) as exc:
        sweep(presets["B"], rpm, settle_cycles=5, record_cycles=5, **kwargs)
    assert exc.value.key == key


SWEEP = """title = "run-up test"
output = "out.parquet"
rpm = [7600, 7650]
[settings]
settle_cycles = 30
record_cycles = 12
poincare = 12
{extra}
[[case]]
name = "B"
system = "ozguven1991-B"
"""


def _dytem(*args, cwd):
    return subprocess.run([sys.executable, "-m", "dytem_fast.cli", *args], cwd=cwd,
                          capture_output=True, text=True, timeout=600)


def test_cli_march_sweep_and_bifurcation_figure(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP.format(extra='march = "both"'))
    r = _dytem("sweep", "s.toml", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert "march both" in r.stdout and "B up:" in r.stdout
    from dytem_fast.results import read_metadata, read_results

    df = read_results(tmp_path / "out.parquet")
    assert set(df["branch"].astype(str)) == {"up", "down"}
    assert all(len(v) == 12 for v in df["poincare_dte"])
    assert read_metadata(tmp_path / "out.parquet")["march"] == "both"
    r = _dytem("plot", "out.parquet", "-o", "fig.png", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "fig.png").stat().st_size > 10_000
    r = _dytem("plot", "out.parquet", "--kind", "bifurcation", "--signal", "force", "-o", "f2.png",
               cwd=tmp_path)
    assert r.returncode == 0, r.stderr


def test_cli_bad_keys_are_one_error_line(tmp_path):
    for extra, word in (('march = "sideways"', "settings.march"), ("poincare = 2", "poincare"),
                        ("max_period = 0", "max_period"),
                        ('march = "up"\nstart = "shooting"', "settings.march"),
                        ('start = "shooting"\npoincare = 16', "settings.poincare")):
        text = SWEEP.replace("poincare = 12\n", "")
        (tmp_path / "s.toml").write_text(text.format(extra=extra))
        r = _dytem("sweep", "s.toml", cwd=tmp_path)
        assert r.returncode == 2, (extra, r.stderr)
        lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("error:") and word in lines[0], r.stderr


def test_bifurcation_figure_needs_poincare_samples(tmp_path):
    (tmp_path / "s.toml").write_text(SWEEP.format(extra="").replace("poincare = 12", ""))
    assert _dytem("sweep", "s.toml", cwd=tmp_path).returncode == 0
    r = _dytem("plot", "out.parquet", "--kind", "bifurcation", cwd=tmp_path)
    assert r.returncode == 2
    assert r.stderr.startswith("error:") and "poincare" in r.stderr


def test_poincare_sweep_file_through_parts_keeps_its_checksum(tmp_path):
    """A Poincaré sweep through `dytem sweep` (parts, manifest, verified merge) and
    `dytem verify`: the list columns are checksummed like the others."""
    (tmp_path / "s.toml").write_text(SWEEP.format(extra=""))
    assert _dytem("sweep", "s.toml", cwd=tmp_path).returncode == 0
    r = _dytem("verify", "out.parquet", cwd=tmp_path)
    assert r.returncode == 0, r.stdout + r.stderr
    from dytem_fast.results import read_results

    df = read_results(tmp_path / "out.parquet")
    assert df["response"].notna().all() and "response" in json.dumps(df.attrs["units"])
