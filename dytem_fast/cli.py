"""The ``dytem`` command line: thin commands that parse, call the library, and print.

Heavy modules (numba, pandas, matplotlib, pint) are imported inside the commands, so
``dytem --version`` and ``dytem --help`` stay fast. Bad input (a
:class:`~dytem_fast.errors.ValidationError`) prints ``error: <key> = <value>: <rule>`` on
stderr and exits with code 2, without a traceback.
"""

from __future__ import annotations

import contextlib
import functools
import math
import os
import sys
import time
from pathlib import Path
from typing import Optional

import typer

from . import __version__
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


#: exit codes (README, "What is guaranteed")
EXIT_OK, EXIT_FAILED, EXIT_INPUT, EXIT_BUG, EXIT_INTERRUPTED = 0, 1, 2, 3, 130


def os_error_line(exc: OSError) -> str:
    """One line for an OS error: the path(s) and the system's reason."""
    where = exc.filename if exc.filename is not None else ""
    if exc.filename2 is not None:
        where = f"{where} -> {exc.filename2}"
    reason = exc.strerror or str(exc)
    return printable(f"{where}: {reason}" if where else reason)


def _guard(func):
    """Every failure is one ``error:`` line on stderr: bad input (ValidationError), an OS
    error (permissions, read-only or full file system, bad names) or a decode error exit
    2, Ctrl-C 130; anything else is a bug of dytem_fast: one line and exit 3
    (``DYTEM_TRACEBACK=1`` shows the traceback)."""

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        import warnings

        from .errors import ValidationError

        def one_line(message, category, filename, lineno, file=None, line=None):
            typer.echo(printable(f"warning: {message}"), err=True)

        try:
            with warnings.catch_warnings():
                warnings.showwarning = one_line  # plausibility warnings: one line each
                return func(*args, **kwargs)
        except typer.Exit:
            raise
        except ValidationError as exc:
            typer.echo(f"error: {exc}", err=True)
            raise typer.Exit(EXIT_INPUT)
        except KeyboardInterrupt:
            typer.echo("interrupted", err=True)
            raise typer.Exit(EXIT_INTERRUPTED)
        except OSError as exc:
            typer.echo(f"error: {os_error_line(exc)}", err=True)
            raise typer.Exit(EXIT_INPUT)
        except (UnicodeError, MemoryError) as exc:
            typer.echo(printable(f"error: {type(exc).__name__}: {exc}"), err=True)
            raise typer.Exit(EXIT_INPUT)
        except Exception as exc:
            if os.environ.get("DYTEM_TRACEBACK"):
                raise
            typer.echo(printable(f"error: internal error ({type(exc).__name__}: {exc}); please "
                                 "report it (DYTEM_TRACEBACK=1 shows the traceback)"), err=True)
            raise typer.Exit(EXIT_BUG)

    return wrapper


def _fmt(value, unit: str) -> str:
    if isinstance(value, bool):
        return str(value)
    if isinstance(value, float):
        return f"{value:.6g}" + ("" if unit in ("-", "") else f" {unit}")
    return str(value)


# ----------------------------------------------------------------------- modes
@app.command()
@_guard
def modes(system: str = typer.Argument(..., help="Preset name (ozguven1991-A .. -E) or system TOML file.")):
    """Natural frequencies (rad/s, Hz) and the pinion speeds at which the mesh frequency
    z1*n/60 equals each one, and at which it equals half of it (the subharmonic
    resonance, where the second mesh harmonic meets the mode)."""
    import numpy as np

    from .config import load_system
    from .modes import modes as modal, resonance_speeds

    sys_ = load_system(system)
    omega, shapes = modal(sys_)
    n_mesh, n_half = resonance_speeds(sys_, omega)
    typer.echo(f"{printable(sys_.name or system)}: mean mesh stiffness {sys_.mesh.mean_stiffness:.6g} N/m, "
               f"z1 = {sys_.teeth_pinion}")
    typer.echo(f"{'mode':>4} {'omega (rad/s)':>14} {'f (Hz)':>11} {'n: f_mesh=f (rpm)':>18} "
               f"{'n: f_mesh=f/2 (rpm)':>20}  largest participation")
    from .modes import DOF_NAMES

    from .modes import matrices

    sqrt_m = np.sqrt(np.diag(matrices(sys_)[0]))
    for i, w in enumerate(omega):
        dof = DOF_NAMES[int(np.argmax(np.abs(shapes[:, i]) * sqrt_m))]  # kinetic-energy share
        if w < 1e-6 * omega[-1]:
            typer.echo(f"{i + 1:>4} {0.0:>14.1f} {0.0:>11.2f} {'-':>18} {'-':>20}  rigid-body rotation")
            continue
        typer.echo(f"{i + 1:>4} {w:>14.1f} {w / 2 / np.pi:>11.2f} {n_mesh[i]:>18.0f} {n_half[i]:>20.0f}  {dof}")
    from .modes import modal_damping

    w_d, zeta = modal_damping(sys_)
    typer.echo("damping ratios (damped modes, state-space eigenvalues): " + ", ".join(
        f"{w:.1f} rad/s {100 * z:.3g} %" for w, z in zip(w_d, zeta)))
    from .iso6336 import iso_view

    view = iso_view(sys_)
    if view is not None:
        typer.echo(f"ISO 6336-1 (gear pair alone): n_E1 = {view.n_E1:.0f} rpm from c_gamma_alpha = "
                   f"{view.stiffness.c_gamma_alpha:.4g} N/(mm.um) and m_red = {view.reduced_mass:.4g} kg/mm")


# ------------------------------------------------------------------------ init
@app.command()
@_guard
def init(name: str = typer.Argument(..., help="Name of the new study: writes NAME.toml and NAME_sweep.toml."),
         directory: Path = typer.Option(Path("."), "--dir", help="Folder to write into.")):
    """Write a starter system file (every key, commented, with units: a 30/45 pair on
    its own shafts and bearings) and a sweep file that runs it; edit, then `dytem sweep`."""
    from importlib.resources import files

    from .errors import ValidationError

    stem = Path(name).name
    if not stem or stem != name or stem.endswith(".toml"):
        raise ValidationError("NAME", name, "must be a plain name without folders or .toml (use --dir)")
    if not directory.is_dir():
        raise ValidationError("--dir", str(directory), "is not a folder")
    system_file, sweep_file = directory / f"{stem}.toml", directory / f"{stem}_sweep.toml"
    for path in (system_file, sweep_file):
        if path.exists():
            raise ValidationError("NAME", name, f"{path} exists; choose another name (nothing written)")
    templates = files("dytem_fast") / "templates"
    system_file.write_text(templates.joinpath("system.toml").read_text())
    sweep_text = templates.joinpath("sweep.toml").read_text()
    sweep_file.write_text(sweep_text.replace("SYSTEM_NAME", stem).replace("SYSTEM_FILE", system_file.name))
    typer.echo(f"wrote {system_file} and {sweep_file}; next: dytem mesh {system_file}, "
               f"dytem sweep {sweep_file}")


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
    from .kernel.pack import METRIC_UNITS, Settings, check_rpm, order_units
    from .simulation import HISTORY_UNITS, simulate

    if output is not None and output.suffix not in (".parquet", ".csv"):  # before the run
        raise ValidationError("output", str(output), "the history is written as a .parquet or .csv file")
    if output is not None and output.exists() and not force:
        from .store import _is_results_file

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
        from .plots import provenance, save_figure

        save_figure(resp.plot(x=plot_x), plot, provenance(system=system, rpm=f"{rpm:g}"))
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


def _march_sweep(spec, out: Path, *, threads, yes, scheduler, resume, chunk_points, layout):
    """`dytem sweep` of a file with ``march`` in [settings]: a time-marched run-up /
    run-down, each speed from the last one's end state (dytem_fast.runup); one Parquet
    file with a ``branch`` column."""
    from .config import MAX_POINTS_WITHOUT_CONFIRMATION
    from .errors import ValidationError
    from .results import to_table, write_atomic
    from .store import REFERENCE_CYCLES, _systems_provenance, work_units
    from ._sweep_dispatch import sweep as run

    for name, value, given in (("--scheduler", scheduler, scheduler is not None),
                               ("--resume", resume, resume),
                               ("--chunk-points", chunk_points, chunk_points is not None),
                               ("--layout", layout, layout not in ("auto", "file"))):
        if given:
            raise ValidationError(name, value, "not supported for a run-up / run-down (march): "
                                  "its chains run on this machine's threads and write one file")
    if out.suffix != ".parquet":
        raise ValidationError("output", str(out), "results are written as a .parquet file")
    if out.is_dir():
        raise ValidationError("output", str(out), "is a folder; a run-up / run-down writes one file")
    chains = 2 if spec.march == "both" else 1
    if chains * max(spec.n_points, work_units(spec)) > MAX_POINTS_WITHOUT_CONFIRMATION and not yes:
        typer.echo(printable(f"error: {spec.path}: {chains * spec.n_points} points, "
                             f"{chains * work_units(spec):.3g} points' work of {REFERENCE_CYCLES} mesh "
                             f"cycles (limit without --yes: {MAX_POINTS_WITHOUT_CONFIRMATION}); rerun "
                             "with --yes to start"), err=True)
        raise typer.Exit(2)
    bar, update = _progress_bar()
    t0 = time.perf_counter()
    with bar or contextlib.nullcontext():
        df = run(spec.systems, spec.rpm, vary=spec.vary, method=spec.methods, model=spec.models,
                 march=spec.march, threads=threads, progress=update, **spec.settings)
    wall = time.perf_counter() - t0
    meta = {"march": spec.march, "systems": _systems_provenance(spec), "sweep_path": str(spec.path)}
    write_atomic(to_table(df, spec.text, dict(spec.settings, march=spec.march), extra=meta), out)
    failed = int((df["status"].astype(str) != "ok").sum())
    typer.echo(f"{printable(spec.title)}: {len(df)} rows (march {spec.march}) in {wall:.1f} s, "
               f"{failed} failed -> {printable(out)}")
    if "response" in df.columns:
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
          chunk_points: Optional[int] = typer.Option(None, "--chunk-points", help="Grid points per Parquet part (default: about 256 parts of 500-20000 points)."),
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
    from .store import IncompleteSweep, check_inside, check_output, iter_parts, run_sweep, staging_dir

    spec = load_sweep(sweep_file)
    out = Path(output or spec.output).absolute()
    out = Path(os.path.realpath(out.parent)) / out.name  # "a/../b" must not create "a"
    if output is None and not allow_outside:
        check_inside(out, spec.path)
    check_output(out, force=force)
    security = _tls_security(scheduler, tls_ca_file, tls_cert, tls_key)
    if spec.march is not None:  # issue 12: a time-marched run-up / run-down (see _march_sweep)
        return _march_sweep(spec, out, threads=threads, yes=yes, scheduler=scheduler,
                            resume=resume, chunk_points=chunk_points, layout=layout)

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
    typer.echo(f"{printable(spec.title)}: {s.points} points in {s.wall_s:.1f} s{rate}, "
               f"{s.failed} failed, {s.unsettled} not settled -> {printable(s.path)}")
    for row in s.failures:
        typer.echo(printable(f"  failed: {row['system']} at {row['rpm']:g} rpm: {row['status']}: "
                             f"{row['message']}"), err=True)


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


# ----------------------------------------------------------------------- verify
@app.command()
@_guard
def verify(results: Path = typer.Argument(..., help="Results file or dataset folder from `dytem sweep`.")):
    """Check a results file or dataset: every part's bytes against the manifest, the data
    against their checksums, the column statistics against the data, every grid row
    once and in order. Exit 0 when all is well, 1 when something is wrong (each problem
    on its own line)."""
    from .store import verify as check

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


# ------------------------------------------------------------------------ mesh
@app.command()
@_guard
def mesh(source: str = typer.Argument(..., help="Preset name, system TOML, or gear TOML ([gears] table and static_load)."),
         output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the table (.parquet or .csv)."),
         plot: Optional[Path] = typer.Option(None, "--plot", help="Write a figure of stiffness, STE, load share and root stress."),
         report: Optional[Path] = typer.Option(None, "--report", help="Write the stiffness comparison with ISO 6336-1 and the single-pair stiffness curve (.json)."),
         force: bool = typer.Option(False, "--force", help="Replace existing -o, --plot or --report files that dytem_fast did not write.")):
    """The mesh excitation: gear geometry summary, mean stiffness, STE peak-to-peak, and the
    potential-energy stiffness beside ISO 6336-1 method B (c'_th, c', c_gamma_alpha)."""
    import numpy as np

    from .config import load_mesh_and_system
    from .iso6336 import mesh_report

    from . import ownership as own

    own.check_replaceable(output, "output", "a mesh table", own.is_own_mesh_table, force)
    if output is not None and output.suffix == ".csv":
        own.check_replaceable(output.with_name(output.stem + "_engagement.csv"), "output",
                              "an engagement table", own.is_own_engagement_csv, force)
    own.check_figure_output(plot, "--plot", force)
    own.check_replaceable(report, "--report", "a stiffness report", own.is_own_report, force)
    table, system = load_mesh_and_system(source)
    if table.rebuild is not None and table.rebuild[0] == "from_geometry":
        pair = table.rebuild[1]["pair"]
        typer.echo("gear geometry (SI units, path points A-E from the pinion's tangent point T1):")
        for key, val in pair.summary().items():
            name, unit = key.rsplit(" ", 1)
            typer.echo(f"  {name:<32} {val:.6g} {unit.strip('[]')}")
        mods = table.rebuild[1].get("modifications")
        if mods is not None:
            typer.echo(f"  modifications: {mods}")
    typer.echo(f"mesh table: {table.source}, {table.samples} samples over {table.period:g} mesh cycle(s), "
               f"{table.interpolation} interpolation")
    typer.echo(f"  contact ratio               {table.contact_ratio:.6g}")
    typer.echo(f"  static load W0              {table.static_load:.6g} N")
    typer.echo(f"  mean mesh stiffness         {table.mean_stiffness:.6g} N/m")
    typer.echo(f"  1 / mean compliance         {table.mean_compliance_stiffness:.6g} N/m")
    typer.echo(f"  stiffness min / max         {table.mesh_stiffness.min():.6g} / {table.mesh_stiffness.max():.6g} N/m")
    typer.echo(f"  STE peak-to-peak            {np.ptp(table.static_te):.6g} m")
    rep = mesh_report(table, system)
    if rep is not None:
        _print_iso(rep)
    if report is not None:
        import json

        if report.suffix != ".json":
            from .errors import ValidationError

            raise ValidationError("--report", str(report), "the report is written as a .json file")
        if rep is None:
            from .errors import ValidationError

            raise ValidationError("--report", str(report), "needs a mesh computed from gear geometry ([gears])")
        report.write_text(json.dumps(rep, indent=1))
        typer.echo(f"report: {report}")
    if output is not None:
        table.write(output)
        typer.echo(f"table: {output}")
    if plot is not None:
        from .plots import plot_mesh, provenance, save_figure

        save_figure(plot_mesh(table, title=f"Mesh excitation of {source}: {table.source}"), plot,
                    provenance(system=source))
        typer.echo(f"figure: {plot}")


def _print_iso(rep: dict) -> None:
    """The stiffness block of `dytem mesh`: potential energy beside ISO 6336-1 method B."""
    typer.echo(f"stiffness (potential energy) beside ISO 6336-1:2006 method B, material E1 = "
               f"{rep['youngs_modulus1 [Pa]']:.6g} Pa, E2 = {rep['youngs_modulus2 [Pa]']:.6g} Pa, "
               f"nu = {rep['poisson1 [-]']:g} / {rep['poisson2 [-]']:g}, face width {rep['face_width [m]']:.6g} m:")
    rows = [("single-pair stiffness max", rep["single_pair_max [N/m]"], "N/m"),
            ("  per face width", rep["single_pair_max_per_width [N/(mm.um)]"], "N/(mm.um)"),
            ("mean mesh stiffness per face width", rep["mean_mesh_stiffness_per_width [N/(mm.um)]"], "N/(mm.um)"),
            ("ISO c'_th (steel)", rep["iso_c_th [N/(mm.um)]"], "N/(mm.um)"),
            ("ISO c'", rep["iso_c_single [N/(mm.um)]"], "N/(mm.um)"),
            ("ISO c_gamma_alpha", rep["iso_c_gamma_alpha [N/(mm.um)]"], "N/(mm.um)"),
            ("  C_M, C_R, C_B", f"{rep['iso_C_M [-]']:g}, {rep['iso_C_R [-]']:.6g}, {rep['iso_C_B [-]']:.6g}", ""),
            ("  line load F_t K_A / b", rep["iso_line_load [N/mm]"], "N/mm"),
            ("  load factor (< 100 N/mm)", rep["iso_load_factor [-]"], "-"),
            ("  material factor E/E_st", rep["iso_material_factor E/E_st [-]"], "-"),
            ("  contact ratio eps_alpha", rep["iso_contact_ratio [-]"], "-"),
            ("mean / (c_gamma_alpha / C_M) - 1", rep["mean / (c_gamma_alpha / C_M) - 1 [-]"], "-"),
            ("mean / c_gamma_alpha - 1", rep["mean / c_gamma_alpha - 1 [-]"], "-")]
    if "iso_n_E1 [rev/min]" in rep:
        rows += [("ISO m_red", rep["iso_m_red [kg/mm]"], "kg/mm"),
                 ("ISO resonance speed n_E1", rep["iso_n_E1 [rev/min]"], "rev/min")]
    for label, val, unit in rows:
        typer.echo(f"  {label:<34} {val if isinstance(val, str) else _fmt(float(val), unit)}")


# ------------------------------------------------------------------------ plot
@app.command()
@_guard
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
        crossings = campbell(load_system(critical), _orders(orders) or (1.0, 2.0, 3.0),
                             (0.0, float(rpm.max()))).crossings
    plot_results(df, out, title=title, x=x, kv=kv, kind=kind, signal=signal,
                 orders=_orders(orders), critical=crossings, iso_axis=iso_axis)
    typer.echo(f"figure: {out}")


def _orders(text: str | None):
    """'0.5,1,2' -> (0.5, 1.0, 2.0); None stays None."""
    from .errors import ValidationError

    if text is None:
        return None
    try:
        vals = tuple(float(v) for v in text.split(",") if v.strip())
    except ValueError:
        raise ValidationError("--orders", text, "must be numbers separated by commas, e.g. 1,2,3") from None
    if not vals:
        raise ValidationError("--orders", text, "must name at least one order")
    return vals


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


# -------------------------------------------------------------------- campbell
@app.command()
@_guard
def campbell(system: str = typer.Argument(..., help="Preset name or system TOML file."),
             orders: str = typer.Option("1,2,3", "--orders", help="Mesh orders, e.g. 0.5,1,2,3."),
             rpm_min: float = typer.Option(0.0, help="Lowest pinion speed (rev/min)."),
             rpm_max: Optional[float] = typer.Option(None, help="Highest pinion speed (rev/min); default 1.25 x the order-1 critical speed of the mesh mode."),
             plot: Optional[Path] = typer.Option(None, "--plot", help="Write the Campbell diagram (.png, .pdf, .svg)."),
             output: Optional[Path] = typer.Option(None, "-o", "--output", help="Write the crossings (.csv)."),
             force: bool = typer.Option(False, "--force", help="Replace an existing --plot file that dytem_fast did not write.")):
    """Campbell (interference) diagram: the natural frequencies (at the mean mesh
    stiffness, and the band between single- and double-contact stiffness) against pinion
    speed, the mesh-order lines, and their crossings listed as critical speeds."""
    from .campbell import campbell as compute, contact_stiffness
    from .config import load_system
    from .errors import ValidationError

    from .ownership import check_figure_output

    check_figure_output(plot, "--plot", force)
    sys_ = load_system(system)
    c = compute(sys_, _orders(orders), None if rpm_max is None else (rpm_min, rpm_max))
    k_lo, k_mean, k_hi = contact_stiffness(sys_)
    typer.echo(f"{sys_.name or system}: z1 = {sys_.teeth_pinion}, mesh stiffness {k_lo:.4g} "
               f"(single contact) / {k_mean:.4g} (mean) / {k_hi:.4g} (double contact) N/m; "
               f"speeds {c.rpm_range[0]:g}-{c.rpm_range[1]:.0f} rpm")
    typer.echo(f"{'order':>5} {'mode':>4} {'f (Hz)':>10} {'critical n1 (rpm)':>18} "
               f"{'single-double contact (rpm)':>28} {'mesh energy':>11}  largest participation")
    for _, r in c.crossings.iterrows():
        typer.echo(f"{r['order']:>5g} {int(r['mode']):>4} {r['frequency']:>10.2f} {r['rpm']:>18.0f} "
                   f"{r['rpm_single']:>13.0f} - {r['rpm_double']:<12.0f} {100 * r['mesh_energy']:>10.1f}%  {r['dof']}")
    if c.crossings.empty:
        typer.echo("  (no crossing in this speed range)")
    if output is not None:
        if output.suffix != ".csv":
            raise ValidationError("--output", str(output), "the crossings are written as a .csv file")
        c.crossings.to_csv(output, index=False)
        typer.echo(f"crossings: {output}")
    if plot is not None:
        from .plots import plot_campbell, provenance, save_figure

        save_figure(plot_campbell(c), plot, provenance(system=system))
        typer.echo(f"figure: {plot}")


# ----------------------------------------------------------------------- peaks
@app.command()
@_guard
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


def main():
    app()


if __name__ == "__main__":
    main()
