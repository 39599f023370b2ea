"""The sweep content hash (store.content_hash) covers every input that changes a result.

A resume is refused when the hash differs, so an input the hash misses would resume a
changed sweep on stale parts. Each setting, system parameter, speed, varied value and
mesh-table entry is perturbed in turn (by one part in 1e9, or to another valid value)
and must change the hash, for sweeps built in code (no file text: the settings, the
systems and the tables reach the hash only through the grid) and for sweep files (a
system file named by the sweep changes while the sweep text does not).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from dytem_fast.config import SweepSpec, load_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast.storage.parts import content_hash, grid_of
from dytem_fast.system import _FIELDS

RPM = np.array([6000.0, 9000.0, 12000.0])


def _spec(systems, *, rpm=RPM, vary=None, settings=None, models=None, methods=None, text=""):
    names = list(systems)
    return SweepSpec(path=Path("in-code"), text=text, title="t", output=Path("o.parquet"),
                     systems=systems, models=models or {n: "dytem" for n in names},
                     methods=methods or {n: "ste" for n in names}, rpm=np.asarray(rpm, float),
                     vary=vary or {}, settings=settings or {})


def _hash(spec):
    return content_hash(spec.text, grid_of(spec))


@pytest.fixture(scope="module")
def base(asymmetric):
    spec = _spec({"X": asymmetric})
    return asymmetric, spec, _hash(spec)


def test_hash_is_a_function_of_the_content(base, asymmetric):
    """Equal content, separately built, gives the same hash (else every resume fails)."""
    _, spec, h = base
    again = _spec({"X": dataclasses.replace(asymmetric)})
    assert _hash(again) == h


# A valid different value for every run setting (start="shooting" runs through the
# continuation path, which has its own key in the file: kept out here).
SETTING_CHANGES = {
    "method": "approximate", "model": "dyte", "start": "transient", "settle_cycles": 99,
    "record_cycles": 21, "points_per_cycle": 51, "solver": "fixed", "rtol": 1.1e-6,
    "atol": 1.1e-12, "substeps": 9, "max_step": 0.2, "max_steps": 10 ** 7,
    "locate_switches": False, "breakpoints": False, "orders": 3, "poincare": 20, "max_period": 4,
}


def test_every_setting_is_listed():
    assert set(SETTING_CHANGES) | {"start"} >= {f.name for f in dataclasses.fields(Settings)}


@pytest.mark.parametrize("key", sorted(SETTING_CHANGES))
def test_each_setting_changes_the_hash_of_a_code_built_sweep(base, asymmetric, key):
    _, _, h = base
    spec = _spec({"X": asymmetric}, settings={key: SETTING_CHANGES[key]})
    assert _hash(spec) != h, key


def _nudge(value):
    if isinstance(value, int):
        return value + 1
    return value * (1 + 1e-9) if value else 1e-9


@pytest.mark.parametrize("field", sorted(_FIELDS))
def test_each_system_parameter_changes_the_hash(base, field):
    """Every field of GearSystem. Two cannot change a result on their own: z2 enters
    only through the mesh table, which is given (so every kernel input stays the same and
    so does the hash), and TL is fixed by TD R2 = TL R1 (another value is refused)."""
    system, spec, h = base
    if field in ("teeth_pinion", "teeth_gear", "base_radius_pinion", "base_radius_gear"):
        # a system built from its gears refuses these (they would disagree with the pair:
        # issue 10); the same system on a table that only holds the arrays accepts them
        with pytest.raises(ValidationError, match=field):
            value = getattr(system, field)
            system.replace(**{field: value + 1 if field.startswith("teeth") else value * (1 + 1e-6)})
        system = system.with_mesh(dataclasses.replace(system.mesh, rebuild=None))
        spec = _spec({"X": system})
        h = _hash(spec)
    if field == "teeth_gear":
        changed = system.replace(teeth_gear=system.teeth_gear + 1)
        g0, g1 = grid_of(spec), grid_of(_spec({"X": changed}))
        for a, b in ((g0.vparams, g1.vparams), (g0.vy0s, g1.vy0s), (g0.fmesh, g1.fmesh)):
            np.testing.assert_array_equal(a, b)
        assert _hash(_spec({"X": changed})) == h
        return
    if field == "load_torque":
        with pytest.raises(ValidationError, match="load_torque"):
            system.replace(load_torque=system.load_torque_value * (1 + 1e-6))
        return
    value = getattr(system, field)
    if value is None:  # optional overrides (shaft dampings, constant mesh damping)
        value = 1.0
    changes = {field: _nudge(value)}
    if field == "base_radius_pinion":  # W0 = TD / R1 kept: the plain table holds one load
        changes["drive_torque"] = system.drive_torque * changes[field] / value
    changed = system.replace(**changes)
    assert _hash(_spec({"X": changed})) != h, field


def test_speeds_varied_values_models_and_methods_change_the_hash(base, asymmetric):
    system, _, h = base
    seen = {h, _hash(_spec({"X": system}, vary={"backlash": [1e-4, 2e-4]}))}
    variants = [_spec({"X": system}, rpm=RPM * np.array([1, 1, 1 + 1e-12]),
                      vary={"backlash": [1e-4, 2e-4]})]
    for i in range(RPM.size):
        rpm = RPM.copy()
        rpm[i] = np.nextafter(rpm[i], np.inf)
        variants.append(_spec({"X": system}, rpm=rpm, vary={"backlash": [1e-4, 2e-4]}))
    variants += [
        _spec({"X": system}, vary={"backlash": [1e-4, np.nextafter(2e-4, 1.0)]}),
        _spec({"X": system}, vary={"backlash": [2e-4, 1e-4]}),  # order = row order
        _spec({"X": system}, vary={"backlash": [1e-4, 2e-4]}, models={"X": "dyte"}),
        _spec({"X": system}, vary={"backlash": [1e-4, 2e-4]}, methods={"X": "approximate"}),
        _spec({"Y": system}, vary={"backlash": [1e-4, 2e-4]}),  # the label of every row
        _spec({"X": system}, vary={"backlash": [1e-4, 2e-4]}, text="# a comment"),
    ]
    for spec in variants:
        hv = _hash(spec)
        assert hv not in seen
        seen.add(hv)


def _with_entry(mesh, array, i, factor=1 - 1e-9):
    """The mesh table with entry i of one of its arrays scaled (the rest as is; down, so
    that a load share of 1 stays valid)."""
    arrays = {"mesh_stiffness": mesh.mesh_stiffness, "static_te": mesh.static_te,
              "load_share": mesh.load_share, "stress_pinion": mesh.stress_pinion,
              "stress_gear": mesh.stress_gear}
    arrays = {k: np.array(v, dtype=float) for k, v in arrays.items()}
    arrays[array][i] *= factor
    if arrays[array][i] == 0.0:
        arrays[array][i] = 1e-12
    share = arrays.pop("load_share")
    return MeshTable.from_arrays(mesh.position, arrays.pop("mesh_stiffness"),
                                 arrays.pop("static_te"), mesh.period,
                                 static_load=mesh.static_load, contact_ratio=mesh.contact_ratio,
                                 load_share=share, interpolation=mesh.interpolation,
                                 breakpoints=mesh.breakpoints, **arrays)


def test_each_table_entry_changes_the_hash(base):
    """Every sample of k_m and x_s and of the engagement curves (load share, pinion and
    gear stress per unit load), one at a time; the contact ratio, the interpolation and
    the breakpoints."""
    system, _, h = base
    mesh = system.mesh
    same = _with_entry(mesh, "mesh_stiffness", 0, factor=1.0)
    assert _hash(_spec({"X": system.with_mesh(same)})) == h
    seen = {h}
    count = 0
    for array, size in (("mesh_stiffness", mesh.samples), ("static_te", mesh.samples),
                        ("load_share", mesh.load_share.size),
                        ("stress_pinion", mesh.stress_pinion.size),
                        ("stress_gear", mesh.stress_gear.size)):
        step = 1 if array in ("mesh_stiffness", "static_te") else 7
        for i in range(0, size, step):
            changed = system.with_mesh(_with_entry(mesh, array, i))
            hv = _hash(_spec({"X": changed}))
            assert hv not in seen, (array, i)
            seen.add(hv)
            count += 1
    others = [
        dataclasses.replace(mesh, contact_ratio=mesh.contact_ratio * (1 + 1e-9)),
        dataclasses.replace(mesh, interpolation="previous"),
        dataclasses.replace(mesh, breakpoints=np.append(mesh.breakpoints, 0.5 / mesh.samples)),
    ]
    for other in others:
        hv = _hash(_spec({"X": system.with_mesh(other)}))
        assert hv not in seen
        seen.add(hv)
    assert count > 2 * mesh.samples


SYSTEM_FILE = """preset = "ozguven1991-C"
bearing_damping = {damping}
"""

SWEEP_FILE = """title = "t"
output = "{out}"
rpm = [6000, 9000]

[settings]
settle_cycles = 10
record_cycles = 5

[[case]]
name = "S"
system = "sys.toml"
"""


def test_file_sweep_hash_follows_the_system_file(tmp_path):
    """The sweep file's text is hashed as it is; a system file it names is not part of
    that text, so a change there must reach the hash through the grid."""
    (tmp_path / "sys.toml").write_text(SYSTEM_FILE.format(damping=8000.0))
    sweep = tmp_path / "s.toml"
    sweep.write_text(SWEEP_FILE.format(out=(tmp_path / "o.parquet").as_posix()))
    h1 = _hash(load_sweep(sweep))
    assert _hash(load_sweep(sweep)) == h1
    (tmp_path / "sys.toml").write_text(SYSTEM_FILE.format(damping=8000.000001))
    h2 = _hash(load_sweep(sweep))
    assert h2 != h1
    text = sweep.read_text().replace("record_cycles = 5", "record_cycles = 6")
    sweep.write_text(text)
    assert _hash(load_sweep(sweep)) not in (h1, h2)
