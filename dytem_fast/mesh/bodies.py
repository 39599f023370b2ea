"""Gear bodies from a drawing: mass and polar moment of inertia of each gear.

A gear body is an annulus of the face width b from its bore to the mean diameter of the
toothing ``d_m = (d_a + d_f) / 2`` (the teeth smeared into a ring of the same mass to first
order; ISO 6336-1:2006 6.5.9 takes the same d_m for the reduced mass of solid blanks).
With a rim and a web (``rim_diameter``: the inner diameter of the rim, ``web_thickness``)
the body is the rim annulus (rim_diameter to d_m, width b) plus the web annulus (bore to
rim_diameter, width web_thickness). A hub wider than the web is not modelled: give the
measured inertia instead. Annulus of density rho, width w, diameters d_o > d_i:
``m = rho w pi (d_o^2 - d_i^2) / 4``, ``J = rho w pi (d_o^4 - d_i^4) / 32``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ValidationError

#: [gears] keys of the bodies (per gear i = 1, 2; ``density`` sets both): unit
BODY_KEYS = {"density": "kg/m**3", "density1": "kg/m**3", "density2": "kg/m**3",
             "rim_diameter1": "m", "rim_diameter2": "m", "web_thickness1": "m", "web_thickness2": "m"}


def _annulus(rho: float, width: float, d_out: float, d_in: float) -> tuple[float, float]:
    """(mass kg, polar inertia kg m^2) of an annulus."""
    return (rho * width * math.pi * (d_out ** 2 - d_in ** 2) / 4.0,
            rho * width * math.pi * (d_out ** 4 - d_in ** 4) / 32.0)


@dataclass(frozen=True)
class GearBody:
    """One gear's body: ``density`` (kg/m^3), optional ``rim_diameter`` and
    ``web_thickness`` (m, both or neither); bore, tip and root diameters from the pair."""

    density: float
    rim_diameter: float | None = None
    web_thickness: float | None = None

    def mass_inertia(self, pair, gear: int) -> tuple[float, float]:
        """(mass kg, polar moment of inertia kg m^2) of gear ``gear`` (1 or 2) of ``pair``."""
        d_a, d_f = getattr(pair, f"tip_diameter{gear}"), getattr(pair, f"root_diameter{gear}")
        d_m, bore, b = 0.5 * (d_a + d_f), getattr(pair, f"bore_diameter{gear}"), pair.face_width
        if self.rim_diameter is None:
            return _annulus(self.density, b, d_m, bore)
        m_r, j_r = _annulus(self.density, b, d_m, self.rim_diameter)
        m_w, j_w = _annulus(self.density, self.web_thickness, self.rim_diameter, bore)
        return m_r + m_w, j_r + j_w

    def rim_thickness(self, pair, gear: int) -> float | None:
        """s_R = (d_f - rim_diameter) / 2 (m), None for a solid blank."""
        if self.rim_diameter is None:
            return None
        return 0.5 * (getattr(pair, f"root_diameter{gear}") - self.rim_diameter)


def bodies_from_mapping(values: dict, pair) -> tuple[GearBody | None, GearBody | None]:
    """The two bodies from the SI values of the BODY_KEYS given in [gears] (validated)."""
    if "density" in values and ("density1" in values or "density2" in values):
        key = "density1" if "density1" in values else "density2"
        raise ValidationError(f"gears.{key}", values[key], "given twice: density sets both gears")
    out = []
    for i in (1, 2):
        rho = values.get(f"density{i}", values.get("density"))
        rim, web = values.get(f"rim_diameter{i}"), values.get(f"web_thickness{i}")
        if rho is None:
            for key, val in ((f"rim_diameter{i}", rim), (f"web_thickness{i}", web)):
                if val is not None:
                    raise ValidationError(f"gears.{key}", val, f"has no effect without density{i} (or density)")
            out.append(None)
            continue
        if not (math.isfinite(rho) and rho > 0):
            raise ValidationError(f"gears.density{i}" if f"density{i}" in values else "gears.density", rho,
                                  "must be > 0 (kg/m^3)")
        if (rim is None) != (web is None):
            key = f"web_thickness{i}" if rim is not None else f"rim_diameter{i}"
            raise ValidationError(f"gears.{key}", None, "missing: a rim and web body needs rim_diameter and web_thickness")
        if rim is not None:
            bore, d_f = getattr(pair, f"bore_diameter{i}"), getattr(pair, f"root_diameter{i}")
            if not bore < rim < d_f:
                raise ValidationError(f"gears.rim_diameter{i}", rim,
                                      f"must lie between the bore ({bore:.6g} m) and the root diameter ({d_f:.6g} m)")
            if not (math.isfinite(web) and 0 < web <= pair.face_width):
                raise ValidationError(f"gears.web_thickness{i}", web,
                                      f"must be > 0 and at most the face width ({pair.face_width:.6g} m)")
        out.append(GearBody(rho, rim, web))
    return out[0], out[1]


__all__ = ["GearBody", "BODY_KEYS", "bodies_from_mapping"]
