"""The gear system: a frozen, validated description in SI units (MODEL.md sections 1-4).

:class:`GearSystem` is built once per study. Its fields are the physical data of the
paper's model; derived quantities (static mesh load W0, equivalent mesh mass m_e, shaft
dampings from their ratio) are properties. Every construction validates: a violation
raises :class:`~dytem_fast.errors.ValidationError` naming the field, the value and the rule.

The *override names* (:data:`OVERRIDES`) are the keys users write in TOML files, in
sweep files' ``vary`` and in :meth:`GearSystem.replace`; some set two fields at once
(``bearing_stiffness`` sets both bearings).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from .errors import ValidationError
from .mesh.table import MeshTable
from .plausibility import check_system

# field -> (SI unit, rule) ; rules: "pos" > 0, "nonneg" >= 0, "int" integer >= 1
_FIELDS: dict[str, tuple[str, str]] = {
    "inertia_drive": ("kg*m**2", "pos"),
    "inertia_pinion": ("kg*m**2", "pos"),
    "inertia_gear": ("kg*m**2", "pos"),
    "inertia_load": ("kg*m**2", "pos"),
    "mass_pinion": ("kg", "pos"),
    "mass_gear": ("kg", "pos"),
    "base_radius_pinion": ("m", "pos"),
    "base_radius_gear": ("m", "pos"),
    "teeth_pinion": ("", "int"),
    "teeth_gear": ("", "int"),
    "shaft_stiffness_pinion": ("N*m/rad", "pos"),
    "shaft_stiffness_gear": ("N*m/rad", "pos"),
    "shaft_damping_ratio": ("", "nonneg"),
    "shaft_damping_pinion": ("N*m*s/rad", "nonneg?"),
    "shaft_damping_gear": ("N*m*s/rad", "nonneg?"),
    "bearing_stiffness_pinion": ("N/m", "pos"),
    "bearing_stiffness_gear": ("N/m", "pos"),
    "bearing_damping_pinion": ("N*s/m", "nonneg"),
    "bearing_damping_gear": ("N*s/m", "nonneg"),
    "mesh_damping_ratio": ("", "nonneg"),
    "mesh_damping": ("N*s/m", "nonneg?"),
    "backlash": ("m", "nonneg"),
    "drive_torque": ("N*m", "pos"),
    "load_torque": ("N*m", "pos?"),
}

#: field -> SI unit ("-" for a count or a ratio), for messages
FIELD_UNITS: dict[str, str] = {name: unit or "-" for name, (unit, _) in _FIELDS.items()}

#: Override names accepted by TOML files, ``vary`` and :meth:`GearSystem.replace`:
#: name -> (SI unit, fields it sets). ``mesh_stiffness`` rescales the mesh table to the
#: given time-mean stiffness.
OVERRIDES: dict[str, tuple[str, tuple[str, ...]]] = {
    name: (unit, (name,)) for name, (unit, _) in _FIELDS.items()
}
OVERRIDES.update({
    "bearing_stiffness": ("N/m", ("bearing_stiffness_pinion", "bearing_stiffness_gear")),
    "bearing_damping": ("N*s/m", ("bearing_damping_pinion", "bearing_damping_gear")),
    "shaft_stiffness": ("N*m/rad", ("shaft_stiffness_pinion", "shaft_stiffness_gear")),
    "mesh_stiffness": ("N/m", ()),
    "tip_relief": ("m", ()),
    "tip_relief_pinion": ("m", ()),
    "tip_relief_gear": ("m", ()),
})
_MESH_OVERRIDES = ("mesh_stiffness", "tip_relief", "tip_relief_pinion", "tip_relief_gear")


@dataclass(frozen=True, eq=False)
class GearSystem:
    """Gear pair, shafts, drive and load inertias and bearings, in SI units.

    Shaft dampings are ``2 zeta_t sqrt(k_t I_e)`` (MODEL.md eq. 17-20) unless given
    directly; the mesh damping is ``2 zeta sqrt(k_m m_e)`` (eq. 15) unless
    ``mesh_damping`` gives a constant (N s/m). ``load_torque`` defaults to the value that
    balances the drive, ``TD R2 / R1``; when given it must satisfy ``TD R2 = TL R1``
    within 1e-9 relative. The mesh table must hold the STE at W0 = TD/R1.
    """

    inertia_drive: float  # ID (kg m^2)
    inertia_pinion: float  # I1 (kg m^2)
    inertia_gear: float  # I2 (kg m^2)
    inertia_load: float  # IL (kg m^2)
    mass_pinion: float  # m1 (kg)
    mass_gear: float  # m2 (kg)
    base_radius_pinion: float  # R1 (m)
    base_radius_gear: float  # R2 (m)
    teeth_pinion: int  # z1
    teeth_gear: int  # z2
    shaft_stiffness_pinion: float  # kt1 (N m/rad)
    shaft_stiffness_gear: float  # kt2 (N m/rad)
    bearing_stiffness_pinion: float  # k1 (N/m)
    bearing_stiffness_gear: float  # k2 (N/m)
    bearing_damping_pinion: float  # c1 (N s/m)
    bearing_damping_gear: float  # c2 (N s/m)
    drive_torque: float  # TD (N m)
    mesh: MeshTable
    backlash: float = 0.0  # b (m)
    mesh_damping_ratio: float = 0.1  # zeta (-)
    shaft_damping_ratio: float = 0.005  # zeta_t (-)
    shaft_damping_pinion: float | None = None  # ct1 (N m s/rad), overrides the ratio
    shaft_damping_gear: float | None = None  # ct2 (N m s/rad), overrides the ratio
    mesh_damping: float | None = None  # constant c_m (N s/m), overrides the ratio
    load_torque: float | None = None  # TL (N m); None: TD R2/R1
    name: str = ""
    #: ISO 6336-1 options of the [iso] table (dytem_fast.iso6336.IsoOptions); None: defaults.
    #: They change no simulated result, only the kv_iso column of sweeps.
    iso: object | None = None

    def __post_init__(self):
        for fname, (unit, rule) in _FIELDS.items():
            val = getattr(self, fname)
            optional = rule.endswith("?")
            if optional and val is None:
                continue
            rule = rule.rstrip("?")
            if rule == "int":
                if isinstance(val, bool) or not isinstance(val, int) and not (
                        isinstance(val, float) and val.is_integer()):
                    raise ValidationError(fname, val, "must be a whole number >= 1")
                object.__setattr__(self, fname, int(val))
                val = int(val)
                if val < 1:
                    raise ValidationError(fname, val, "must be a whole number >= 1")
                continue
            if isinstance(val, bool) or not isinstance(val, (int, float)):
                raise ValidationError(fname, val, f"must be a number ({unit or '-'})")
            val = float(val)
            object.__setattr__(self, fname, val)
            if not math.isfinite(val):
                raise ValidationError(fname, val, "must be finite")
            if rule == "pos" and val <= 0:
                raise ValidationError(fname, val, f"must be > 0 ({unit or '-'})")
            if rule == "nonneg" and val < 0:
                raise ValidationError(fname, val, f"must be >= 0 ({unit or '-'})")
        if not isinstance(self.mesh, MeshTable):
            raise ValidationError("mesh", type(self.mesh).__name__, "must be a MeshTable")
        if self.load_torque is not None:
            lhs = self.drive_torque * self.base_radius_gear
            rhs = self.load_torque * self.base_radius_pinion
            if abs(lhs - rhs) > 1e-9 * max(abs(lhs), abs(rhs)):
                raise ValidationError("load_torque", self.load_torque,
                                      f"torque equilibrium TD*R2 = TL*R1 needs TL = "
                                      f"{self.drive_torque * self.base_radius_gear / self.base_radius_pinion:.10g} N*m "
                                      f"(within 1e-9 relative); omit load_torque to derive it")
        if abs(self.mesh.static_load - self.static_load) > 1e-9 * self.static_load:
            raise ValidationError("mesh", f"STE at {self.mesh.static_load:.10g} N",
                                  f"the mesh table must hold the STE at the static load "
                                  f"W0 = TD/R1 = {self.static_load:.10g} N")
        check_system(self, FIELD_UNITS)  # values far outside any gear drive (issue 15)

    # ------------------------------------------------------------------ derived
    @property
    def static_load(self) -> float:
        """W0 = TD / R1 (N)."""
        return self.drive_torque / self.base_radius_pinion

    @property
    def load_torque_value(self) -> float:
        """TL (N m): the given value or TD R2 / R1."""
        if self.load_torque is not None:
            return self.load_torque
        return self.drive_torque * self.base_radius_gear / self.base_radius_pinion

    @property
    def mesh_mass(self) -> float:
        """m_e = I1 I2 / (I1 R2^2 + I2 R1^2) (kg), MODEL.md eq. 16."""
        i1, i2 = self.inertia_pinion, self.inertia_gear
        r1, r2 = self.base_radius_pinion, self.base_radius_gear
        return i1 * i2 / (i1 * r2 * r2 + i2 * r1 * r1)

    @property
    def shaft_damping_values(self) -> tuple[float, float]:
        """(ct1, ct2) in N m s/rad: given, or 2 zeta_t sqrt(kt I_e) (MODEL.md section 4)."""
        ie1 = self.inertia_drive * self.inertia_pinion / (self.inertia_drive + self.inertia_pinion)
        ie2 = self.inertia_load * self.inertia_gear / (self.inertia_load + self.inertia_gear)
        ct1 = self.shaft_damping_pinion
        ct2 = self.shaft_damping_gear
        if ct1 is None:
            ct1 = 2 * self.shaft_damping_ratio * math.sqrt(self.shaft_stiffness_pinion * ie1)
        if ct2 is None:
            ct2 = 2 * self.shaft_damping_ratio * math.sqrt(self.shaft_stiffness_gear * ie2)
        return ct1, ct2

    def mesh_frequency(self, rpm: float) -> float:
        """Mesh frequency z1 n / 60 (Hz) at pinion speed ``rpm``."""
        return self.teeth_pinion * rpm / 60.0

    # -------------------------------------------------------------- variations
    def with_mesh(self, mesh: MeshTable) -> "GearSystem":
        """The same system with another mesh table (it must hold the STE at W0)."""
        return dataclasses.replace(self, mesh=mesh)

    def replace(self, **changes) -> "GearSystem":
        """A copy with fields or override names (:data:`OVERRIDES`) changed.

        Values are SI floats or unit strings (``"1.7e4 lbf*in/rad"``). A changed
        ``drive_torque`` rebuilds the mesh table at the new static load
        (:meth:`MeshTable.at_load`) and, if ``load_torque`` was given, keeps the drive
        balanced by scaling it too. ``tip_relief`` (both gears), ``tip_relief_pinion`` and
        ``tip_relief_gear`` (m) rebuild a geometry-based mesh with that linear tip relief
        (:func:`dytem_fast.mesh.build.with_tip_relief`); ``mesh_stiffness`` rescales the
        mesh to that time-mean stiffness (applied last).
        """
        from .units import to_si

        fields: dict = {}
        mesh_changes: dict = {}
        for key, value in changes.items():
            if key in ("mesh", "name", "iso"):
                fields[key] = value
                continue
            if key not in OVERRIDES:
                raise ValidationError(key, value, f"unknown parameter; known: {', '.join(sorted(OVERRIDES))}")
            unit, targets = OVERRIDES[key]
            if value is None and all(_FIELDS[t][1].endswith("?") for t in targets) and targets:
                si = None
            elif _FIELDS.get(key, ("", ""))[1] == "int":
                si = value
            else:
                si = to_si(value, unit, key)
            if key in _MESH_OVERRIDES:
                mesh_changes[key] = si
            for t in targets:
                fields[t] = si
        mesh = fields.pop("mesh", self.mesh)
        if not isinstance(mesh, MeshTable):
            raise ValidationError("mesh", type(mesh).__name__, "must be a MeshTable")
        if mesh is self.mesh:
            self._check_gear_defined(fields)
        relief = {g: mesh_changes.get(f"tip_relief_{g}", mesh_changes.get("tip_relief"))
                  for g in ("pinion", "gear")}
        if any(v is not None for v in relief.values()):
            from .mesh.build import with_tip_relief

            mesh = with_tip_relief(mesh, **relief)
        if "mesh_stiffness" in mesh_changes:
            mesh = mesh.scaled(mesh_changes["mesh_stiffness"])
        new_td = fields.get("drive_torque", self.drive_torque)
        new_r1 = fields.get("base_radius_pinion", self.base_radius_pinion)
        if "drive_torque" in fields and self.load_torque is not None and "load_torque" not in fields:
            fields["load_torque"] = self.load_torque * new_td / self.drive_torque
        if isinstance(new_td, float) and isinstance(new_r1, float) and new_td > 0 and new_r1 > 0:
            if not math.isclose(new_td / new_r1, mesh.static_load, rel_tol=1e-12):
                mesh = mesh.at_load(new_td / new_r1)
        return dataclasses.replace(self, mesh=mesh, **fields)

    def _check_gear_defined(self, fields: dict) -> None:
        """Teeth and base radii of a system built from its gears ([gears]: equal to the
        pair's) stay the pair's: a changed value would disagree with the mesh. (The presets,
        whose base radius is the paper's 47 mm beside the pair's 46.985 mm, are not built
        from their gears this way and keep accepting changes.)"""
        rebuild = self.mesh.rebuild
        if rebuild is None or rebuild.name != "from_geometry":
            return
        pair = rebuild.options["pair"]
        own = {"teeth_pinion": pair.z1, "teeth_gear": pair.z2,
               "base_radius_pinion": pair.gear(1).base_radius, "base_radius_gear": pair.gear(2).base_radius}
        if not all(math.isclose(getattr(self, k), v, rel_tol=1e-9) for k, v in own.items()):
            return
        for key, value in fields.items():
            numeric = isinstance(value, (int, float)) and not isinstance(value, bool)
            if key in own and numeric and not math.isclose(value, own[key], rel_tol=1e-9):
                raise ValidationError(key, value, f"disagrees with the gears of the mesh, which give {own[key]:.10g}; "
                                                  "change the [gears] table instead")

    def describe(self) -> dict[str, tuple[float, str]]:
        """Every field and derived value with its unit, for printing and file metadata."""
        out: dict[str, tuple[float, str]] = {}
        for fname, (unit, _) in _FIELDS.items():
            val = getattr(self, fname)
            if val is not None:
                out[fname] = (val, unit or "-")
        out["load_torque_value"] = (self.load_torque_value, "N*m")
        out["static_load"] = (self.static_load, "N")
        out["mesh_mass"] = (self.mesh_mass, "kg")
        out["mean_mesh_stiffness"] = (self.mesh.mean_stiffness, "N/m")
        ct1, ct2 = self.shaft_damping_values
        out["shaft_damping_pinion_value"] = (ct1, "N*m*s/rad")
        out["shaft_damping_gear_value"] = (ct2, "N*m*s/rad")
        return out


def field_unit(name: str) -> str:
    """SI unit of a field or override name ("" for dimensionless)."""
    if name in OVERRIDES:
        return OVERRIDES[name][0]
    raise ValidationError(name, None, "unknown parameter")
