"""``dytem`` commands that read a results file: ``verify``, ``plot``, ``peaks``
(registered on the app by :mod:`dytem_fast.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .cli_common import EXIT_FAILED, parse_orders
from .errors import printable


# ----------------------------------------------------------------------- verify
def verify(results: Path = typer.Argument(..., help="Results file or dataset folder from `dytem sweep`.")):
    """Check a results file or dataset: every part's bytes against the manifest, the data
    against their checksums, the column statistics against the data, every grid row
    once and in order. Exit 0 when all is well, 1 when something is wrong (each problem
    on its own line)."""
    from .storage.verify import verify as check

    problems = check(results)
    if problems:
        for line in problems:
            typer.echo(printable(f"{results}: {line}"))
        typer.echo(printable(f"{results}: {len(problems)} problem{'s' if len(problems) > 1 else ''}; "
                             "`dytem sweep SWEEP --resume` repairs an output of that sweep"), err=True)
        raise typer.Exit(EXIT_FAILED)
    from .results import read_metadata

    meta = read_metadata(results)
    typer.echo(printable(f"{results}: ok ({meta.get('points', '?')} points, {meta.get('chunks', 1)} "
                         "part checksums and the data checksum match)"))


# ------------------------------------------------------------------------ plot
def plot(results: Path = typer.Argument(..., help="Results file or dataset folder from `dytem sweep`."),
         output: Optional[Path] = typer.Option(None, "-o", "--output", help="Figure file (.png, .pdf, .svg); default beside the results."),
         title: Optional[str] = typer.Option(None, help="Figure title."),
         x: str = typer.Option("rpm", "--x", help="Speed axis: rpm (pinion speed) or resonance_ratio (ISO 6336-1 N = n1/n_E1)."),
         kv: bool = typer.Option(True, "--kv/--no-kv", help="Draw the ISO 6336-1 method B K_v beside the simulated factors."),
         iso_axis: bool = typer.Option(True, "--iso-axis/--no-iso-axis", help="The ISO 6336-1 resonance ratio n1/n_E1 as a second speed axis (where the results have one n_E1)."),
         kind: str = typer.Option("auto", "--kind", help="auto, factors, heatmap, branches, orders (order amplitudes against speed), waterfall (order spectrum of each speed) or bifurcation (Poincaré samples against speed, coloured by response type)."),
         signal: str = typer.Option("dte", "--signal", help="Orders, waterfall and bifurcation: dte (µm) or force (mesh force)."),
         orders: Optional[str] = typer.Option(None, "--orders", help="Orders: the mesh orders drawn, e.g. 0.5,1,2,3 (default)."),
         critical: Optional[str] = typer.Option(None, "--critical", help="Preset or system file: mark its Campbell critical speeds (orders 1, 2, 3; modes with >= 5 % mesh energy)."),
         force: bool = typer.Option(False, "--force", help="Replace an existing figure file that dytem_fast did not write.")):
    """Dynamic factor against pinion speed (pinion and gear panels) with the ISO 6336-1
    K_v of the same points, heat maps for a speed x parameter sweep, the branches of a
    continuation sweep, or the DTE / mesh-force order amplitudes (--kind)."""
    from .plots import plot_results
    from .results import read_results

    from .ownership import check_figure_output

    out = output or results.with_suffix(".png")
    check_figure_output(out, "output", force)
    df = _sweep_table(read_results(results), results)
    crossings = None
    if critical is not None:
        from .campbell import campbell
        from .config import load_system

        rpm = df["rpm"].to_numpy(float)
        crossings = campbell(load_system(critical), parse_orders(orders) or (1.0, 2.0, 3.0),
                             (0.0, float(rpm.max()))).crossings
    plot_results(df, out, title=title, x=x, kv=kv, kind=kind, signal=signal,
                 orders=parse_orders(orders), critical=crossings, iso_axis=iso_axis)
    typer.echo(f"figure: {out}")


#: the columns `dytem plot` and `dytem peaks` read from a sweep's table
SWEEP_COLUMNS = ("system", "rpm", "df_pinion", "df_gear")


def _sweep_table(df, path: Path):
    """The table of a sweep, or one error line (a history of `dytem run -o`, a mesh
    table or another Parquet file: it used to end in a KeyError, exit 3)."""
    from .errors import ValidationError

    missing = [c for c in SWEEP_COLUMNS if c not in df.columns]
    if missing:
        raise ValidationError("results", str(path), f"is not the table of a dytem sweep (no column "
                              f"{', '.join(missing)})")
    return df


# ----------------------------------------------------------------------- peaks
def peaks(results: Path = typer.Argument(..., help="Results file or dataset folder from `dytem sweep`."),
          rpm_min: Optional[float] = typer.Option(None, help="Lowest pinion speed considered (rev/min)."),
          rpm_max: Optional[float] = typer.Option(None, help="Highest pinion speed considered (rev/min).")):
    """The peak of each dynamic-factor curve: its value and pinion speed (rev/min), the
    largest jump between neighbouring speeds, failed and unsettled points."""
    import pandas as pd

    from .results import read_results
    from .summary import peaks as find_peaks

    df = _sweep_table(read_results(results), results)
    table = find_peaks(df, rpm_min=rpm_min, rpm_max=rpm_max)
    units = df.attrs.get("units", {})
    fmt = {c: ("{:.0f}".format if c.endswith("_rpm") or c == "n_E1" else "{:.4g}".format)
           for c in table.columns if table[c].dtype.kind == "f"}
    heads = [c if c.endswith(("_max", "_rpm")) or c in ("jump", "points", "failed", "unsettled", "n_E1")
             or units.get(c, "-") == "-" else f"{c} ({units[c]})" for c in table.columns]
    with pd.option_context("display.width", 250, "display.max_columns", 40):
        typer.echo(table.to_string(index=False, formatters=fmt, header=heads))
    typer.echo("df_*_max, jump: dynamic factor (-); df_*_rpm, jump_rpm, unsettled: pinion speed (rev/min)")
    if "kv_iso_max" in table:
        typer.echo("kv_iso_max: ISO 6336-1 method B K_v (-), first reached at kv_iso_rpm; n_E1: ISO resonance "
                   "speed (rev/min)")
