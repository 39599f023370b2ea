"""The ISO 6336-1 view of a spur-gear pair: mesh stiffness (method B) and dynamic factor K_v
(method B), beside the potential-energy model and the time simulation.

All formulas are from ISO 6336-1:2006 (unchanged in substance in ISO 6336-1:2019); the
clause numbers below are those of the 2006 edition:

* clause 9 (tooth stiffness, method B): theoretical single stiffness ``c'_th = 1 / q'``
  with the series ::

      q' = C1 + C2/z_n1 + C3/z_n2 + C4 x1 + C5 x1/z_n1 + C6 x2 + C7 x2/z_n2 + C8 x1^2 + C9 x2^2

  (N/(mm.um); z_n virtual numbers of teeth, x profile shift coefficients; for internal
  gears z_n2 is infinite; note the order C4 x1 + C5 x1/z_n1: it is the one that reproduces
  ISO/TR 6336-30 Example 1, tests/test_iso6336.py), single stiffness ``c' = c'_th C_M C_R C_B cos(beta)`` with the
  correction factor C_M = 0.8 (theory to measurement), gear blank factor C_R (1 for solid
  blanks; ``1 + ln(b_s/b) / (5 exp(s_R / (5 m_n)))`` for a web of thickness b_s and a rim of
  thickness s_R), basic rack factor ``C_B = [1 + 0.5 (1.2 - h_fP/m_n)] [1 - 0.02 (20 deg -
  alpha_Pn)]`` (the mean of both gears' racks), and, for line loads ``F_t K_A / b`` below
  100 N/mm, the factor ``(F_t K_A / b / 100)^0.25``; for a material other than steel c' is
  multiplied by ``E / E_st`` with ``E = 2 E1 E2 / (E1 + E2)`` and E_st = 206 000 N/mm^2.
  Mesh stiffness ``c_gamma_alpha = c' (0.75 eps_alpha + 0.25)``.
* clause 6 (dynamic factor, method B): resonance speed
  ``n_E1 = 30000/(pi z1) sqrt(c_gamma_alpha / m_red)`` (rpm; m_red in kg/mm: the reduced mass of the pair per unit
  face width on the line of action), resonance ratio ``N = n1 / n_E1``, and K_v in the
  subcritical (N <= N_S), main resonance (N_S < N <= 1.15), intermediate (1.15 < N < 1.5)
  and supercritical (N >= 1.5) ranges with ``B_p = c' f_pb,eff / (F_t K_A / b)``,
  ``B_f = c' f_falpha,eff / (F_t K_A / b)``, ``B_k = |1 - c' C_a / (F_t K_A / b)|`` and the
  coefficients C_v1..C_v7 of its Table 8. ``N_S = 0.5 + 0.35 sqrt(F_t K_A / (100 b))`` below
  100 N/mm, else 0.85.
* running-in allowances (clause 8, y_alpha of case-hardened or nitrided steel):
  ``y_alpha = 0.075 f_pb`` (at most 3 um), applied likewise to the profile form deviation
  (y_f = 0.075 f_falpha), as the open Drivetrain implementation of the standard does.
* gear accuracy (ISO 1328-1:1995, clause 5.3, unrounded): single pitch deviation
  ``f_pt = [0.3 (m + 0.4 sqrt(d)) + 4] 2^((Q-5)/2)`` and profile form deviation
  ``f_falpha = [2.5 sqrt(m) + 0.17 sqrt(d) + 0.5] 2^((Q-5)/2)`` (um, m and d in mm), with f_pt
  used for f_pb as ISO 6336-1 allows; K_v takes the larger of the pinion's and the gear's
  values, as ISO 6336-1 asks.

Units: the formula-level functions take ISO's units (mm, um, N/mm, N/(mm.um), kg/mm) and
say so; :func:`iso_view` takes the SI objects of this package.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .errors import ValidationError

#: ISO 6336-1:2006 clause 9 (method B): C1..C9 of q' (mm.um/N)
Q_COEFFICIENTS = (0.04723, 0.15551, 0.25791, -0.00635, -0.11654, -0.00193, -0.24188, 0.00529, 0.00182)
STEEL_MODULUS = 206e9  # Pa: E_st of ISO 6336-1 clause 9
DEFAULT_C_M = 0.8  # theory-to-measurement correction (ISO 6336-1 clause 9)
#: [iso] keys of a system file: name -> (unit, meaning)
ISO_KEYS = {
    "accuracy_grade": ("", "ISO 1328-1 grade Q (1-12) giving f_pb and f_falpha (the larger of pinion and gear)"),
    "f_pb": ("m", "transverse base pitch deviation (default from accuracy_grade)"),
    "f_falpha": ("m", "profile form deviation (default from accuracy_grade)"),
    "y_alpha": ("m", "running-in allowance of f_pb (default 0.075 f_pb, <= 3 um)"),
    "y_f": ("m", "running-in allowance of f_falpha (default 0.075 f_falpha, <= 3 um)"),
    "C_a": ("m", "tip relief amount for K_v (default: the larger tip relief of the model, else 0)"),
    "application_factor": ("", "K_A (default 1)"),
    "C_M": ("", "stiffness correction factor (default 0.8)"),
    "C_R": ("", "gear blank factor (default 1, or from the gear's web and rim)"),
}
DEFAULT_GRADE = 6


# --------------------------------------------------------------------- stiffness
def theoretical_single_stiffness(zn1: float, zn2: float, x1: float = 0.0, x2: float = 0.0) -> float:
    """c'_th (N/(mm.um)) = 1/q', ISO 6336-1:2006 clause 9 (see the module docstring)."""
    c1, c2, c3, c4, c5, c6, c7, c8, c9 = Q_COEFFICIENTS
    q = (c1 + c2 / zn1 + c3 / zn2 + c4 * x1 + c5 * x1 / zn1 + c6 * x2 + c7 * x2 / zn2
         + c8 * x1 * x1 + c9 * x2 * x2)
    return 1.0 / q


def basic_rack_factor(dedendum_coefficient: float, pressure_angle: float) -> float:
    """C_B (-) of one basic rack: ``[1 + 0.5 (1.2 - h_fP/m)] [1 - 0.02 (20 deg - alpha)]``
    (alpha in rad), ISO 6336-1:2006 clause 9."""
    return (1.0 + 0.5 * (1.2 - dedendum_coefficient)) * (1.0 - 0.02 * (20.0 - math.degrees(pressure_angle)))


def blank_factor(web_thickness: float | None, face_width: float, rim_thickness: float | None,
                 module: float) -> float:
    """C_R (-), ISO 6336-1:2006 clause 9: 1 for a solid blank, else
    ``1 + ln(b_s/b) / (5 exp(s_R / (5 m_n)))`` with b_s/b clipped to [0.2, 1.2] and
    s_R/m_n to >= 1 (the standard's range)."""
    if web_thickness is None or rim_thickness is None:
        return 1.0
    ratio = min(max(web_thickness / face_width, 0.2), 1.2)
    s_r = max(rim_thickness / module, 1.0)
    return 1.0 + math.log(ratio) / (5.0 * math.exp(s_r / 5.0))


def virtual_teeth(z: int, helix_angle: float, pressure_angle: float) -> float:
    """z_n = z / (cos^2(beta_b) cos(beta)) (-), ISO 6336-1:2006 clause 9."""
    sin_bb = math.sin(helix_angle) * math.cos(pressure_angle)
    return z / ((1.0 - sin_bb * sin_bb) * math.cos(helix_angle))


@dataclass(frozen=True)
class IsoStiffness:
    """Method-B stiffness of a pair (ISO 6336-1 units) with the factors used."""

    c_th: float  # N/(mm.um), c'_th, steel
    c_single: float  # N/(mm.um), c'
    c_gamma_alpha: float  # N/(mm.um)
    C_M: float
    C_R: float
    C_B: float
    load_factor: float  # (F_t K_A / b / 100)^0.25 below 100 N/mm, else 1
    material_factor: float  # E / E_st
    line_load: float  # F_t K_A / b (N/mm)
    contact_ratio: float  # eps_alpha used
    face_width: float  # m
    youngs_modulus: float  # Pa, E = 2 E1 E2 / (E1 + E2)

    def as_dict(self) -> dict:
        return asdict(self)


def single_stiffness(c_th: float, *, C_M: float = DEFAULT_C_M, C_R: float = 1.0, C_B: float = 1.0,
                     helix_angle: float = 0.0, line_load: float = 100.0,
                     material_factor: float = 1.0) -> tuple[float, float]:
    """(c', load factor): ``c' = c'_th C_M C_R C_B cos(beta) E/E_st``, times
    ``(line_load/100)^0.25`` where the line load F_t K_A / b (N/mm) is below 100 (ISO 6336-1:2006 clause 9)."""
    load = (line_load / 100.0) ** 0.25 if line_load < 100.0 else 1.0
    return c_th * C_M * C_R * C_B * math.cos(helix_angle) * material_factor * load, load


def mesh_stiffness(pair, static_load: float, *, C_M: float = DEFAULT_C_M, C_R: float = 1.0,
                   application_factor: float = 1.0) -> IsoStiffness:
    """ISO 6336-1 method B stiffness of a spur :class:`~dytem_fast.mesh.geometry.GearPair`
    at the normal static load ``static_load`` W0 (N, along the line of action).

    F_t is the tangential force at the reference circle, ``W0 cos(alpha)``; eps_alpha is the
    pair's transverse contact ratio on its active tips (tip rounding included); C_R the gear
    blank factor (:func:`blank_factor`).
    """
    for key, val in (("C_M", C_M), ("application_factor", application_factor)):
        if not (math.isfinite(val) and val > 0):
            raise ValidationError(f"iso.{key}", val, "must be a finite number > 0")
    b, alpha = pair.face_width, pair.pressure_angle
    zn1, zn2 = virtual_teeth(pair.z1, 0.0, alpha), virtual_teeth(pair.z2, 0.0, alpha)
    c_th = theoretical_single_stiffness(zn1, zn2, pair.profile_shift1, pair.profile_shift2)
    c_b = basic_rack_factor(pair.dedendum_coefficient, alpha)  # both gears share the rack
    e1, e2 = pair.youngs_modulus1, pair.youngs_modulus2
    e = 2.0 * e1 * e2 / (e1 + e2)
    line_load = static_load * math.cos(alpha) * application_factor / (b * 1e3)  # N/mm
    c1, load = single_stiffness(c_th, C_M=C_M, C_R=C_R, C_B=c_b, line_load=line_load,
                                material_factor=e / STEEL_MODULUS)
    eps = pair.contact_ratio
    return IsoStiffness(c_th=c_th, c_single=c1, c_gamma_alpha=c1 * (0.75 * eps + 0.25), C_M=C_M, C_R=C_R,
                        C_B=c_b, load_factor=load, material_factor=e / STEEL_MODULUS, line_load=line_load,
                        contact_ratio=eps, face_width=b, youngs_modulus=e)


# ------------------------------------------------------------------ dynamic factor
def accuracy_deviations(grade: int, module: float, diameter: float) -> tuple[float, float]:
    """(f_pt, f_falpha) (m) of ISO 1328-1:1995 grade ``grade`` for module and reference
    diameter (m); unrounded values of clause 5.3 (see the module docstring)."""
    if isinstance(grade, bool) or not isinstance(grade, int) or not 1 <= grade <= 12:
        raise ValidationError("iso.accuracy_grade", grade, "must be a whole number from 1 to 12 (ISO 1328-1)")
    mm, d = module * 1e3, diameter * 1e3
    scale = 2.0 ** (0.5 * (grade - 5))
    f_pt = (0.3 * (mm + 0.4 * math.sqrt(d)) + 4.0) * scale
    f_fa = (2.5 * math.sqrt(mm) + 0.17 * math.sqrt(d) + 0.5) * scale
    return f_pt * 1e-6, f_fa * 1e-6


def running_in(deviation: float) -> float:
    """Running-in allowance (m) of case-hardened or nitrided steel: 0.075 of the deviation,
    at most 3 um (ISO 6336-1:2006 clause 8)."""
    return min(0.075 * deviation, 3e-6)


def _cv(eps_gamma: float) -> tuple[float, ...]:
    """C_v1..C_v7 of ISO 6336-1:2006 (clause 6, Table 8) for total contact ratio eps_gamma > 1."""
    if eps_gamma <= 2.0:
        cv2, cv3, cv4, cv6 = 0.34, 0.23, 0.90, 0.47
    else:
        cv2 = 0.57 / (eps_gamma - 0.3)
        cv3 = 0.096 / (eps_gamma - 1.56)
        cv4 = (0.57 - 0.05 * eps_gamma) / (eps_gamma - 1.44)
        cv6 = 0.12 / (eps_gamma - 1.74)
    if eps_gamma <= 1.5:
        cv7 = 0.75
    elif eps_gamma <= 2.5:
        cv7 = 0.125 * math.sin(math.pi * (eps_gamma - 2.0)) + 0.875
    else:
        cv7 = 1.0
    return 0.32, cv2, cv3, cv4, 0.47, cv6, cv7


def dynamic_factor(N, *, line_load: float, c_single: float, f_pb_eff: float, f_f_eff: float,
                   C_a: float, eps_gamma: float):
    """K_v (-) by ISO 6336-1:2006 clause 6 (method B) at resonance ratios ``N`` (array).

    ISO units: line load F_t K_A / b in N/mm, c' in N/(mm.um), effective deviations
    f_pb,eff and f_falpha,eff and the tip relief C_a in um (negative effective deviations
    count as 0)."""
    n = np.asarray(N, dtype=float)
    cv1, cv2, cv3, cv4, cv5, cv6, cv7 = _cv(eps_gamma)
    b_p = c_single * max(f_pb_eff, 0.0) / line_load
    b_f = c_single * max(f_f_eff, 0.0) / line_load
    b_k = abs(1.0 - c_single * C_a / line_load)
    n_s = 0.5 + 0.35 * math.sqrt(line_load / 100.0) if line_load < 100.0 else 0.85
    sub = n * (cv1 * b_p + cv2 * b_f + cv3 * b_k) + 1.0
    main = cv1 * b_p + cv2 * b_f + cv4 * b_k + 1.0
    sup = cv5 * b_p + cv6 * b_f + cv7
    mid = sup + (main - sup) * (1.5 - n) / 0.35
    return np.where(n <= n_s, sub, np.where(n <= 1.15, main, np.where(n < 1.5, mid, sup)))


def resonance_speed(c_gamma_alpha: float, reduced_mass: float, z1: int) -> float:
    """n_E1 (rpm) = 30000/(pi z1) sqrt(c_gamma_alpha / m_red), ISO 6336-1:2006 clause 6, with
    c_gamma_alpha in N/(mm.um) and m_red in kg/mm."""
    return 30000.0 / (math.pi * z1) * math.sqrt(c_gamma_alpha / reduced_mass)


# ------------------------------------------------------------------ for a system
@dataclass(frozen=True)
class IsoOptions:
    """The ``[iso]`` table of a system file (SI; None: the documented default, ISO_KEYS)."""

    accuracy_grade: int | None = None
    f_pb: float | None = None
    f_falpha: float | None = None
    y_alpha: float | None = None
    y_f: float | None = None
    C_a: float | None = None
    application_factor: float = 1.0
    C_M: float = DEFAULT_C_M
    C_R: float | None = None

    @classmethod
    def from_mapping(cls, d, where: str = "") -> "IsoOptions":
        from .units import to_si

        if not isinstance(d, dict):
            raise ValidationError(f"{where}iso", d, "must be a table")
        kw = {}
        for key, value in d.items():
            if key not in ISO_KEYS:
                raise ValidationError(f"{where}iso.{key}", value, f"unknown key; known: {', '.join(ISO_KEYS)}")
            if key == "accuracy_grade":
                accuracy_deviations(value, 1e-3, 0.1)  # validates the grade
                kw[key] = value
                continue
            val = to_si(value, ISO_KEYS[key][0], f"{where}iso.{key}")
            low_ok = val > 0 if key in ("application_factor", "C_M", "C_R") else val >= 0
            if not (math.isfinite(val) and low_ok):
                raise ValidationError(f"{where}iso.{key}", value,
                                      "must be > 0" if key in ("application_factor", "C_M", "C_R") else "must be >= 0")
            kw[key] = val
        if "accuracy_grade" in kw and "f_pb" in kw and "f_falpha" in kw:
            raise ValidationError(f"{where}iso.accuracy_grade", kw["accuracy_grade"],
                                  "has no effect: f_pb and f_falpha are both given")
        return cls(**kw)


@dataclass(frozen=True)
class IsoView:
    """The ISO 6336-1 data of one system at its static load: what K_v needs at any speed."""

    stiffness: IsoStiffness
    reduced_mass: float  # kg/mm, m_red
    n_E1: float  # rpm
    f_pb: float  # m
    f_falpha: float  # m
    y_alpha: float  # m
    y_f: float  # m
    C_a: float  # m
    accuracy_grade: int | None

    def kv(self, rpm):
        """K_v at pinion speeds ``rpm`` (array)."""
        s = self.stiffness
        return dynamic_factor(np.asarray(rpm, dtype=float) / self.n_E1, line_load=s.line_load,
                              c_single=s.c_single, f_pb_eff=(self.f_pb - self.y_alpha) * 1e6,
                              f_f_eff=(self.f_falpha - self.y_f) * 1e6, C_a=self.C_a * 1e6,
                              eps_gamma=s.contact_ratio)


def iso_view(system) -> IsoView | None:
    """The ISO 6336-1 view of a :class:`~dytem_fast.system.GearSystem` whose mesh was computed
    from gear geometry (None otherwise: ISO needs the gear data).

    m_red is the system's own equivalent mass on the line of action, ``I1 I2 / (I1 R2^2 + I2
    R1^2)`` (MODEL.md eq. 16), per unit face width, the quantity ISO's eq. for m_red
    approximates from solid blanks; so n_E1 and the simulation share the gear inertias."""
    rebuild = system.mesh.rebuild
    if rebuild is None or rebuild.name != "from_geometry":
        return None
    kw = rebuild.options
    pair, mods = kw["pair"], kw.get("modifications")
    opts = system.iso or IsoOptions()
    stiff = mesh_stiffness(pair, system.static_load, C_M=opts.C_M, C_R=1.0 if opts.C_R is None else opts.C_R,
                           application_factor=opts.application_factor)
    m_red = system.mesh_mass / (pair.face_width * 1e3)
    n_e1 = resonance_speed(stiff.c_gamma_alpha, m_red, pair.z1)
    grade = opts.accuracy_grade if opts.accuracy_grade is not None else DEFAULT_GRADE
    # the larger of pinion's and gear's deviations (ISO 6336-1 for f_pb and f_falpha in
    # K_v); with the same grade, those of the larger reference diameter
    f_pt, f_fa = (max(v) for v in zip(*(accuracy_deviations(grade, pair.module, pair.module * z)
                                        for z in (pair.z1, pair.z2))))
    f_pb = opts.f_pb if opts.f_pb is not None else f_pt
    f_falpha = opts.f_falpha if opts.f_falpha is not None else f_fa
    used_grade = None if opts.f_pb is not None and opts.f_falpha is not None else grade
    y_a = opts.y_alpha if opts.y_alpha is not None else running_in(f_pb)
    y_f = opts.y_f if opts.y_f is not None else running_in(f_falpha)
    if opts.C_a is not None:
        c_a = opts.C_a
    else:
        reliefs = [r.amount for r in (getattr(mods, "pinion", None), getattr(mods, "gear", None)) if r is not None]
        c_a = max(reliefs, default=0.0)
    return IsoView(stiff, m_red, n_e1, f_pb, f_falpha, y_a, y_f, c_a, used_grade)


def mesh_report(table, system=None, engagement_samples: int = 101) -> dict | None:
    """The potential-energy mesh of a geometry-based ``table`` beside ISO 6336-1 method B,
    for ``dytem mesh`` (None when the table is not computed from gear geometry).

    Returns plain numbers (SI unless the key says otherwise): the material and face width
    used, the single-pair stiffness curve over the engagement (``single_pair_xi`` in mesh
    cycles, ``single_pair_stiffness`` N/m) and its maximum, the mean mesh stiffness (N/m and
    per face width in N/(mm.um)), the ISO stiffness with its factors, and the ratios of the
    two; with ``system``, also m_red (kg/mm) and n_E1 (rpm) of :func:`iso_view`.
    """
    from .mesh.stiffness import pair_stiffness

    if table.rebuild is None or table.rebuild.name != "from_geometry":
        return None
    kw = table.rebuild.options
    pair = kw["pair"]
    xi = np.linspace(0.0, pair.contact_ratio, engagement_samples)
    k_pair = pair_stiffness(pair, xi, n_points=kw.get("n_points", 32), plane_strain=kw.get("plane_strain", True))
    per_width = 1e-9 / pair.face_width  # N/m -> N/(mm.um) per unit face width
    opts = system.iso if system is not None and system.iso is not None else IsoOptions()
    stiff = mesh_stiffness(pair, table.static_load, C_M=opts.C_M, C_R=1.0 if opts.C_R is None else opts.C_R,
                           application_factor=opts.application_factor)
    mean = table.mean_stiffness * per_width
    out = {
        "youngs_modulus1 [Pa]": pair.youngs_modulus1, "youngs_modulus2 [Pa]": pair.youngs_modulus2,
        "poisson1 [-]": pair.poisson1, "poisson2 [-]": pair.poisson2, "face_width [m]": pair.face_width,
        "single_pair_max [N/m]": float(k_pair.max()),
        "single_pair_max_per_width [N/(mm.um)]": float(k_pair.max()) * per_width,
        "mean_mesh_stiffness_per_width [N/(mm.um)]": mean,
        "iso_c_th [N/(mm.um)]": stiff.c_th, "iso_c_single [N/(mm.um)]": stiff.c_single,
        "iso_c_gamma_alpha [N/(mm.um)]": stiff.c_gamma_alpha, "iso_C_M [-]": stiff.C_M,
        "iso_C_R [-]": stiff.C_R, "iso_C_B [-]": stiff.C_B, "iso_load_factor [-]": stiff.load_factor,
        "iso_line_load [N/mm]": stiff.line_load, "iso_material_factor E/E_st [-]": stiff.material_factor,
        "iso_contact_ratio [-]": stiff.contact_ratio,
        "mean / (c_gamma_alpha / C_M) - 1 [-]": mean / (stiff.c_gamma_alpha / stiff.C_M) - 1.0,
        "mean / c_gamma_alpha - 1 [-]": mean / stiff.c_gamma_alpha - 1.0,
        "single_pair_max / c_single - 1 [-]": float(k_pair.max()) * per_width / stiff.c_single - 1.0,
    }
    if system is not None:
        view = iso_view(system)
        out.update({"iso_m_red [kg/mm]": view.reduced_mass, "iso_n_E1 [rev/min]": view.n_E1,
                    "iso_f_pb [m]": view.f_pb, "iso_f_falpha [m]": view.f_falpha, "iso_C_a [m]": view.C_a})
    out["single_pair_xi"] = xi.tolist()
    out["single_pair_stiffness"] = k_pair.tolist()
    return out


__all__ = ["mesh_report", "theoretical_single_stiffness", "basic_rack_factor", "blank_factor", "virtual_teeth",
           "single_stiffness", "mesh_stiffness", "IsoStiffness", "accuracy_deviations", "running_in",
           "dynamic_factor", "resonance_speed", "IsoOptions", "IsoView", "iso_view", "ISO_KEYS"]
