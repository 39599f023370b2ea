"""Mesh tables from gear geometry (the replacement of the paper's program STEP).

:func:`from_geometry` goes from a :class:`GearPair` (plus optional tip relief and gear
errors) to a :class:`MeshTable`: tooth-pair stiffness by the potential-energy method
(:mod:`.stiffness`), loaded STE and load sharing (:mod:`.ste`), root stress per unit
load (:mod:`.stress`). :func:`geometry_from_mapping` reads the TOML tables.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..errors import ValidationError
from .geometry import FIELD_UNITS, GearPair
from .ste import GearErrors, Modifications, errors_from_mapping, modifications_from_mapping
from .table import MeshTable


def from_geometry(pair: GearPair, static_load: float, *, modifications: Modifications | None = None,
                  errors: GearErrors | None = None, samples_per_cycle: int = 200,
                  engagement_samples: int = 201, n_points: int = 32, plane_strain: bool = True) -> MeshTable:
    """Mesh table of ``pair`` at the static load ``static_load`` W0 (N).

    Period table (``samples_per_cycle`` uniform samples per mesh cycle, ``phi_i = i/n``,
    over 1 mesh cycle, or lcm(z1, z2) cycles when ``errors`` vary from tooth to tooth):

    * ``mesh_stiffness`` (N/m): the sum of the stiffnesses of the pairs that carry load at
      W0, i.e. the slope of the static load-deflection curve at x_s. This is the k_m that
      makes the engine's linear law ``W = W0 + k_m (delta - x_s)`` (MODEL.md section 3)
      exact near the static point and keeps eq. (12), ``x_s = (W0 + sum k_i e_i) / k_m``,
      consistent with the loaded pairs. For unmodified, error-free gears it is the
      geometric sum over the pairs on the path of contact.
    * ``static_te`` (m): loaded STE x_s (exact piecewise-linear solve, :mod:`.ste`).

    Engagement curves (``engagement_samples`` points ``xi_j = j eps / (m - 1)`` over the
    computed contact ratio eps): ``load_share`` of the nominal pair (modifications
    included, tooth-to-tooth errors not), and ``stress_pinion``/``stress_gear`` (Pa/N),
    the ISO 6336-3 root stress per unit tooth-pair load (:mod:`.stress`).

    Interpolation ``"linear"``: between pair entries and exits k_m and x_s are smooth,
    and linear interpolation of 200 samples per cycle follows them to better than
    1e-5 relative (3e-6 for the Kubo pair); the jumps at entry and exit become ramps one sample interval (0.5 % of a
    mesh cycle) long. ``"previous"`` would turn every sample into a breakpoint where the
    integrator must restart, and would still not place the exits (at phi = eps - 1,
    irrational in general) on the grid.

    ``rebuild`` is a :class:`~.table.Rebuild` of :meth:`MeshTable.from_geometry` with
    every keyword except ``static_load`` (its ``options``), so
    :meth:`MeshTable.at_load` recomputes the STE at another load (it is not proportional
    to load for modified or erroneous gears). ``n_points`` (Gauss points per profile
    segment) and ``plane_strain``: see :func:`.stiffness.tooth_compliance`.
    """
    return MeshTable.from_geometry(pair, static_load, modifications=modifications, errors=errors,
                                   samples_per_cycle=samples_per_cycle, engagement_samples=engagement_samples,
                                   n_points=n_points, plane_strain=plane_strain)


@dataclass(frozen=True)
class GearSpec:
    """Validated gear data of a system file: the pair, its modifications and its errors,
    and the gear bodies (:mod:`.bodies`) where a density is given."""

    pair: GearPair
    modifications: Modifications | None = None
    errors: GearErrors | None = None
    bodies: tuple = (None, None)
    #: the table sets the backlash (backlash, tooth thicknesses or centre distance given)
    backlash_given: bool = False

    @property
    def normal_backlash(self) -> float:
        """The pair's backlash along the line of action (m): the circumferential backlash
        on the operating pitch circles times cos(alpha_w) (ISO 21771:2007, spur gears);
        round-off below zero (GearPair accepts -1e-9 m as zero) counts as 0."""
        return max(self.pair.backlash, 0.0) * math.cos(self.pair.operating_pressure_angle)

    def table(self, static_load: float, **options) -> MeshTable:
        """:func:`from_geometry` at ``static_load`` (N) with these gears."""
        return from_geometry(self.pair, static_load, modifications=self.modifications, errors=self.errors,
                             **options)


def geometry_from_mapping(gears: dict, modifications: dict | None = None, errors: dict | None = None) -> GearSpec:
    """Gear data from TOML tables (dicts in, validated objects out).

    ``gears`` holds the :class:`GearPair` keys (SI numbers or unit strings); the
    ``modifications`` and ``errors`` tables may be passed separately or nested in it
    (TOML ``[gears.modifications]``, ``[gears.errors]``). Unknown keys anywhere raise
    :class:`ValidationError` naming the key. Example::

        [gears]
        z1 = 25
        z2 = 25
        module = "4 mm"
        face_width = "15 mm"
        pressure_angle = "20 deg"
        [gears.modifications.pinion]
        amount = "10 um"
        start_diameter = "102 mm"
        shape = "linear"
        [gears.errors]
        runout1 = "5 um"
    """
    if not isinstance(gears, dict):
        raise ValidationError("gears", gears, "must be a table of gear data")
    gears = dict(gears)
    for name, given in (("modifications", modifications), ("errors", errors)):
        if name in gears and given is not None:
            raise ValidationError(f"gears.{name}", gears[name], f"{name} given twice")
    modifications = gears.pop("modifications", modifications)
    errors = gears.pop("errors", errors)
    from ..units import to_si
    from .bodies import BODY_KEYS, bodies_from_mapping

    known = sorted(set(FIELD_UNITS) | set(BODY_KEYS)) + ["[gears.modifications]", "[gears.errors]"]
    unknown = sorted(set(gears) - set(FIELD_UNITS) - set(BODY_KEYS))
    if unknown:
        raise ValidationError(f"gears.{unknown[0]}", gears[unknown[0]],
                              f"unknown key of [gears]; known keys: {', '.join(known)}")
    body_values = {k: to_si(gears.pop(k), unit, f"gears.{k}") for k, unit in BODY_KEYS.items() if k in gears}
    pair = GearPair.from_mapping(gears)
    mods = modifications_from_mapping(modifications, pair) if modifications is not None else None
    errs = errors_from_mapping(errors, pair) if errors is not None else None
    backlash_given = any(k in gears for k in ("backlash", "tooth_thickness1", "tooth_thickness2", "centre_distance"))
    return GearSpec(pair, mods, errs, bodies_from_mapping(body_values, pair), backlash_given)


__all__ = ["from_geometry", "GearSpec", "geometry_from_mapping"]


def with_tip_relief(mesh: MeshTable, *, pinion: float | None = None,
                    gear: float | None = None) -> MeshTable:
    """The geometry-based ``mesh`` rebuilt with linear tip relief of the given amounts (m)
    on the pinion and/or the gear (``None`` keeps that gear's relief as it is; 0 removes it).

    A relief already on the gear keeps its start roll angle and shape; a new one is a
    *short* relief, starting at the highest point of single-tooth contact of that gear
    (path point D for the pinion, B for the gear), the usual design for the nominal load.
    """
    from .ste import TipRelief

    if mesh.rebuild is None or mesh.rebuild.name != "from_geometry":
        raise ValidationError("tip_relief", pinion if pinion is not None else gear,
                              f"needs a mesh computed from gear geometry ([gears] table); "
                              f"this one is {mesh.source}")
    kwargs = dict(mesh.rebuild.options)
    pair: GearPair = kwargs["pair"]
    mods = kwargs.get("modifications") or Modifications()
    r1, r2 = pair.radii_at([pair.path.D, pair.path.B])
    starts = {"pinion": (1, 2.0 * float(r1[0])), "gear": (2, 2.0 * float(r2[1]))}
    new = {}
    for name, amount in (("pinion", pinion), ("gear", gear)):
        old = getattr(mods, name)
        if amount is None:
            new[name] = old
            continue
        if isinstance(amount, bool) or not isinstance(amount, (int, float)) or not np.isfinite(amount) or amount < 0:
            raise ValidationError(f"tip_relief_{name}", amount, "must be a finite number >= 0 (m)")
        if amount == 0:
            new[name] = None
        elif old is not None:
            new[name] = TipRelief(float(amount), old.start_roll_angle, old.shape)
        else:
            gear_no, diameter = starts[name]
            new[name] = TipRelief.from_diameter(float(amount), diameter, pair, gear_no)
    kwargs["modifications"] = dataclasses.replace(mods, **new)  # root reliefs stay
    return from_geometry(static_load=mesh.static_load, **kwargs)
