"""An engineer's own gear pair from a system file (issue 10): one description of the drive,
[gears] with and without a preset, modifications and errors, gear bodies, keys that do nothing."""

import math

import numpy as np
import pytest

from dytem_fast.config import load_system
from dytem_fast.errors import ValidationError
from dytem_fast.mesh.geometry import GearPair

GEARS_3045 = '[gears]\nz1 = 30\nz2 = 45\nmodule = "3 mm"\nface_width = "20 mm"\n'
OWN_DYNAMICS = """inertia_drive = "0.05 kg*m**2"
inertia_pinion = "0.002 kg*m**2"
inertia_gear = "0.01 kg*m**2"
inertia_load = "0.05 kg*m**2"
mass_pinion = "1.0 kg"
mass_gear = "2.0 kg"
shaft_stiffness = "2e4 N*m/rad"
bearing_stiffness = "5e8 N/m"
bearing_damping = "1e3 N*s/m"
drive_torque = "150 N*m"
"""
PRESET = 'preset = "ozguven1991-C"\ndrive_torque = "150 N*m"\n'
#: base radius of the 30-tooth, 3 mm, 20 deg pinion: 45 mm cos(20 deg)
RB1 = 0.045 * math.cos(math.radians(20.0))


def system(tmp_path, text, name="s.toml"):
    path = tmp_path / name
    path.write_text(text)
    return load_system(path)


@pytest.mark.parametrize("head", [PRESET, OWN_DYNAMICS], ids=["preset", "no-preset"])
def test_own_pair_runs_with_w0_from_its_pinion(tmp_path, head):
    """The issue's 30/45 pair: with a preset it stopped on W0 from the preset's base radius;
    without one it needed teeth and base radii again. Now both load, with W0 = T_D / r_b1."""
    s = system(tmp_path, head + GEARS_3045)
    assert (s.teeth_pinion, s.teeth_gear) == (30, 45)
    assert s.base_radius_pinion == pytest.approx(RB1, rel=1e-12)
    assert s.base_radius_gear == pytest.approx(1.5 * RB1, rel=1e-12)
    assert s.static_load == pytest.approx(150.0 / RB1, rel=1e-12)
    assert s.mesh.static_load == pytest.approx(s.static_load, rel=1e-12)
    assert s.load_torque_value == pytest.approx(225.0, rel=1e-12)  # from the ratio 45/30


@pytest.mark.parametrize("head", [PRESET, OWN_DYNAMICS], ids=["preset", "no-preset"])
def test_tip_relief_key_changes_the_mesh_and_the_response(tmp_path, head):
    """Without a preset tip_relief = "8 um" used to be dropped (same STE with or without)."""
    from dytem_fast import simulate

    plain = system(tmp_path, head + GEARS_3045)
    relieved = system(tmp_path, head + 'tip_relief = "8 um"\n' + GEARS_3045)
    assert relieved.mesh.rebuild.options["modifications"].pinion.amount == pytest.approx(8e-6)
    assert np.ptp(relieved.mesh.static_te) < 0.7 * np.ptp(plain.mesh.static_te)
    rpm = 6000.0
    a = simulate(plain, rpm, settle_cycles=20, record_cycles=5, history=False)
    b = simulate(relieved, rpm, settle_cycles=20, record_cycles=5, history=False)
    assert a.ok and b.ok
    assert abs(a.metrics["df_pinion"] - b.metrics["df_pinion"]) > 1e-3


def test_teeth_and_base_radii_given_again_must_agree(tmp_path):
    same = system(tmp_path, OWN_DYNAMICS + f"teeth_pinion = 30\nbase_radius_pinion = {RB1!r}\n" + GEARS_3045)
    assert same.base_radius_pinion == pytest.approx(RB1, rel=1e-12)
    with pytest.raises(ValidationError) as info:
        system(tmp_path, OWN_DYNAMICS + 'base_radius_pinion = "42 mm"\n' + GEARS_3045)
    assert info.value.key == "base_radius_pinion"
    assert "0.042" in str(info.value) and f"{RB1:.10g}" in str(info.value)
    with pytest.raises(ValidationError) as info:
        system(tmp_path, PRESET + "teeth_gear = 44\n" + GEARS_3045)
    assert info.value.key == "teeth_gear" and "45" in info.value.rule


def test_load_torque_must_balance_the_drive(tmp_path):
    ok = system(tmp_path, OWN_DYNAMICS + 'load_torque = "225 N*m"\n' + GEARS_3045)
    assert ok.load_torque == pytest.approx(225.0)
    with pytest.raises(ValidationError) as info:
        system(tmp_path, OWN_DYNAMICS + 'load_torque = "150 N*m"\n' + GEARS_3045)
    assert info.value.key == "load_torque" and "225" in info.value.rule


def test_keys_that_do_nothing_are_errors(tmp_path):
    cases = [
        (PRESET + '[mesh]\nkind = "rectangular"\nmean_stiffness = 3e8\ncontact_ratio = 1.6\n'
         + GEARS_3045, "gears"),
        ('preset = "ozguven1991-C-rectangular"\n[iso]\naccuracy_grade = 6\n', "iso"),
        (PRESET + GEARS_3045 + 'rim_diameter1 = "60 mm"\nweb_thickness1 = "8 mm"\n', "gears.rim_diameter1"),
        (PRESET + GEARS_3045 + '[iso]\naccuracy_grade = 6\nf_pb = "5 um"\nf_falpha = "6 um"\n', "iso.accuracy_grade"),
        (PRESET + 'tip_relief_pinion = "8 um"\n' + GEARS_3045
         + '[gears.modifications.pinion]\namount = "10 um"\nstart_diameter = "93 mm"\n', "tip_relief_pinion"),
        (PRESET + GEARS_3045 + "density = 7850\ndensity1 = 7800\n", "gears.density1"),
        (PRESET + "shaft_damping_ratio = 0.01\nshaft_damping_pinion = 0.5\nshaft_damping_gear = 0.5\n",
         "shaft_damping_ratio"),
        (OWN_DYNAMICS + "mesh_damping_ratio = 0.1\nmesh_damping = 500\n" + GEARS_3045, "mesh_damping_ratio"),
    ]
    for text, key in cases:
        with pytest.raises(ValidationError) as info:
            system(tmp_path, text)
        assert info.value.key == key, text


def test_modifications_and_errors_without_a_preset(tmp_path):
    """Tip and root relief (linear, parabolic), pitch errors per tooth, runout with phase and
    profile slope, all from TOML without a preset, each changing the STE."""
    base = system(tmp_path, OWN_DYNAMICS + GEARS_3045)
    tables = {
        "tip": '[gears.modifications.gear]\namount = "8 um"\nstart_diameter = "138 mm"\nshape = "parabolic"\n',
        "root": '[gears.modifications.pinion_root]\namount = "8 um"\nstart_diameter = "88 mm"\n',
        "pitch": "[gears.errors]\npitch_error1 = [" + ", ".join(['"2 um"'] + ['"0 um"'] * 29) + "]\n",
        "runout": '[gears.errors]\nrunout2 = "5 um"\nrunout_phase2 = "30 deg"\n',
        "slope": '[gears.errors]\nprofile_slope1 = "4 um"\n',
    }
    for what, table in tables.items():
        s = system(tmp_path, OWN_DYNAMICS + GEARS_3045 + table)
        assert s.mesh.samples != base.mesh.samples or not np.allclose(s.mesh.static_te, base.mesh.static_te), what
    root = system(tmp_path, OWN_DYNAMICS + GEARS_3045 + tables["root"]).mesh.rebuild.options["modifications"]
    assert root.pinion_root.amount == pytest.approx(8e-6) and root.pinion is None


def test_root_relief_separation_is_largest_at_the_start_of_active_profile():
    from dytem_fast.mesh.ste import Modifications, RootRelief, sap_roll_angle, separations

    pair = GearPair(z1=30, z2=45, module=3e-3, face_width=20e-3)
    relief = RootRelief.from_diameter(10e-6, 88e-3, pair, 1)
    mods = Modifications(pinion_root=relief)
    e = separations(pair, np.array([0.0, 0.999]), 0, mods)  # entry: pinion contact at its SAP
    assert e[0] == pytest.approx(10e-6, rel=1e-9)
    assert e[1] == 0.0  # past the end of the root relief
    assert relief.start_roll_angle > sap_roll_angle(pair, 1)
    with pytest.raises(ValidationError):
        RootRelief.from_diameter(10e-6, 0.5 * pair.gear(1).base_radius * 2, pair, 1)


def test_gear_bodies_give_inertia_and_mass_and_explicit_values_win(tmp_path):
    """A solid steel body: annulus from the bore to d_m = (d_a + d_f)/2, width b: by hand for
    the 30-tooth pinion (d_a = 96 mm, d_f = 82.5 mm, bore 30 mm): d_m = 89.25 mm,
    m = 7850 * 0.02 * pi (0.08925^2 - 0.03^2)/4, J = 7850 * 0.02 * pi (0.08925^4 - 0.03^4)/32."""
    bodies = GEARS_3045 + 'density = "7850 kg/m**3"\nbore_diameter1 = "30 mm"\nbore_diameter2 = "40 mm"\n'
    head = OWN_DYNAMICS.replace('inertia_pinion = "0.002 kg*m**2"\n', "").replace('mass_pinion = "1.0 kg"\n', "")
    s = system(tmp_path, head + bodies)
    m = 7850 * 0.02 * math.pi * (0.08925 ** 2 - 0.03 ** 2) / 4
    j = 7850 * 0.02 * math.pi * (0.08925 ** 4 - 0.03 ** 4) / 32
    assert (s.mass_pinion, s.inertia_pinion) == pytest.approx((m, j), rel=1e-12)
    assert s.inertia_gear == pytest.approx(0.01)  # given in the file: wins over the body
    web = system(tmp_path, head + bodies + 'rim_diameter2 = "110 mm"\nweb_thickness2 = "8 mm"\n')
    assert web.inertia_pinion == pytest.approx(j, rel=1e-12)
    assert web.iso.C_R < 1.0  # ISO 6336-1 blank factor of the web gear
    preset_bodies = system(tmp_path, PRESET + bodies)
    assert preset_bodies.inertia_pinion == pytest.approx(j, rel=1e-12)


# ------------------------------------------------------------- starter files, CLI, columns
def test_template_is_the_packaged_one_and_loads(tmp_path):
    """sweeps/template.toml is the file `dytem init` writes; it loads, with W0 from its
    pinion, bodies from the density and the ISO options of its [iso] table."""
    from pathlib import Path

    from dytem_fast.iso6336 import iso_view

    root = Path(__file__).resolve().parents[1]
    packaged = (root / "dytem_fast" / "templates" / "system.toml").read_text()
    assert (root / "sweeps" / "template.toml").read_text() == packaged
    s = load_system(root / "sweeps" / "template.toml")
    assert s.static_load == pytest.approx(150.0 / RB1, rel=1e-12)
    assert s.iso.accuracy_grade == 6
    view = iso_view(s)
    assert view.accuracy_grade == 6 and 0 < view.n_E1 < 1e5


def test_dytem_init_writes_a_study_that_runs(tmp_path):
    from typer.testing import CliRunner

    from dytem_fast.cli import app
    from dytem_fast.config import load_sweep

    runner = CliRunner()
    res = runner.invoke(app, ["init", "mybox", "--dir", str(tmp_path)])
    assert res.exit_code == 0, res.output
    spec = load_sweep(tmp_path / "mybox_sweep.toml")
    assert list(spec.systems) == ["mybox"] and spec.systems["mybox"].teeth_pinion == 30
    again = runner.invoke(app, ["init", "mybox", "--dir", str(tmp_path)])
    assert again.exit_code == 2 and "exists" in again.output


def test_dytem_mesh_prints_iso_beside_potential_energy(tmp_path):
    import json

    from typer.testing import CliRunner

    from dytem_fast.cli import app

    report = tmp_path / "r.json"
    res = CliRunner().invoke(app, ["mesh", "ozguven1991-A", "--report", str(report)])
    assert res.exit_code == 0, res.output
    for text in ("ISO c'_th", "ISO c_gamma_alpha", "C_M, C_R, C_B", "1.72273e+11 Pa", "face width 0.015 m",
                 "single-pair stiffness max", "ISO resonance speed n_E1"):
        assert text in res.output, text
    rep = json.loads(report.read_text())
    assert rep["iso_c_th [N/(mm.um)]"] == pytest.approx(15.682, abs=1e-3)
    assert rep["iso_material_factor E/E_st [-]"] == pytest.approx(172.27e9 / 206e9, rel=1e-4)
    assert max(rep["single_pair_stiffness"]) == rep["single_pair_max [N/m]"]


def test_sweep_columns_give_the_iso_view_of_every_point(tmp_path):
    """kv_iso, n_E1 and resonance_ratio of a sweep equal iso6336 evaluated on the point's
    own system (here with a varied drive torque, which moves the line load)."""
    from dytem_fast import sweep
    from dytem_fast.iso6336 import iso_view
    from dytem_fast.presets import ozguven1991

    sys_c = ozguven1991("C")
    df = sweep({"C": sys_c, "R": ozguven1991("C", mesh="rectangular")}, [6000.0, 11000.0],
               vary={"drive_torque": [50.0, 107.88]}, settle_cycles=5, record_cycles=2, threads=1)
    assert df.attrs["units"]["n_E1"] == "rev/min" and df.attrs["units"]["kv_iso"] == "-"
    c = df[df["system"] == "C"]
    for _, row in c.iterrows():
        view = iso_view(sys_c.replace(drive_torque=row["drive_torque"]))
        assert row["n_E1"] == pytest.approx(view.n_E1, rel=1e-12)
        assert row["resonance_ratio"] == pytest.approx(row["rpm"] / view.n_E1, rel=1e-12)
        assert row["kv_iso"] == pytest.approx(float(view.kv([row["rpm"]])[0]), rel=1e-12)
    assert c.groupby("drive_torque")["kv_iso"].first().nunique() == 2  # the load matters
    assert df.loc[df["system"] == "R", ["n_E1", "kv_iso"]].isna().all().all()  # no gear data


def test_plot_draws_iso_kv_and_the_resonance_ratio_axis(tmp_path):
    from dytem_fast import sweep
    from dytem_fast.plots import plot_dynamic_factors
    from dytem_fast.presets import ozguven1991

    df = sweep({"C": ozguven1991("C")}, [6000.0, 9000.0, 12000.0], settle_cycles=5, record_cycles=2, threads=1)
    axes = plot_dynamic_factors(df, x="resonance_ratio").axes  # the Figure (issue 11)
    kv_lines = [ln for ln in axes[0].get_lines() if ln.get_linestyle() == "-."]
    assert len(kv_lines) == 1
    assert kv_lines[0].get_ydata() == pytest.approx(df["kv_iso"].to_numpy())
    assert kv_lines[0].get_xdata() == pytest.approx(df["resonance_ratio"].to_numpy())
    assert "resonance ratio" in axes[0].get_xlabel()
    rect = sweep({"R": ozguven1991("C", mesh="rectangular")}, [6000.0], settle_cycles=2, record_cycles=1,
                 threads=1)
    with pytest.raises(ValidationError) as info:
        plot_dynamic_factors(rect, x="resonance_ratio")
    assert info.value.key == "--x"


def test_changing_teeth_or_base_radius_of_a_system_built_from_its_gears_is_refused(tmp_path):
    """In a sweep's set or vary, base_radius_pinion would disagree with the [gears] mesh."""
    s = system(tmp_path, OWN_DYNAMICS + GEARS_3045)
    with pytest.raises(ValidationError) as info:
        s.replace(base_radius_pinion=0.05)
    assert info.value.key == "base_radius_pinion"
    assert s.replace(base_radius_pinion=RB1).base_radius_pinion == pytest.approx(RB1)
    from dytem_fast.presets import ozguven1991
    assert ozguven1991("C").replace(base_radius_pinion=0.048).base_radius_pinion == 0.048  # presets: as before


def test_backlash_of_the_model_follows_the_gears_where_they_set_it(tmp_path):
    """[gears] backlash (circumferential, on the operating pitch circles) gives the model's
    b along the line of action, j cos(alpha_w) (ISO 21771); for the standard centre distance
    alpha_w = 20 deg. Given again at the top level, it must agree."""
    text = PRESET + GEARS_3045 + 'backlash = "0.1 mm"\n'
    s = system(tmp_path, text)
    assert s.backlash == pytest.approx(0.1e-3 * math.cos(math.radians(20.0)), rel=1e-9)
    with pytest.raises(ValidationError) as info:
        system(tmp_path, PRESET + 'backlash = "0.1 mm"\n' + GEARS_3045 + 'backlash = "0.1 mm"\n')
    assert info.value.key == "backlash"
    assert system(tmp_path, PRESET + 'backlash = "0.05 mm"\n' + GEARS_3045).backlash == pytest.approx(0.05e-3)


@pytest.mark.parametrize("extra, key", [
    ('density = "-7850 kg/m**3"\n', "gears.density"),
    ('density2 = 7850\nrim_diameter2 = "110 mm"\n', "gears.web_thickness2"),
    ('density2 = 7850\nrim_diameter2 = "110 mm"\nweb_thickness2 = "30 mm"\n', "gears.web_thickness2"),
    ('density2 = 7850\nrim_diameter2 = "130 mm"\nweb_thickness2 = "8 mm"\n', "gears.rim_diameter2"),
    ('[iso]\naccuracy_grade = 13\n', "iso.accuracy_grade"),
    ('[iso]\nf_pb = "-1 um"\n', "iso.f_pb"),
    ('[iso]\napplication_factor = 0\n', "iso.application_factor"),
    ('[iso]\nQ = 5\n', "iso.Q"),
    ('[gears.modifications.pinion_root]\namount = "5 um"\nstart_diameter = "80 mm"\n',
     "modifications.pinion_root.start_diameter"),
])
def test_bad_body_iso_and_root_relief_values_name_their_key(tmp_path, extra, key):
    with pytest.raises(ValidationError) as info:
        system(tmp_path, OWN_DYNAMICS + GEARS_3045 + extra)
    assert info.value.key == key


@pytest.mark.parametrize("head", [PRESET, OWN_DYNAMICS], ids=["preset", "no-preset"])
@pytest.mark.parametrize("extra, key", [
    ('shaft_stiffness = "2e4 N*m/rad"\nshaft_stiffness_gear = "4e4 N*m/rad"\n', "shaft_stiffness_gear"),
    ('bearing_damping = "1e3 N*s/m"\nbearing_damping_pinion = "2e3 N*s/m"\n', "bearing_damping_pinion"),
    ('bearing_stiffness = "5e8 N/m"\nbearing_stiffness_gear = "6e8 N/m"\n', "bearing_stiffness_gear"),
    ('tip_relief = "8 um"\ntip_relief_pinion = "5 um"\n', "tip_relief_pinion"),
])
def test_a_value_for_both_and_one_that_disagree_is_an_error(tmp_path, head, extra, key):
    """Review of issue 10: ``shaft_stiffness`` (both shafts) beside ``shaft_stiffness_gear``
    with another value silently kept whichever came last in the file (and tip_relief beside
    tip_relief_pinion the pinion's); two values that disagree are an error naming the key.
    Equal values, typed twice from the same drawing, are allowed."""
    both, one = extra.splitlines()
    text = "".join(line + "\n" for line in head.splitlines() if line.split(" =")[0] != both.split(" =")[0])
    with pytest.raises(ValidationError) as info:
        system(tmp_path, text + extra + GEARS_3045)
    assert info.value.key == key
    value = both.split("=", 1)[1]
    same = system(tmp_path, text + both + "\n" + one.split("=")[0] + "=" + value + "\n" + GEARS_3045)
    ref = system(tmp_path, text + both + "\n" + GEARS_3045)
    assert same.describe() == ref.describe()
    assert np.array_equal(same.mesh.static_te, ref.mesh.static_te)


@pytest.mark.parametrize("table, key", [
    ('runout_phase1 = "30 deg"\n', "errors.runout_phase1"),
    ('runout2 = "0 um"\nrunout_phase2 = "30 deg"\n', "errors.runout_phase2"),
])
def test_a_runout_phase_without_a_runout_is_an_error(tmp_path, table, key):
    """Review of issue 10: a runout phase with no (or zero) runout of that gear does nothing
    and was accepted silently."""
    with pytest.raises(ValidationError) as info:
        system(tmp_path, OWN_DYNAMICS + GEARS_3045 + "[gears.errors]\n" + table)
    assert info.value.key == key


def test_iso_kv_takes_the_larger_deviations_of_pinion_and_gear(tmp_path):
    """Review of issue 10: f_pb and f_falpha of K_v are the larger of the pinion's and the
    gear's (ISO 6336-1 method B); from the accuracy grade they were the pinion's alone. By
    hand, grade 6 (ISO 1328-1:1995, 2^((6-5)/2) = sqrt 2), m = 3 mm, the 45-tooth gear's
    d = 135 mm: f_pt = [0.3 (3 + 0.4 sqrt 135) + 4] sqrt 2 = 8.90145 um, f_falpha =
    [2.5 sqrt 3 + 0.17 sqrt 135 + 0.5] sqrt 2 = 9.62422 um (the pinion's, d = 90 mm: 8.53962,
    9.11162); running-in 0.075 f; c' = 0.8 * 0.975 / (0.04723 + 0.15551/30 + 0.25791/45) =
    13.41474 N/(mm.um) at F_t/b = 150 N*m / 45 mm / 20 mm = 166.667 N/mm; main resonance
    K_v = 0.32 B_p + 0.34 B_f + 0.90 + 1 = 2.35570 (with the pinion's values 2.33410)."""
    from dytem_fast.iso6336 import iso_view

    view = iso_view(system(tmp_path, OWN_DYNAMICS + GEARS_3045))
    assert (view.f_pb, view.f_falpha) == pytest.approx((8.90145e-6, 9.62422e-6), rel=1e-6)
    c1, line_load = 0.8 * 0.975 / (0.04723 + 0.15551 / 30 + 0.25791 / 45), 150.0 / 0.045 / 20.0
    b_p, b_f = c1 * 0.925 * 8.901448 / line_load, c1 * 0.925 * 9.624216 / line_load
    assert float(view.kv([view.n_E1])[0]) == pytest.approx(0.32 * b_p + 0.34 * b_f + 1.9, rel=1e-6)
    assert float(view.kv([view.n_E1])[0]) == pytest.approx(2.35570, abs=1e-5)


def test_a_sweep_set_for_both_and_one_that_disagree_is_an_error(tmp_path):
    """Review of issue 10: the same rule in a sweep case's ``set`` (replace() kept the
    last of the two)."""
    from dytem_fast.config import load_sweep

    path = tmp_path / "s.toml"
    path.write_text('rpm = [6000]\n[[case]]\nsystem = "ozguven1991-C"\n'
                    'set = { shaft_stiffness = 2e4, shaft_stiffness_pinion = 3e4 }\n')
    with pytest.raises(ValidationError) as info:
        load_sweep(path)
    assert info.value.key == "case[0].set.shaft_stiffness_pinion"
    path.write_text('rpm = [6000]\n[[case]]\nsystem = "ozguven1991-C"\n'
                    'set = { shaft_stiffness = 2e4, shaft_stiffness_pinion = 2e4 }\n')
    assert load_sweep(path).systems["ozguven1991-C"].shaft_stiffness_pinion == 2e4


def test_unknown_gears_key_names_its_table_and_lists_every_known_key(tmp_path):
    """The error names ``gears.<key>`` and lists the pair's, the bodies' and the sub-table
    keys (before: the bare key, and a list without density, rim, web, modifications)."""
    with pytest.raises(ValidationError) as info:
        system(tmp_path, PRESET + GEARS_3045 + "densty = 7850\n")
    assert info.value.key == "gears.densty"
    for known in ("z1", "density", "rim_diameter1", "web_thickness2", "[gears.modifications]", "[gears.errors]"):
        assert known in info.value.rule, known
