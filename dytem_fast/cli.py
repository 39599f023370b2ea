"""The ``dytem`` command line: thin commands that parse, call the library, and print.

Heavy modules (numba, pandas, matplotlib, pint) are imported inside the commands, so
``dytem --version`` and ``dytem --help`` stay fast. Bad input (a
:class:`~dytem_fast.errors.ValidationError`) prints ``error: <key> = <value>: <rule>`` on
stderr and exits with code 2, without a traceback.
"""

from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from . import __version__
from . import cli_inspect, cli_results
from .cli_common import (EXIT_BUG, EXIT_FAILED, EXIT_INPUT, EXIT_INTERRUPTED,  # noqa: F401
                         EXIT_OK, fmt as _fmt, guard as _guard, os_error_line)
from .errors import printable

app = typer.Typer(add_completion=False, no_args_is_help=True, rich_markup_mode=None,
                  help="Dynamic factors, transmission error, bearing forces and shaft torques "
                       "of a spur-gear drive (Ozguven's six-degree-of-freedom DYTEM model).")


def _version(value: bool):
    if value:
        typer.echo(f"dytem_fast {__version__}")
        raise typer.Exit()


@app.callback()
def _main(version: bool = typer.Option(False, "--version", callback=_version, is_eager=True,
                                       help="Print the version and exit.")):
    pass


# the commands on one system and on results files live in cli_inspect and cli_results;
# registered in the order of ``dytem --help``
app.command()(_guard(cli_inspect.modes))
app.command()(_guard(cli_inspect.init))


# ------------------------------------------------------------------------- run
@app.command()
@_guard
def run(system: str = typer.Argument(..., help="Preset name or system TOML file."),
        rpm: float = typer.Option(..., "--rpm", help="Pinion speed (rev/min)."),
        output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the history (.parquet or .csv)."),
        plot: Optional[Path] = typer.Option(None, "--plot", help="Write a figure of the recording window: mesh force, DTE, bearing forces, shaft torques, contact regime shaded (.png, .pdf, .svg)."),
        plot_x: str = typer.Option("cycles", "--plot-x", help="x axis of --plot: cycles (mesh cycles) or time (ms)."),
        method: str = typer.Option("ste", help="ste or approximate."),
        model: str = typer.Option("dytem", help="dytem (6 DOF) or dyte (gear pair only)."),
        start: str = typer.Option("steady", help="steady, transient or shooting (the periodic steady state by Newton's method, with its Floquet multipliers)."),
        settle_cycles: int = typer.Option(100, help="Mesh cycles before recording."),
        record_cycles: int = typer.Option(20, help="Mesh cycles recorded."),
        points_per_cycle: int = typer.Option(50, help="Output points per mesh cycle."),
        solver: str = typer.Option("adaptive", help="adaptive or fixed."),
        rtol: float = typer.Option(1e-6, help="Relative tolerance (adaptive)."),
        atol: float = typer.Option(1e-12, help="Absolute tolerance, SI units of the states."),
        substeps: int = typer.Option(8, help="Steps per output interval (fixed solver)."),
        force: bool = typer.Option(False, "--force", help="Replace an existing -o or --plot file that dytem_fast did not write.")):
    """Simulate one operating point and print its metrics."""
    from .config import load_system
    from .errors import ValidationError
    from .api import simulate
    from .kernel.pack import check_rpm, order_units
    from .options import Settings
    from .schema import HISTORY_UNITS, METRIC_UNITS

    if output is not None and output.suffix not in (".parquet", ".csv"):  # before the run
        raise ValidationError("output", str(output), "the history is written as a .parquet or .csv file")
    if output is not None and output.exists() and not force:
        from .storage.folders import _is_results_file

        if output.is_dir() or output.suffix != ".parquet" or not _is_results_file(output):
            raise ValidationError("output", str(output), "exists and is not a dytem_fast results "
                                  "file; choose another path, or --force to replace it")

    from .ownership import check_figure_output

    check_figure_output(plot, "--plot", force)
    sys_ = load_system(system)
    options = dict(method=method, model=model, start=start, settle_cycles=settle_cycles,
                   record_cycles=record_cycles, points_per_cycle=points_per_cycle,
                   solver=solver, rtol=rtol, atol=atol, substeps=substeps)
    Settings(**options)  # bad options: one error line before anything is printed
    rpm = check_rpm(rpm)
    # the heading comes first: a long point shows what runs (Ctrl-C stops it at once)
    typer.echo(f"{printable(sys_.name or system)} at {rpm:g} rev/min "
               f"(mesh frequency {sys_.mesh_frequency(rpm):.6g} Hz, W0 = {sys_.static_load:.6g} N)")
    resp = simulate(sys_, rpm, **options, history=output is not None or plot is not None)
    units = {**METRIC_UNITS, **order_units(resp.settings.orders)}
    for key, val in resp.metrics.items():
        if key == "message" and not val:
            continue
        typer.echo(f"  {key:<26} {_fmt(val, units.get(key, '-'))}")
    if output is not None:
        hist = resp.history
        if output.suffix == ".csv":
            hist.to_csv(output, index=False)
        else:
            from .results import write_results

            hist.attrs["units"] = dict(HISTORY_UNITS)
            write_results(hist, output, settings={"system": sys_.name, "rpm": rpm})
        typer.echo(f"history: {output} ({len(hist)} rows)")
    if plot is not None:
        from .plots import plot_history, provenance, save_figure

        save_figure(plot_history(resp, x=plot_x), plot, provenance(system=system, rpm=f"{rpm:g}"))
        typer.echo(f"figure: {plot}")
    if not resp.ok:
        raise typer.Exit(1)


# ----------------------------------------------------------------------- sweep
def _progress_bar():
    """A rich progress bar on a terminal (points, points/s, ETA); None otherwise."""
    if not sys.stderr.isatty():
        return None, None
    from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn,
                               TimeElapsedColumn, TimeRemainingColumn)

    bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                   TextColumn("{task.fields[rate]} points/s"), TimeElapsedColumn(),
                   TextColumn("ETA"), TimeRemainingColumn(), transient=False)
    task = bar.add_task("sweep", total=1, rate="-")
    t0 = time.perf_counter()

    def update(done, total):
        dt = time.perf_counter() - t0
        bar.update(task, completed=done, total=total, rate=f"{done / dt:.1f}" if dt > 0 else "-")

    return bar, update


# ----------------------------------------- sweeps by shooting and continuation (continuation.py)
def _continuation_report(spec, path: Path, wall: float) -> None:
    """What `dytem sweep` prints after a sweep by shooting (``start = "shooting"``), read
    from its results: the rows, the branch ends and the jump speeds (file metadata)."""
    from .results import read_results

    df = read_results(path)
    cont = spec.continuation
    failed = int((df["status"].astype(str) != "ok").sum())
    marched = int((~df["converged"]).sum())
    coexist = int(df.loc[df["branch"] == "up", "coexisting"].sum())
    typer.echo(f"{printable(spec.title)}: {spec.n_points} points, {len(df)} rows (direction "
               f"{cont['direction']}) in {wall:.1f} s, {failed} failed, {marched} rows without "
               f"a periodic orbit (time-marched), {coexist} points with coexisting steady "
               f"states -> {printable(path)}")
    for e in df.attrs.get("branch_ends", []):
        at = f"at {e['at_rpm']:.0f} rpm" if math.isfinite(e["at_rpm"]) else "(not located)"
        typer.echo(f"  branch end: {printable(e['system'])}, {e['branch']} branch, last orbit "
                   f"{e['rpm']:g} rpm: {e['kind']} {at}")
    for j in df.attrs.get("jump_speeds", []):
        typer.echo(f"  jump: {printable(j['system'])}, {j['branch']} branch {j['rpm']:g} rpm "
                   f"(df_pinion {j['df_pinion_from']:.4g}) -> {j['to_rpm']:g} rpm "
                   f"(df_pinion {j['df_pinion_to']:.4g}"
                   f"{'' if j['to_converged'] else ', no periodic orbit'})")


def _march_report(path: Path) -> None:
    """The response types of a run-up / run-down (``march``), per system and branch."""
    from .results import read_results

    df = read_results(path)
    if "response" not in df.columns:
        return
    for (system, branch), part in df.groupby(["system", "branch"], observed=True, sort=False):
        counts = part["response"].value_counts()
        kinds = ", ".join(f"{k} {n}" for k, n in counts.items() if n)
        typer.echo(printable(f"  {system} {branch}: {kinds}"))


@app.command()
@_guard
def sweep(sweep_file: Path = typer.Argument(..., help="Sweep TOML file."),
          output: Optional[Path] = typer.Option(None, "-o", "--output", help="Results file (.parquet); default: the file's `output` (relative to the sweep file's folder)."),
          threads: Optional[int] = typer.Option(None, "--threads", help="Worker threads (default: all cores); on Dask: threads per task."),
          yes: bool = typer.Option(False, "--yes", "-y", help="Run grids above the size or work limit without asking."),
          scheduler: Optional[str] = typer.Option(None, "--scheduler", help="Run on Dask: tcp://HOST:PORT or tls://HOST:PORT of a running `dask scheduler`, or local[:N] for a local cluster of N worker processes."),
          resume: bool = typer.Option(False, "--resume", help="Finish an interrupted run of this sweep: compute only the missing parts (each kept part is verified); repair a damaged finished output."),
          chunk_points: Optional[int] = typer.Option(None, "--chunk-points", help="Grid points per Parquet part (default on local threads: 1/256 of the grid, 500-20000 points, at least about 2 s of work; on Dask sized from the cluster; a continuation or run-up rounds it to whole lines)."),
          layout: str = typer.Option("auto", "--layout", help="file (one Parquet file), dataset (a folder of parts) or auto (file up to 250000 points)."),
          force: bool = typer.Option(False, "--force", help="Replace an existing output file or folder that dytem_fast did not write."),
          allow_outside: bool = typer.Option(False, "--allow-outside", help="Let the sweep file's `output` lie outside its own folder and the current folder."),
          tls_ca_file: Optional[Path] = typer.Option(None, "--tls-ca-file", help="tls:// schedulers: the CA certificate (PEM)."),
          tls_cert: Optional[Path] = typer.Option(None, "--tls-cert", help="tls:// schedulers: this client's certificate (PEM)."),
          tls_key: Optional[Path] = typer.Option(None, "--tls-key", help="tls:// schedulers: this client's private key (PEM; default: in --tls-cert).")):
    """Run a sweep file on all cores (or a Dask cluster) and write its results to Parquet.

    Finished parts of the grid are written as they complete, so an interrupted run
    (Ctrl-C, a crash) keeps them, and `--resume` computes only the rest."""
    from .config import load_sweep
    from .backends.base import IncompleteSweep
    from .storage.folders import check_inside, check_output
    from .storage.layout import staging_dir
    from .storage.manifest import iter_parts
    from .store import run_sweep

    spec = load_sweep(sweep_file)
    out = Path(output or spec.output).absolute()
    out = Path(os.path.realpath(out.parent)) / out.name  # "a/../b" must not create "a"
    if output is None and not allow_outside:
        check_inside(out, spec.path)
    check_output(out, force=force)
    security = _tls_security(scheduler, tls_ca_file, tls_cert, tls_key)

    def confirm(est) -> bool:
        if yes:
            typer.echo(printable(f"{sweep_file}: {est}"), err=True)
            return True
        if not (sys.stdin.isatty() and sys.stderr.isatty()):
            return False
        return typer.confirm(printable(f"{sweep_file}: {est}. Start?"), err=True)

    def kept() -> str:
        staging = staging_dir(out)
        done = len(iter_parts(staging)) if staging.is_dir() else 0
        return (f"{done} complete parts are kept in {printable(staging)}; rerun with --resume "
                "to compute only the rest") if done else ""

    bar, update = _progress_bar()
    try:
        with bar or contextlib.nullcontext():
            s = run_sweep(spec, out, threads=threads, scheduler=scheduler, resume=resume,
                          progress=update, chunk_points=chunk_points, layout=layout,
                          confirm=confirm, force=force, security=security,
                          notify=lambda line: typer.echo(f"note: {printable(line)}", err=True))
    except (KeyboardInterrupt, IncompleteSweep) as exc:
        why = "interrupted" if isinstance(exc, KeyboardInterrupt) else f"error: {printable(exc)}"
        typer.echo(f"{why}\n{kept() or 'no complete parts were kept'}", err=True)
        raise typer.Exit(EXIT_INTERRUPTED if isinstance(exc, KeyboardInterrupt) else EXIT_FAILED)
    except OSError as exc:  # a full disk, permissions: one line, with the hint where parts are kept
        hint = kept()
        typer.echo(f"error: {os_error_line(exc)}{'; ' + hint if hint else ''}", err=True)
        raise typer.Exit(EXIT_INPUT)
    if s.skipped:
        typer.echo(f"{s.skipped} of {s.chunks} parts were already done")
    if spec.continuation is not None:  # issue 7: start = "shooting": rows per branch
        return _continuation_report(spec, s.path, s.wall_s)
    rate = f" ({s.points / s.wall_s:.1f} points/s)" if s.computed == s.chunks and s.wall_s > 0 else ""
    march = "" if spec.march is None else f" (march {spec.march}: chains x speeds)"
    typer.echo(f"{printable(spec.title)}: {s.points} points{march} in {s.wall_s:.1f} s{rate}, "
               f"{s.failed} failed, {s.unsettled} not settled -> {printable(s.path)}")
    for row in s.failures:
        typer.echo(printable(f"  failed: {row['system']} at {row['rpm']:g} rpm: {row['status']}: "
                             f"{row['message']}"), err=True)
    if spec.march is not None:  # issue 12: the response types along each chain
        _march_report(s.path)


def _tls_security(scheduler, ca_file, cert, key):
    """The Dask ``Security`` of a tls:// scheduler from the --tls-* options (None
    otherwise); the options without a tls:// address are an error."""
    from .errors import ValidationError

    given = [(n, v) for n, v in (("--tls-ca-file", ca_file), ("--tls-cert", cert), ("--tls-key", key))
             if v is not None]
    if scheduler is None or not str(scheduler).startswith("tls://"):
        if given:
            raise ValidationError(given[0][0], str(given[0][1]), "needs --scheduler tls://HOST:PORT")
        return None
    if ca_file is None or cert is None:
        raise ValidationError("--scheduler", scheduler, "a tls:// scheduler needs --tls-ca-file and "
                              "--tls-cert (and --tls-key if the key is not in the certificate file)")
    for name, val in given:
        if not val.is_file():
            raise ValidationError(name, str(val), "file not found")
    return {"tls_ca_file": str(ca_file), "tls_client_cert": str(cert),
            "tls_client_key": str(key) if key is not None else None}


app.command()(_guard(cli_results.verify))
app.command()(_guard(cli_inspect.mesh))
app.command()(_guard(cli_results.plot))
app.command()(_guard(cli_inspect.campbell))
app.command()(_guard(cli_results.peaks))


def main():
    app()


if __name__ == "__main__":
    main()
