"""System files: TOML -> :class:`~dytem_fast.system.GearSystem` (and a gear file's mesh).

A system file starts from a preset and overrides its parameters, its mesh excitation and
its ISO 6336 options (the format: :mod:`dytem_fast.config`, which re-exports every public
name here). Plain numbers are SI; strings carry units. Imports no numba.
"""

from __future__ import annotations

import math
import tomllib
from pathlib import Path

from .errors import ValidationError
from .units import to_si

#: the kinds of a [mesh] table
MESH_KINDS = ("rectangular", "sinusoid", "file", "geometry")


def read_toml(path: str | Path) -> tuple[dict, str]:
    path = Path(path)
    if "\0" in str(path):
        raise ValidationError("file", str(path), "a path cannot hold a NUL character")
    if not path.is_file():
        raise ValidationError("file", str(path), "file not found")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValidationError("file", str(path), f"is not UTF-8 text (byte {exc.start}); TOML files "
                                                 "are UTF-8") from None
    except OSError as exc:
        raise ValidationError("file", str(path), f"cannot be read ({exc.strerror})") from None
    try:
        return tomllib.loads(text), text
    except tomllib.TOMLDecodeError as exc:
        raise ValidationError("file", str(path), f"is not valid TOML ({exc})") from None


# ------------------------------------------------------------------------ systems
#: top-level keys of a system file besides the override names (system.OVERRIDES)
SYSTEM_TABLES = ("preset", "name", "mesh", "gears", "iso")
#: GearSystem fields that a [gears] table defines (given again, they must be equal)
GEAR_DEFINED = ("teeth_pinion", "teeth_gear", "base_radius_pinion", "base_radius_gear")


def system_from_mapping(data: dict, base_dir: Path | None = None, where: str = ""):
    """A GearSystem from a parsed system mapping (see the module docstring).

    Precedence: the preset, then what ``[gears]`` defines (teeth and base radii; the
    gear inertias and masses where densities are given), then the keys of the file. Teeth
    and base radii given again must equal the gears' (the error names both values);
    the inertias and masses of the file win over the gear bodies. The mesh is computed at
    W0 = drive_torque / base_radius_pinion of the system actually built.
    """
    from .presets import preset
    from .system import _MESH_OVERRIDES, OVERRIDES

    data = dict(data)
    pre = data.pop("preset", None)
    name = data.pop("name", None)
    mesh_spec = data.pop("mesh", None)
    gears_spec = data.pop("gears", None)
    iso_spec = data.pop("iso", None)
    for key in data:
        if key not in OVERRIDES:
            raise ValidationError(f"{where}{key}", data[key],
                                  f"unknown key; known: {', '.join(SYSTEM_TABLES)}, {', '.join(sorted(OVERRIDES))}")
    _check_ratios_have_effect(data, where)
    check_both_and_one_agree(data, where)
    mesh_changes = {k: data.pop(k) for k in _MESH_OVERRIDES if k in data}
    base = None
    if pre is not None:
        if not isinstance(pre, str):
            raise ValidationError(f"{where}preset", pre, "must be a preset name such as 'ozguven1991-C'")
        base = preset(pre)
    if base is not None and mesh_spec is None and gears_spec is None:
        # a preset with overrides (its mesh rebuilt by replace() where the load changes)
        changes = {**data, **mesh_changes}
        system = base.replace(**changes) if changes else base
    else:
        system = _system_from_parts(base, data, mesh_spec, gears_spec, mesh_changes, base_dir, where)
    if iso_spec is not None or system.iso is not None:
        system = _with_iso(system, iso_spec, where)
    if name is not None:
        system = system.replace(name=str(name))
    return system


def _system_from_parts(base, data: dict, mesh_spec, gears_spec, mesh_changes: dict, base_dir, where: str):
    """A system from a preset (or None), its file's keys and its [mesh] / [gears] tables."""
    from .mesh.build import geometry_from_mapping
    from .system import _FIELDS, OVERRIDES, GearSystem

    gear = geometry_from_mapping(gears_spec) if gears_spec is not None else None
    if gear is not None and isinstance(mesh_spec, dict) and mesh_spec.get("kind", "geometry") != "geometry":
        raise ValidationError(f"{where}gears", "[gears]",
                              f"has no effect with mesh.kind = {mesh_spec['kind']!r} (the mesh is not computed "
                              "from the gears); remove it, or the [mesh] table")
    values: dict = {}
    if base is not None:
        values = {f: getattr(base, f) for f in _FIELDS}
        values["name"] = base.name
    explicit: dict = {}
    for key, val in data.items():
        unit, targets = OVERRIDES[key]
        for t in targets:
            explicit[t] = val if _FIELDS[t][1] == "int" else to_si(val, unit, f"{where}{key}")
    if gear is not None:
        derived = gear_system_fields(gear)
        for key in GEAR_DEFINED + ("backlash",):
            if key in explicit and key in derived and not _same(explicit[key], derived[key]):
                raise ValidationError(f"{where}{key}", explicit[key],
                                      f"disagrees with [gears], which gives {derived[key]:.10g}"
                                      f"{'' if key.startswith('teeth') else ' m'}; give it once (leave it out)")
        values.update(derived)
    values.update(explicit)
    if base is None:
        required = [f for f, (_, rule) in _FIELDS.items() if not rule.endswith("?")
                    and f not in ("shaft_damping_ratio", "mesh_damping_ratio", "backlash")]
        missing = [f for f in required if f not in values]
        if missing:
            hint = "" if gear is not None else " (a [gears] table gives teeth and base radii)"
            raise ValidationError(f"{where}{missing[0]}", None,
                                  f"missing (no preset given); also needed: {', '.join(missing[1:]) or '-'}{hint}")
        if mesh_spec is None and gear is None:
            raise ValidationError(f"{where}mesh", None, "missing: a [mesh] table (or a preset) is needed")
    w0 = values["drive_torque"] / values["base_radius_pinion"]
    values["mesh"] = _mesh_from_mapping(mesh_spec, gear, w0, base_dir, where)
    system = GearSystem(**values)
    if gear is not None and gear.modifications is not None:
        _check_relief_once(mesh_changes, gear.modifications, where)
    if mesh_changes:
        system = system.replace(**mesh_changes)
    web = _blank_factor(gear) if gear is not None else None
    if web is not None:
        from .iso6336 import IsoOptions

        system = system.replace(iso=IsoOptions(C_R=web))
    return system


def _check_ratios_have_effect(data: dict, where: str) -> None:
    """A damping ratio given beside the constant dampings that replace it does nothing."""
    shafts = {"shaft_damping_pinion", "shaft_damping_gear"}
    if "shaft_damping_ratio" in data and shafts <= set(data):
        raise ValidationError(f"{where}shaft_damping_ratio", data["shaft_damping_ratio"],
                              "has no effect: shaft_damping_pinion and shaft_damping_gear are both given")
    if "mesh_damping_ratio" in data and "mesh_damping" in data:
        raise ValidationError(f"{where}mesh_damping_ratio", data["mesh_damping_ratio"],
                              "has no effect: mesh_damping (a constant c_m) is given")


#: keys that set both gears -> the keys that set one of them
_BOTH_KEYS = {"bearing_stiffness": ("bearing_stiffness_pinion", "bearing_stiffness_gear"),
              "bearing_damping": ("bearing_damping_pinion", "bearing_damping_gear"),
              "shaft_stiffness": ("shaft_stiffness_pinion", "shaft_stiffness_gear"),
              "tip_relief": ("tip_relief_pinion", "tip_relief_gear")}


def check_both_and_one_agree(data: dict, where: str) -> None:
    """A key for both gears (``shaft_stiffness``) beside one for one gear
    (``shaft_stiffness_gear``) must give the same value: otherwise one of them would be
    dropped without a word."""
    from .system import OVERRIDES

    for both, ones in _BOTH_KEYS.items():
        if both not in data:
            continue
        unit = OVERRIDES[both][0]
        value = to_si(data[both], unit, f"{where}{both}")
        for one in ones:
            if one in data and not _same(to_si(data[one], unit, f"{where}{one}"), value):
                raise ValidationError(f"{where}{one}", data[one],
                                      f"disagrees with {both} = {data[both]!r}, which sets both gears; "
                                      "give each value once")


def _same(a: float, b: float) -> bool:
    """Equal within 1e-9 relative: a value typed again from the same drawing."""
    return math.isclose(float(a), float(b), rel_tol=1e-9, abs_tol=0.0)


def gear_system_fields(gear) -> dict:
    """The GearSystem fields that a validated [gears] table (mesh.build.GearSpec) defines:
    teeth, base radii, the inertias and masses of the gears that have a body, and the
    backlash b of the model (along the line of action) where the table sets it."""
    pair = gear.pair
    out = {"teeth_pinion": pair.z1, "teeth_gear": pair.z2,
           "base_radius_pinion": pair.gear(1).base_radius, "base_radius_gear": pair.gear(2).base_radius}
    if gear.backlash_given:
        out["backlash"] = gear.normal_backlash
    for i, which in ((1, "pinion"), (2, "gear")):
        body = gear.bodies[i - 1]
        if body is not None:
            out[f"mass_{which}"], out[f"inertia_{which}"] = body.mass_inertia(pair, i)
    return out


def _blank_factor(gear) -> float | None:
    """ISO 6336-1 C_R of the pair's bodies: the smaller of the two gears' (None: solid blanks)."""
    from .iso6336 import blank_factor

    pair, factors = gear.pair, []
    for i, body in enumerate(gear.bodies, start=1):
        if body is not None and body.web_thickness is not None:
            factors.append(blank_factor(body.web_thickness, pair.face_width, body.rim_thickness(pair, i),
                                        pair.module))
    return min(factors) if factors else None


def _check_relief_once(mesh_changes: dict, mods, where: str) -> None:
    """A tip relief given both as a key (tip_relief, tip_relief_pinion, ...) and in
    [gears.modifications] must be the same amount."""
    for gear_name in ("pinion", "gear"):
        relief = getattr(mods, gear_name)
        for key in (f"tip_relief_{gear_name}", "tip_relief"):
            if key in mesh_changes and relief is not None:
                amount = to_si(mesh_changes[key], "m", f"{where}{key}")
                if not _same(amount, relief.amount):
                    raise ValidationError(f"{where}{key}", mesh_changes[key],
                                          f"disagrees with gears.modifications.{gear_name}.amount = "
                                          f"{relief.amount:.6g} m; give the tip relief once")


def _with_iso(system, iso_spec, where: str):
    """The system with its [iso] options (ISO 6336-1 view; needs a geometry-based mesh)."""
    from .iso6336 import IsoOptions

    if iso_spec is None:
        return system
    rebuild = system.mesh.rebuild
    if rebuild is None or rebuild.name != "from_geometry":
        raise ValidationError(f"{where}iso", "[iso]", "has no effect: the ISO 6336-1 view needs a mesh computed "
                                                     "from gear geometry ([gears])")
    opts = IsoOptions.from_mapping(iso_spec, where)
    if opts.C_R is None and system.iso is not None and system.iso.C_R is not None:
        import dataclasses

        opts = dataclasses.replace(opts, C_R=system.iso.C_R)
    return system.replace(iso=opts)


def _mesh_from_mapping(spec, gears, static_load: float, base_dir, where: str):
    """The mesh table of a [mesh] spec, or of the validated gears (mesh.build.GearSpec)."""
    from .mesh.table import MeshTable

    if spec is None:
        spec = {"kind": "geometry"}
    if not isinstance(spec, dict):
        raise ValidationError(f"{where}mesh", spec, "must be a table")
    spec = dict(spec)
    kind = spec.pop("kind", "geometry" if gears is not None else None)
    if kind not in MESH_KINDS:
        raise ValidationError(f"{where}mesh.kind", kind, f"must be one of {', '.join(MESH_KINDS)}")
    units = {"mean_stiffness": "N/m", "te_amplitude": "m", "te_phase": "rad",
             "contact_ratio": "", "stiffness_ratio": "", "stiffness_amplitude": "",
             "stress_pinion": "Pa/N", "stress_gear": "Pa/N", "samples": ""}
    allowed = {"rectangular": ("mean_stiffness", "contact_ratio", "stiffness_ratio", "stress_pinion", "stress_gear"),
               "sinusoid": ("mean_stiffness", "stiffness_amplitude", "te_amplitude", "te_phase",
                            "contact_ratio", "samples"),
               "file": ("path", "contact_ratio", "interpolation"),
               "geometry": ()}[kind]
    for key in spec:
        if key not in allowed:
            raise ValidationError(f"{where}mesh.{key}", spec[key],
                                  f"unknown key for kind = '{kind}'; known: {', '.join(allowed) or '-'}")
    if kind == "file":
        if "path" not in spec:
            raise ValidationError(f"{where}mesh.path", None, "missing: the table file to read")
        if not isinstance(spec["path"], str) or not spec["path"].strip():
            raise ValidationError(f"{where}mesh.path", spec["path"], "must be the path of a .csv or .parquet table")
        p = Path(spec["path"])
        if base_dir is not None and not p.is_absolute():
            p = base_dir / p
        try:
            table = MeshTable.read(p, contact_ratio=spec.get("contact_ratio"),
                                   interpolation=spec.get("interpolation"))
        except ValidationError as exc:
            if exc.key != "mesh_file":
                raise
            raise ValidationError(f"{where}mesh.path", spec["path"], exc.rule) from None
        except Exception as exc:  # a damaged file: pyarrow, pandas and OS errors
            raise ValidationError(f"{where}mesh.path", spec["path"],
                                  f"is not a readable mesh table ({type(exc).__name__}: {exc})") from None
        return table.at_load(static_load) if table.rebuild else _require_load(table, static_load, where)
    if kind == "geometry":
        if gears is None:
            raise ValidationError(f"{where}gears", None, "missing: mesh kind 'geometry' needs a [gears] table")
        return gears.table(static_load)
    kw = {}
    for key, val in spec.items():
        if key == "samples":
            if isinstance(val, bool) or not isinstance(val, int) or not 8 <= val <= 1_000_000:
                raise ValidationError(f"{where}mesh.samples", val, "must be a whole number from 8 to 1e6")
            kw[key] = val
            continue
        kw[key] = to_si(val, units[key], f"{where}mesh.{key}")
    for key in ("mean_stiffness", "contact_ratio") if kind == "rectangular" else ("mean_stiffness",):
        if key not in kw:
            raise ValidationError(f"{where}mesh.{key}", None, f"missing (needed for kind = '{kind}')")
    return getattr(MeshTable, kind)(static_load=static_load, **kw)


def _require_load(table, static_load, where):
    if not math.isclose(table.static_load, static_load, rel_tol=1e-9):
        raise ValidationError(f"{where}mesh.path", table.source,
                              f"the table holds the STE at {table.static_load:g} N but the system's "
                              f"static load TD/R1 is {static_load:g} N")
    return table


def load_system(spec: str | Path, base_dir: Path | None = None, key: str = "system"):
    """A GearSystem from a preset name (``ozguven1991-A``) or a system TOML file
    (relative paths from ``base_dir``); errors name ``key``."""
    from .presets import NAMES, RECTANGULAR_NAMES, preset

    s = str(spec)
    if s in NAMES or s in RECTANGULAR_NAMES:
        return preset(s)
    path = Path(s)
    if path.suffix != ".toml":
        raise ValidationError(key, s, f"must be a preset ({', '.join(NAMES)}, or one of them "
                                      f"with '-rectangular') or a .toml file")
    if base_dir is not None and not path.is_absolute():
        path = base_dir / path
    data, _ = read_toml(path)
    from .system import OVERRIDES

    if not set(data) & ({"preset", "name", "mesh", "gears"} | set(OVERRIDES)):
        # say nothing of its content: the path may name any TOML file
        raise ValidationError(key, s, "is not a system file (none of its keys is a system key "
                                      "such as preset, mesh or bearing_stiffness)")
    return system_from_mapping(data, path.parent)


def load_mesh(spec: str | Path):
    """The mesh table of a preset, system file or gear file (see :func:`load_mesh_and_system`)."""
    return load_mesh_and_system(spec)[0]


def load_mesh_and_system(spec: str | Path):
    """(mesh table, system) of a preset or system file, or (mesh table, None) of a gear
    file: a TOML file with a ``[gears]`` table (modifications and errors nested in it, see
    :func:`dytem_fast.mesh.build.geometry_from_mapping`) and ``static_load`` (N)."""
    s = str(spec)
    if not s.endswith(".toml"):
        system = load_system(s)
        return system.mesh, system
    data, _ = read_toml(s)
    if "gears" in data and set(data) <= {"gears", "static_load"}:
        from .mesh.build import geometry_from_mapping

        if "static_load" not in data:
            raise ValidationError("static_load", None, "missing: the load W0 (N) at which to compute the STE")
        w0 = to_si(data["static_load"], "N", "static_load")
        if w0 <= 0:
            raise ValidationError("static_load", data["static_load"], "must be > 0 (N)")
        return geometry_from_mapping(data["gears"]).table(w0), None
    system = system_from_mapping(data, Path(s).parent)
    return system.mesh, system
