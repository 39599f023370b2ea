"""Involute spur-gear pair geometry: the input of the mesh-table builder.

Everything is SI inside: lengths in m, angles in rad, moduli in Pa. Index 1 is the
pinion (the driver), index 2 the gear. Each gear's tooth (rack-generated involute,
trochoidal fillet, tip rounding) is a :class:`~.tooth.ToothGeometry`; this module holds
the pair: centre distance, tooth thicknesses and backlash, the checks that the two
teeth mesh, and the path of contact.

Path of contact (ISO 21771:2007): positions ``g`` along the line of action,
measured from T1 (where the line of action touches the pinion base circle) towards T2.
Contact starts at A (gear tip, pinion start of active profile) and ends at E (pinion
tip); B = E - p_b and D = A + p_b bound the single-contact zone; C is the pitch point.
A tip edge rounding of radius ``rho_a`` ends the involute at the tangent point of the
rounding, below the tip circle; contact on the rounding itself (off the line of action)
is neglected, so the effective tip radius ``r_a,eff`` sets A, E and the contact ratio.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from functools import cached_property

import numpy as np

from ..errors import ValidationError
from ..units import to_si
from .tooth import ToothGeometry, inv, inv_inverse


# ------------------------------------------------------------------------------ the pair
_DEG = math.pi / 180.0

#: unit of each GearPair field, for from_mapping and summary ("" = dimensionless)
FIELD_UNITS = {
    "z1": "", "z2": "", "module": "m", "pressure_angle": "rad", "face_width": "m",
    "profile_shift1": "", "profile_shift2": "", "addendum_coefficient": "",
    "dedendum_coefficient": "", "rack_tip_radius_coefficient": "",
    "tip_diameter1": "m", "tip_diameter2": "m", "root_diameter1": "m", "root_diameter2": "m",
    "tip_rounding1": "m", "tip_rounding2": "m", "centre_distance": "m",
    "tooth_thickness1": "m", "tooth_thickness2": "m", "backlash": "m",
    "youngs_modulus1": "Pa", "youngs_modulus2": "Pa", "poisson1": "", "poisson2": "",
    "bore_diameter1": "m", "bore_diameter2": "m",
}


@dataclass(frozen=True)
class PathOfContact:
    """Points on the line of action, as distances g from T1 (m), and the length T1T2."""

    t1t2: float  # (m) a sin(alpha_w)
    A: float  # start of contact (pinion start of active profile)
    B: float  # lowest point of single-tooth contact on the pinion
    C: float  # pitch point
    D: float  # highest point of single-tooth contact on the pinion
    E: float  # end of contact (pinion end of active profile)


@dataclass(frozen=True)
class GearPair:
    """An involute spur gear pair (SI units; index 1 = pinion/driver, 2 = gear).

    Optional fields left ``None`` are derived on construction (and stored, so the object
    is complete afterwards):

    * ``tip_diameter_i``: ``m z + 2 m (h_aP* + x_i)`` (m);
    * ``root_diameter_i``: ``m z - 2 m (h_fP* - x_i)`` (m);
    * ``centre_distance``: the zero-backlash centre distance of the nominal (un-thinned)
      teeth, ``inv(alpha_w) = inv(alpha) + 2 tan(alpha)(x1 + x2)/(z1 + z2)`` (m);
    * ``tooth_thickness_i`` (arc, on the reference circle, m): nominal
      ``m (pi/2 + 2 x tan(alpha))``, thinned equally on both gears to give ``backlash``
      when that is given;
    * ``backlash``: circumferential backlash on the operating pitch circles (m),
      ``p_w - s_w1 - s_w2`` (ISO 21771), from the thicknesses;
    * ``bore_diameter_i``: half the root diameter (so r_f / r_int = 2 in Sainsot's
      fillet-foundation formula; an assumption where the body is unknown).

    The operating pressure angle is ``alpha_w = arccos((r_b1 + r_b2) / a)``. Defaults:
    ISO 53 profile A basic rack (h_aP* = 1, h_fP* = 1.25, rho_fP* = 0.38), steel
    (E = 206 GPa, nu = 0.3). Construction validates everything and raises
    :class:`ValidationError` naming the field.
    """

    z1: int
    z2: int
    module: float  # (m)
    face_width: float  # (m)
    pressure_angle: float = 20.0 * _DEG  # (rad)
    profile_shift1: float = 0.0  # (-)
    profile_shift2: float = 0.0  # (-)
    addendum_coefficient: float = 1.0  # (-) h_aP*
    dedendum_coefficient: float = 1.25  # (-) h_fP*
    rack_tip_radius_coefficient: float = 0.38  # (-) rho_fP*
    tip_diameter1: float | None = None  # (m)
    tip_diameter2: float | None = None  # (m)
    root_diameter1: float | None = None  # (m)
    root_diameter2: float | None = None  # (m)
    tip_rounding1: float = 0.0  # (m) tip edge rounding radius
    tip_rounding2: float = 0.0  # (m)
    centre_distance: float | None = None  # (m)
    tooth_thickness1: float | None = None  # (m) arc on the reference circle
    tooth_thickness2: float | None = None  # (m)
    backlash: float | None = None  # (m) circumferential, on the operating pitch circles
    youngs_modulus1: float = 206e9  # (Pa)
    youngs_modulus2: float = 206e9  # (Pa)
    poisson1: float = 0.3  # (-)
    poisson2: float = 0.3  # (-)
    bore_diameter1: float | None = None  # (m)
    bore_diameter2: float | None = None  # (m)

    # --------------------------------------------------------------- construction
    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731 (frozen dataclass)
        for key in ("z1", "z2"):
            z = getattr(self, key)
            if isinstance(z, bool) or not isinstance(z, (int, np.integer)) or z < 6:
                if isinstance(z, float) and z.is_integer() and z >= 6:
                    set_(key, int(z))
                else:
                    raise ValidationError(key, z, "must be an integer number of teeth >= 6")
            else:
                set_(key, int(z))
        _positive(self, "module", "m")
        _positive(self, "face_width", "m")
        a = _finite(self, "pressure_angle", "rad")
        if not 5 * _DEG <= a <= 35 * _DEG:
            raise ValidationError("pressure_angle", a, "must lie in [5, 35] deg (give it in rad, or as '20 deg')")
        for key in ("profile_shift1", "profile_shift2"):
            if abs(_finite(self, key, "")) > 2.0:
                raise ValidationError(key, getattr(self, key), "must lie in [-2, 2]")
        if _finite(self, "addendum_coefficient", "") <= 0:
            raise ValidationError("addendum_coefficient", self.addendum_coefficient, "must be > 0")
        if _finite(self, "dedendum_coefficient", "") <= 0:
            raise ValidationError("dedendum_coefficient", self.dedendum_coefficient, "must be > 0")
        if _finite(self, "rack_tip_radius_coefficient", "") < 0:
            raise ValidationError("rack_tip_radius_coefficient", self.rack_tip_radius_coefficient, "must be >= 0")
        for i in (1, 2):
            _positive(self, f"youngs_modulus{i}", "Pa")
            nu = _finite(self, f"poisson{i}", "")
            if not 0.0 <= nu < 0.5:
                raise ValidationError(f"poisson{i}", nu, "must lie in [0, 0.5)")
            if _finite(self, f"tip_rounding{i}", "m") < 0:
                raise ValidationError(f"tip_rounding{i}", getattr(self, f"tip_rounding{i}"), "must be >= 0 (m)")
        m, zs, xs = self.module, (self.z1, self.z2), (self.profile_shift1, self.profile_shift2)
        for i, z, x in ((1, zs[0], xs[0]), (2, zs[1], xs[1])):
            if getattr(self, f"tip_diameter{i}") is None:
                set_(f"tip_diameter{i}", m * z + 2 * m * (self.addendum_coefficient + x))
            if getattr(self, f"root_diameter{i}") is None:
                set_(f"root_diameter{i}", m * z - 2 * m * (self.dedendum_coefficient - x))
            da, df = _positive(self, f"tip_diameter{i}", "m"), _positive(self, f"root_diameter{i}", "m")
            if da <= df:
                raise ValidationError(f"tip_diameter{i}", da, f"must exceed the root diameter ({df} m)")
            if da <= m * z * math.cos(a):
                raise ValidationError(f"tip_diameter{i}", da, "must exceed the base diameter")
            if getattr(self, f"bore_diameter{i}") is None:
                set_(f"bore_diameter{i}", 0.5 * df)
            bore = _positive(self, f"bore_diameter{i}", "m")
            if bore >= 0.95 * df:
                raise ValidationError(f"bore_diameter{i}", bore, f"must be < 0.95 * root diameter ({df} m)")
        self._resolve_centre_distance_and_thickness()
        self._check_teeth()

    def _resolve_centre_distance_and_thickness(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731
        m, a = self.module, self.pressure_angle
        nominal = [m * (0.5 * math.pi + 2 * x * math.tan(a)) for x in (self.profile_shift1, self.profile_shift2)]
        rb_sum = 0.5 * m * (self.z1 + self.z2) * math.cos(a)
        if self.centre_distance is None:
            inv_w = float(inv(a)) + 2 * math.tan(a) * (self.profile_shift1 + self.profile_shift2) / (self.z1 + self.z2)
            set_("centre_distance", rb_sum / math.cos(inv_inverse(inv_w)))
        cd = _positive(self, "centre_distance", "m")
        if cd <= rb_sum * (1 + 1e-9):
            raise ValidationError("centre_distance", cd, f"must exceed r_b1 + r_b2 = {rb_sum} m")
        given = [self.tooth_thickness1 is not None, self.tooth_thickness2 is not None]
        if any(given) and not all(given):
            raise ValidationError("tooth_thickness2" if given[0] else "tooth_thickness1", None,
                                  "give the tooth thickness of both gears, or neither (then backlash)")
        if not all(given):
            thinning = 0.0
            if self.backlash is not None:
                _finite(self, "backlash", "m")
                j0 = self._backlash_of(*nominal)
                thinning = (self.backlash - j0) / (2 * cd / (0.5 * m * (self.z1 + self.z2)))
            set_("tooth_thickness1", nominal[0] - thinning)
            set_("tooth_thickness2", nominal[1] - thinning)
        for i in (1, 2):
            _positive(self, f"tooth_thickness{i}", "m")
        j = self._backlash_of(self.tooth_thickness1, self.tooth_thickness2)
        if self.backlash is None:
            set_("backlash", j)
        elif abs(_finite(self, "backlash", "m") - j) > 1e-6:
            raise ValidationError("backlash", self.backlash,
                                  f"contradicts the tooth thicknesses, which give {j:.6g} m at this centre distance")
        if self.backlash < -1e-9:
            raise ValidationError("backlash", self.backlash, "must be >= 0: the teeth would overlap")

    def _backlash_of(self, s1: float, s2: float) -> float:
        """Circumferential backlash (m) on the operating pitch circles for thicknesses s1, s2."""
        m, a, cd = self.module, self.pressure_angle, self.centre_distance
        alpha_w = math.acos(0.5 * m * (self.z1 + self.z2) * math.cos(a) / cd)
        sw = []
        for z, s in ((self.z1, s1), (self.z2, s2)):
            r, rw = 0.5 * m * z, cd * z / (self.z1 + self.z2)
            sw.append(2 * rw * (s / (2 * r) + float(inv(a)) - float(inv(alpha_w))))
        return 2 * math.pi * cd / (self.z1 + self.z2) - sw[0] - sw[1]

    def _check_teeth(self):
        for i in (1, 2):
            g = self.gear(i)
            if g.rack_centre[0] < 0:
                raise ValidationError("rack_tip_radius_coefficient", self.rack_tip_radius_coefficient,
                                      f"too large: the rack tip roundings of gear {i} overlap (full-round "
                                      "fillet beyond the tool tip)")
            if g.undercut:
                raise ValidationError(f"z{i}", getattr(self, f"z{i}"),
                                      "the tooth is undercut (too few teeth for this profile shift); "
                                      "undercut fillets are not modelled")
            if float(g.half_angle(g.tip_radius)) <= 0:
                raise ValidationError(f"tip_diameter{i}", getattr(self, f"tip_diameter{i}"),
                                      "the tooth is pointed below this tip diameter")
            if g.effective_tip_radius <= g.form_radius * (1 + 1e-9):
                raise ValidationError(f"tip_rounding{i}", getattr(self, f"tip_rounding{i}"),
                                      "the tip rounding leaves no involute")
        cd = self.centre_distance
        for i, j in ((1, 2), (2, 1)):
            clearance = cd - 0.5 * getattr(self, f"tip_diameter{i}") - 0.5 * getattr(self, f"root_diameter{j}")
            if clearance <= 0:
                raise ValidationError(f"tip_diameter{i}", getattr(self, f"tip_diameter{i}"),
                                      f"the tip reaches the root circle of gear {j} (clearance {clearance:.3g} m)")
        p = self.path
        r_sap1 = math.hypot(self.gear(1).base_radius, p.A)
        r_sap2 = math.hypot(self.gear(2).base_radius, p.t1t2 - p.E)
        if p.A <= 0 or r_sap1 < self.gear(1).form_radius * (1 - 1e-12):
            raise ValidationError("tip_diameter2", self.tip_diameter2,
                                  "tip interference: the gear tip meets the pinion below its involute")
        if p.E >= p.t1t2 or r_sap2 < self.gear(2).form_radius * (1 - 1e-12):
            raise ValidationError("tip_diameter1", self.tip_diameter1,
                                  "tip interference: the pinion tip meets the gear below its involute")
        if self.contact_ratio < 1.0:
            raise ValidationError("contact_ratio", self.contact_ratio, "the transverse contact ratio must be >= 1")

    # ----------------------------------------------------------------- derived
    @cached_property
    def _gears(self) -> tuple[ToothGeometry, ToothGeometry]:
        out = []
        for i, z in ((1, self.z1), (2, self.z2)):
            out.append(ToothGeometry(
                z=z, module=self.module, pressure_angle=self.pressure_angle,
                thickness=getattr(self, f"tooth_thickness{i}"),
                tip_radius=0.5 * getattr(self, f"tip_diameter{i}"),
                root_radius=0.5 * getattr(self, f"root_diameter{i}"),
                tip_rounding=getattr(self, f"tip_rounding{i}"),
                rack_tip_radius=self.rack_tip_radius_coefficient * self.module,
                bore_radius=0.5 * getattr(self, f"bore_diameter{i}"),
                youngs_modulus=getattr(self, f"youngs_modulus{i}"), poisson=getattr(self, f"poisson{i}")))
        return out[0], out[1]

    def gear(self, i: int) -> ToothGeometry:
        """Tooth geometry of gear ``i`` (1 = pinion, 2 = gear)."""
        if i not in (1, 2):
            raise ValidationError("gear", i, "must be 1 (pinion) or 2 (gear)")
        return self._gears[i - 1]

    @property
    def operating_pressure_angle(self) -> float:
        """alpha_w = arccos((r_b1 + r_b2) / a) (rad)."""
        return math.acos((self.gear(1).base_radius + self.gear(2).base_radius) / self.centre_distance)

    @property
    def base_pitch(self) -> float:
        """p_b = pi m cos(alpha) (m)."""
        return math.pi * self.module * math.cos(self.pressure_angle)

    @property
    def operating_pitch_radii(self) -> tuple[float, float]:
        """r_w1, r_w2 = a z_i / (z1 + z2) (m)."""
        return (self.centre_distance * self.z1 / (self.z1 + self.z2),
                self.centre_distance * self.z2 / (self.z1 + self.z2))

    @cached_property
    def path(self) -> PathOfContact:
        """Path of contact points, g from T1 along the line of action (m) (ISO 21771):
        g_E = sqrt(r_a1,eff^2 - r_b1^2), g_A = T1T2 - sqrt(r_a2,eff^2 - r_b2^2), B = E - p_b,
        D = A + p_b, C = r_b1 tan(alpha_w)."""
        g1, g2 = self.gear(1), self.gear(2)
        t1t2 = self.centre_distance * math.sin(self.operating_pressure_angle)
        e = math.sqrt(g1.effective_tip_radius ** 2 - g1.base_radius ** 2)
        a = t1t2 - math.sqrt(g2.effective_tip_radius ** 2 - g2.base_radius ** 2)
        return PathOfContact(t1t2=t1t2, A=a, B=e - self.base_pitch,
                             C=g1.base_radius * math.tan(self.operating_pressure_angle),
                             D=a + self.base_pitch, E=e)

    @property
    def contact_ratio(self) -> float:
        """Transverse contact ratio eps_alpha = (g_E - g_A) / p_b (-), with the effective tips."""
        return (self.path.E - self.path.A) / self.base_pitch

    def radii_at(self, g):
        """Radii (m) of the pinion and gear contact points at line-of-action positions g (m)."""
        g = np.asarray(g, dtype=float)
        return (np.hypot(self.gear(1).base_radius, g),
                np.hypot(self.gear(2).base_radius, self.path.t1t2 - g))

    # --------------------------------------------------------------------- I/O
    @classmethod
    def from_mapping(cls, d: dict) -> "GearPair":
        """A pair from a mapping (a TOML ``[gears]`` table): plain numbers are SI (m, rad, Pa),
        strings carry their unit (``"4 mm"``, ``"20 deg"``, ``"206 GPa"``). Unknown keys are
        refused with :class:`ValidationError`."""
        if not isinstance(d, dict):
            raise ValidationError("gears", d, "must be a table of gear data")
        unknown = sorted(set(d) - set(FIELD_UNITS))
        if unknown:
            raise ValidationError(unknown[0], d[unknown[0]], f"unknown gear key; known keys: {sorted(FIELD_UNITS)}")
        for key in ("z1", "z2", "module", "face_width"):
            if key not in d:
                raise ValidationError(key, None, "is required")
        kw = {}
        for key, value in d.items():
            if key in ("z1", "z2"):
                kw[key] = value
            elif value is not None:
                kw[key] = to_si(value, FIELD_UNITS[key], key)
        return cls(**kw)

    def to_mapping(self) -> dict:
        """The fields as plain SI numbers (round-trips through :meth:`from_mapping`)."""
        return asdict(self)

    def summary(self) -> dict[str, float]:
        """Derived geometry for reports; each key carries its unit in brackets (SI)."""
        g1, g2 = self.gear(1), self.gear(2)
        p = self.path
        out = {"contact_ratio [-]": self.contact_ratio,
               "operating_pressure_angle [rad]": self.operating_pressure_angle,
               "centre_distance [m]": self.centre_distance, "base_pitch [m]": self.base_pitch,
               "backlash [m]": self.backlash}
        for i, g in ((1, g1), (2, g2)):
            out.update({f"reference_diameter{i} [m]": 2 * g.reference_radius,
                        f"base_diameter{i} [m]": 2 * g.base_radius,
                        f"operating_pitch_diameter{i} [m]": 2 * self.operating_pitch_radii[i - 1],
                        f"tip_diameter{i} [m]": 2 * g.tip_radius,
                        f"effective_tip_diameter{i} [m]": 2 * g.effective_tip_radius,
                        f"root_diameter{i} [m]": 2 * g.root_radius,
                        f"form_diameter{i} [m]": 2 * g.form_radius,
                        f"tooth_thickness{i} [m]": g.thickness})
        r1, r2 = self.radii_at([p.A, p.B, p.C, p.D, p.E])
        for name, k in zip("ABCDE", range(5)):
            out[f"g_{name} [m]"] = getattr(p, name)
            out[f"diameter1_at_{name} [m]"] = 2 * float(r1[k])
            out[f"diameter2_at_{name} [m]"] = 2 * float(r2[k])
        return out


def _finite(obj, key: str, unit: str) -> float:
    value = getattr(obj, key)
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)) \
            or not math.isfinite(value):
        raise ValidationError(key, value, f"must be a finite number ({unit or '-'})")
    object.__setattr__(obj, key, float(value))
    return float(value)


def _positive(obj, key: str, unit: str) -> float:
    value = _finite(obj, key, unit)
    if value <= 0:
        raise ValidationError(key, value, f"must be > 0 ({unit})")
    return value


# ------------------------------------------------------------------------- presets
#: Tip edge rounding radius (m) of the Kubo preset. Özgüven 1991 Table 1 gives eps = 1.56
#: whereas the nominal dimensions give 1.61 (MODEL.md section 8); a 0.3 mm edge rounding
#: (about 0.075 m, a usual deburring radius) ends the involute near d = 107.7 mm.
KUBO_TIP_ROUNDING = 0.3e-3


def kubo1991(*, tip_rounding: float = KUBO_TIP_ROUNDING) -> GearPair:
    """The gear pair of Özgüven 1991 Table 1 (Kubo's rig).

    Given by the paper: 25/25 teeth, m = 4 mm, alpha = 20 deg, b = 15 mm, a = 100 mm,
    d_a = 108 mm, tooth thickness 6.233 mm (so backlash 0.1 mm, circumferential), steel.
    Assumed (not in the paper): ISO 53 profile A rack (h_fP* = 1.25, rho_fP* = 0.38),
    E = 206 GPa, nu = 0.3, bore = half the root diameter, and ``tip_rounding`` on both
    gears (default :data:`KUBO_TIP_ROUNDING`, which gives the paper's contact ratio 1.56;
    ``tip_rounding=0`` gives the nominal 1.61).
    """
    return GearPair(z1=25, z2=25, module=4e-3, face_width=15e-3, pressure_angle=20 * _DEG,
                    tip_diameter1=108e-3, tip_diameter2=108e-3, centre_distance=100e-3,
                    tooth_thickness1=6.233e-3, tooth_thickness2=6.233e-3,
                    tip_rounding1=tip_rounding, tip_rounding2=tip_rounding)


__all__ = ["GearPair", "ToothGeometry", "PathOfContact", "FIELD_UNITS", "kubo1991",
           "KUBO_TIP_ROUNDING", "inv"]

