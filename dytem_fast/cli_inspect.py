"""``dytem`` commands that look at one system: ``modes``, ``init``, ``mesh``, ``campbell``
(registered on the app by :mod:`dytem_fast.cli`)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .cli_common import fmt, parse_orders
from .errors import printable


# ----------------------------------------------------------------------- modes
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


# ------------------------------------------------------------------------ mesh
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
    if table.rebuild is not None and table.rebuild.name == "from_geometry":
        pair = table.rebuild.options["pair"]
        typer.echo("gear geometry (SI units, path points A-E from the pinion's tangent point T1):")
        for key, val in pair.summary().items():
            name, unit = key.rsplit(" ", 1)
            typer.echo(f"  {name:<32} {val:.6g} {unit.strip('[]')}")
        mods = table.rebuild.options.get("modifications")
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
        typer.echo(f"  {label:<34} {val if isinstance(val, str) else fmt(float(val), unit)}")


# -------------------------------------------------------------------- campbell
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
    c = compute(sys_, parse_orders(orders), None if rpm_max is None else (rpm_min, rpm_max))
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
