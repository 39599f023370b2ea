"""Physical plausibility of a gear system: values that are legal numbers but no spur-gear
drive has.

:func:`check_system` runs at the end of :class:`~dytem_fast.system.GearSystem`'s own
validation. A value far outside any gear drive (a typing slip, a unit mix-up: a bare
SI number is metres, so ``backlash = 0.1`` is 100 mm) is a
:class:`~dytem_fast.errors.ValidationError`; a value that is possible but unusual is a
:class:`PlausibilityWarning` (the CLI prints ``warning: ...``).

The bounds are deliberately wide: they catch errors of orders of magnitude, not
designs. Where they come from:

* tooth numbers: spur gears are cut from about 6 teeth (pinions below ~12-17 teeth are
  undercut without profile shift, ISO 21771 / Niemann-Winter, Maschinenelemente II,
  §21) up to a few hundred; above 1000 the mesh frequency of any real speed is beyond
  the model (a rigid-tooth, six-degree-of-freedom model of the first mesh modes);
* tip relief: amounts are of the order of the tooth deflection, 5-50 um at modules of
  2-10 mm (ISO/TR 6336-30 examples; Niemann-Winter §22.1.5), i.e. around 0.005 module;
  a relief of a tenth of the module removes most of the active flank;
* backlash: tens of micrometres to about a millimetre (DIN 3967 / ISO 21771 tolerance
  classes): 0.1 % of the centre distance is already generous;
* bearings, shafts: rolling-bearing radial stiffnesses are 1e7-1e10 N/m, housings
  soften them (the paper's systems C-E: 8.8e6-8.8e8 N/m); torsional shaft stiffnesses
  of gear drives span a few hundred to 1e8 N m/rad; damping ratios above 1 are
  overdamped.
"""

from __future__ import annotations

import math
import warnings

from .errors import ValidationError


class PlausibilityWarning(UserWarning):
    """A legal but unusual value (printed as ``warning: ...`` by the CLI)."""


#: field -> (error below, error above): far outside any gear drive (SI units)
HARD_BOUNDS = {
    "teeth_pinion": (5, 1000),
    "teeth_gear": (5, 5000),
    "base_radius_pinion": (1e-4, 10.0),
    "base_radius_gear": (1e-4, 50.0),
    "bearing_stiffness_pinion": (1e3, 1e15),
    "bearing_stiffness_gear": (1e3, 1e15),
    "shaft_stiffness_pinion": (1e-2, 1e12),
    "shaft_stiffness_gear": (1e-2, 1e12),
    "mass_pinion": (1e-5, 1e6),
    "mass_gear": (1e-5, 1e6),
    "shaft_damping_ratio": (0.0, 10.0),
    "mesh_damping_ratio": (0.0, 10.0),
}
#: field -> (warn below, warn above): possible, but worth a second look
SOFT_BOUNDS = {
    "teeth_pinion": (6, 300),
    "bearing_stiffness_pinion": (1e5, 1e13),  # the paper's "rigid" bearings (A, B): 3.5e12
    "bearing_stiffness_gear": (1e5, 1e13),
    "shaft_damping_ratio": (0.0, 1.0),
    "mesh_damping_ratio": (0.0, 1.0),
}
#: tip relief: error above this share of the module, warning above the second
TIP_RELIEF_MODULE_ERROR, TIP_RELIEF_MODULE_WARN = 0.1, 0.03
#: backlash: error above this share of the centre distance, warning above the second
BACKLASH_CENTRE_ERROR, BACKLASH_CENTRE_WARN = 0.1, 0.01


def check_system(system) -> None:
    """Raise for a value far outside any gear drive, warn for an unusual one."""
    for name, (lo, hi) in HARD_BOUNDS.items():
        val = getattr(system, name)
        if val is not None and not lo <= val <= hi:
            raise ValidationError(name, val, f"outside any spur-gear drive (allowed: {lo:g} to "
                                  f"{hi:g} {_unit(name)}; a bare number is SI: check the unit)")
    for name, (lo, hi) in SOFT_BOUNDS.items():
        val = getattr(system, name)
        if val is not None and not lo <= val <= hi:
            _warn(f"{name} = {val:g}: unusual for a spur-gear drive (usual: {lo:g} to {hi:g} {_unit(name)})")
    centre = centre_distance(system)
    b = system.backlash
    if b > BACKLASH_CENTRE_ERROR * centre:
        raise ValidationError("backlash", b, f"more than {BACKLASH_CENTRE_ERROR:g} of the centre "
                              f"distance ({centre:.4g} m); a bare number is metres: "
                              "give a unit, e.g. \"0.1 mm\"")
    if b > BACKLASH_CENTRE_WARN * centre:
        _warn(f"backlash = {b:g} m is more than {BACKLASH_CENTRE_WARN:g} of the centre distance "
              f"({centre:.4g} m); a bare number is metres (\"0.1 mm\" for millimetres)")
    _check_modifications(system)


def centre_distance(system) -> float:
    """The centre distance (m): from the gear geometry where the mesh has one, else from
    the base radii at a 20 degree working pressure angle (ISO 53 standard profile)."""
    pair = _pair(system)
    if pair is not None and getattr(pair, "centre_distance", None):
        return float(pair.centre_distance)
    return (system.base_radius_pinion + system.base_radius_gear) / math.cos(math.radians(20.0))


def _pair(system):
    rebuild = getattr(system.mesh, "rebuild", None)
    if rebuild and rebuild[0] == "from_geometry" and isinstance(rebuild[1], dict):
        return rebuild[1].get("pair")
    return None


def _check_modifications(system) -> None:
    """Tip relief amounts against the module (the tooth height is about 2.25 modules)."""
    pair = _pair(system)
    mods = system.mesh.rebuild[1].get("modifications") if pair is not None else None
    if pair is None or mods is None:
        return
    module = float(pair.module)
    for gear in ("pinion", "gear"):
        relief = getattr(mods, gear, None) if not isinstance(mods, dict) else mods.get(gear)
        amount = getattr(relief, "amount", None)
        if amount is None:
            continue
        if amount > TIP_RELIEF_MODULE_ERROR * module:
            raise ValidationError(f"tip_relief_{gear}", amount, f"more than {TIP_RELIEF_MODULE_ERROR:g} "
                                  f"of the module ({module:.4g} m; the tooth is about 2.25 modules "
                                  "high, reliefs are of the order of 0.005 module); a bare number "
                                  "is metres: give a unit, e.g. \"10 um\"")
        if amount > TIP_RELIEF_MODULE_WARN * module:
            _warn(f"tip_relief_{gear} = {amount:g} m is more than {TIP_RELIEF_MODULE_WARN:g} of the "
                  f"module ({module:.4g} m): an unusually long relief")


def _unit(name: str) -> str:
    from .system import _FIELDS

    return _FIELDS[name][0] or "-"


def _warn(message: str) -> None:
    warnings.warn(message, PlausibilityWarning, stacklevel=3)
