"""dytem_fast.summary.peaks on a hand-made table (known maxima and jumps) and via the CLI."""

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

from dytem_fast.cli import app
from dytem_fast.results import write_results
from dytem_fast.summary import peaks


def _table():
    rpm = np.arange(1000.0, 6001.0, 1000.0)
    rows = []
    for name, top in (("A", 3000.0), ("B", 5000.0)):
        for backlash in (0.0, 1e-4):
            df = np.where(rpm < top, 1.0 + rpm / 1e4, 1.0)  # rises, then drops after `top`
            df = df + (0.5 if backlash else 0.0)
            for r, v in zip(rpm, df):
                rows.append(dict(system=name, model="dytem", method="ste", backlash=backlash,
                                 rpm=r, df_pinion=v, df_gear=v / 2, df_force=v, settled=r != 2000.0,
                                 status="ok"))
    out = pd.DataFrame(rows)
    out.loc[(out.system == "B") & (out.rpm == 4000.0), "status"] = "max_steps"
    out.attrs["units"] = {"backlash": "m", "rpm": "rev/min"}
    return out


def test_peaks_per_curve():
    p = peaks(_table())
    assert len(p) == 4 and list(p.columns[:2]) == ["system", "backlash"]
    a = p[(p.system == "A") & (p.backlash == 0.0)].iloc[0]
    assert a.df_pinion_rpm == 2000.0 and a.df_pinion_max == pytest.approx(1.2)
    assert a.df_gear_max == pytest.approx(0.6)
    assert a.jump_rpm == 3000.0 and a.jump == pytest.approx(-0.2)
    assert a.unsettled == "2000" and a.failed == 0
    b = p[(p.system == "B") & (p.backlash == 1e-4)].iloc[0]
    assert b.failed == 1 and b.df_pinion_rpm == 3000.0  # the failed 4000 rpm point is left out
    lo = peaks(_table(), rpm_max=1500.0)
    assert (lo.df_pinion_rpm == 1000.0).all()


def test_peaks_command(tmp_path):
    path = tmp_path / "t.parquet"
    write_results(_table(), path)
    res = CliRunner().invoke(app, ["peaks", str(path)])
    assert res.exit_code == 0, res.output
    assert "df_pinion_max" in res.output and "backlash (m)" in res.output
    res = CliRunner().invoke(app, ["peaks", str(tmp_path / "missing.parquet")])
    assert res.exit_code == 2
