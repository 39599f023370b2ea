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
* root relief (linear or parabolic, as tip relief of either shape): the same bounds
  as tip relief;
* manufacturing errors (``[gears.errors]``): warnings above the tolerances of the
  coarsest flank class of ISO 1328-1:2013 (class A = 11; d and m in mm, values in um):
  single pitch f_pT = (0.001 d + 0.4 m + 5) sqrt(2)^(A-5), profile slope
  f_HaT = (0.4 m + 0.001 d + 4) sqrt(2)^(A-5), runout F_rT = 0.9 F_pT with the total
  pitch F_pT = (0.002 d + 0.55 sqrt(d) + 0.7 m + 12) sqrt(2)^(A-5); errors above a
  tenth of the module (pitch, profile slope), and a runout above the bottom clearance of
  the ISO 53 basic rack, 0.25 module (the eccentric tooth tips would hit the mating
  root), are errors;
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
#: root relief: the same shares of the module as tip relief
ROOT_RELIEF_MODULE_ERROR, ROOT_RELIEF_MODULE_WARN = TIP_RELIEF_MODULE_ERROR, TIP_RELIEF_MODULE_WARN
#: pitch errors and profile slope: error above this share of the module
ERROR_MODULE_ERROR = 0.1
#: runout: error above the bottom clearance of the ISO 53 basic rack (0.25 module)
RUNOUT_MODULE_ERROR = 0.25
#: ISO 1328-1:2013 flank tolerance class above which a manufacturing error warns
ISO1328_COARSEST_CLASS = 11
#: backlash: error above this share of the centre distance, warning above the second
BACKLASH_CENTRE_ERROR, BACKLASH_CENTRE_WARN = 0.1, 0.01


def check_system(system, units: dict[str, str]) -> None:
    """Raise for a value far outside any gear drive, warn for an unusual one; ``units``
    (field -> SI unit) names the unit in the messages (the system passes its own: this
    module sits below :mod:`.system`)."""
    for name, (lo, hi) in HARD_BOUNDS.items():
        val = getattr(system, name)
        if val is not None and not lo <= val <= hi:
            raise ValidationError(name, val, f"outside any spur-gear drive (allowed: {lo:g} to "
                                  f"{hi:g} {units[name]}; a bare number is SI: check the unit)")
    for name, (lo, hi) in SOFT_BOUNDS.items():
        val = getattr(system, name)
        if val is not None and not lo <= val <= hi:
            _warn(f"{name} = {val:g}: unusual for a spur-gear drive (usual: {lo:g} to {hi:g} {units[name]})")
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
    if rebuild is not None and rebuild.name == "from_geometry":
        return rebuild.options.get("pair")
    return None


def _check_modifications(system) -> None:
    """Tip and root relief amounts against the module (the tooth height is about 2.25
    modules), then the manufacturing errors (:func:`_check_errors`)."""
    pair = _pair(system)
    if pair is None:
        return
    _check_errors(system.mesh.rebuild.options.get("errors"), pair)
    mods = system.mesh.rebuild.options.get("modifications")
    if mods is None:
        return
    module = float(pair.module)
    for gear in ("pinion", "gear"):
        amount = getattr(getattr(mods, f"{gear}_root", None), "amount", None)
        if amount is None:
            continue
        key = f"modifications.{gear}_root.amount"
        if amount > ROOT_RELIEF_MODULE_ERROR * module:
            raise ValidationError(key, amount, f"more than {ROOT_RELIEF_MODULE_ERROR:g} of the module "
                                  f"({module:.4g} m; the tooth is about 2.25 modules high, reliefs are "
                                  "of the order of 0.005 module); a bare number is metres: give a "
                                  "unit, e.g. \"10 um\"")
        if amount > ROOT_RELIEF_MODULE_WARN * module:
            _warn(f"{key} = {amount:g} m is more than {ROOT_RELIEF_MODULE_WARN:g} of the module "
                  f"({module:.4g} m): an unusually long relief")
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


def iso1328_tolerances(module: float, diameter: float, grade: int = ISO1328_COARSEST_CLASS) -> dict:
    """ISO 1328-1:2013 flank tolerances (m) of one gear of ``module`` and reference
    ``diameter`` (m) in tolerance class ``grade``: single pitch ``f_p``, profile slope
    ``f_Ha``, total pitch ``F_p`` and runout ``F_r`` (= 0.9 F_p)."""
    m, d = module * 1e3, diameter * 1e3
    step = math.sqrt(2.0) ** (grade - 5)
    f_p = (0.001 * d + 0.4 * m + 5.0) * step
    f_ha = (0.4 * m + 0.001 * d + 4.0) * step
    big_f_p = (0.002 * d + 0.55 * math.sqrt(d) + 0.7 * m + 12.0) * step
    return {"f_p": f_p * 1e-6, "f_Ha": f_ha * 1e-6, "F_p": big_f_p * 1e-6, "F_r": 0.9 * big_f_p * 1e-6}


def _check_errors(errors, pair) -> None:
    """Pitch errors, runout and profile slope of each gear against its module (errors)
    and the coarsest ISO 1328-1 class (warnings); keys as in ``[gears.errors]``."""
    if errors is None:
        return
    module = float(pair.module)
    for i, z in ((1, pair.z1), (2, pair.z2)):
        tol = iso1328_tolerances(module, module * z)
        checks = ((f"pitch_error{i}", max((abs(e) for e in getattr(errors, f"pitch_error{i}")), default=0.0),
                   ERROR_MODULE_ERROR, tol["f_p"], "single pitch"),
                  (f"profile_slope{i}", abs(getattr(errors, f"profile_slope{i}")),
                   ERROR_MODULE_ERROR, tol["f_Ha"], "profile slope"),
                  (f"runout{i}", getattr(errors, f"runout{i}"), RUNOUT_MODULE_ERROR, tol["F_r"], "runout"))
        for name, value, share, tolerance, what in checks:
            key = f"errors.{name}"
            if value > share * module:
                raise ValidationError(key, value, f"largest magnitude {value:g} m is more than {share:g} of "
                                      f"the module ({module:.4g} m): no gear is made so; a bare number "
                                      "is metres: give a unit, e.g. \"10 um\"")
            if value > tolerance:
                _warn(f"{key}: {value:g} m is above the ISO 1328-1 {what} tolerance of the coarsest "
                      f"class {ISO1328_COARSEST_CLASS} ({tolerance:.3g} m for gear {i})")


def _warn(message: str) -> None:
    warnings.warn(message, PlausibilityWarning, stacklevel=3)
