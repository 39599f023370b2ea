"""Separations, loaded static transmission error (STE) and load sharing.

Conventions (SI: m, rad, N, N/m; positions in mesh cycles):

* The pair that enters contact at the integer mesh position ``N`` (point A of the path
  of contact) is in contact for ``0 <= xi = phi - N < eps_alpha``; it meshes pinion tooth
  ``N mod z1`` with gear tooth ``N mod z2``. Each mesh cycle thus starts with the
  double-contact zone, as :meth:`MeshTable.rectangular` does.
* The separation ``e_i`` (m) of pair i is the gap, along the line of action, that the
  rigid gears must close before the pair touches: positive where material is missing
  (tip relief, a recessed flank), negative where there is extra material.
* Loaded STE (Özgüven 1991 eq. 12; MODEL.md section 3): the approach ``x_s`` of the
  gears under the static load W0 solves ``sum_i k_i max(0, x_s - e_i) = W0``. The left
  side is continuous, increasing and piecewise linear in x_s, so the solve is exact:
  sort the e_i, and take the first j for which ``x_j = (W0 + sum_{i<=j} k_i e_i) /
  sum_{i<=j} k_i`` does not exceed the next separation. Pairs with ``e_i >= x_s`` carry
  no load (they dropped out). The pair force is ``k_i max(0, x_s - e_i)``.

Separations:

* tip relief (:class:`TipRelief`), on the pinion and the gear separately: amount C_a at
  the end of the involute (effective tip), starting at roll angle ``xi_s``:
  ``e = C_a ((xi - xi_s) / (xi_tip - xi_s))^p`` for xi > xi_s, p = 1 (linear) or 2
  (parabolic); xi is the involute roll angle ``tan(alpha_r)`` of the contact point, so
  the relief is linear/parabolic in roll length, the usual definition (ISO 21771;
  Smith, *Gear Noise and Vibration*, 2nd ed. 2003).
* pitch errors: a position error p_j (m, along the line of action) of each tooth flank,
  positive when the flank lags (is recessed); pair (j1, j2) gets ``p1[j1] + p2[j2]``.
  These are the cumulative pitch deviations of ISO 1328-1 projected on the line of
  action (only differences between teeth matter).
* runout: an eccentricity e_r (m) and phase (rad) per gear displaces the gear centre
  along the line of action by ``e_r sin(2 pi phi / z + phase)`` (the gear turns once in
  z mesh cycles); common to the pairs in contact.
* profile slope error f_Halpha (m) per gear, the same on all teeth: extra material
  growing linearly in roll angle from 0 at the start of the active profile to f_Halpha
  at its end (ISO 1328-1 sign: positive = more material at the tip), so
  ``e = -f_Halpha (xi - xi_SAP) / (xi_EAP - xi_SAP)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ValidationError
from ..units import to_si
from .geometry import GearPair
from .stiffness import pair_stiffness

SHAPES = {"linear": 1.0, "parabolic": 2.0}


# -------------------------------------------------------------------- modifications
@dataclass(frozen=True)
class TipRelief:
    """Tip relief of one gear: ``amount`` (m) at the effective tip, starting at the involute
    roll angle ``start_roll_angle`` (rad), ``shape`` "linear" or "parabolic"."""

    amount: float
    start_roll_angle: float
    shape: str = "linear"

    def __post_init__(self):
        for key in ("amount", "start_roll_angle"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValidationError(key, v, "must be a finite number (m for amount, rad for the roll angle)")
            object.__setattr__(self, key, float(v))
        if self.amount < 0:
            raise ValidationError("amount", self.amount, "a tip relief amount must be >= 0 (m)")
        if self.start_roll_angle < 0:
            raise ValidationError("start_roll_angle", self.start_roll_angle, "must be >= 0 (rad)")
        if self.shape not in SHAPES:
            raise ValidationError("shape", self.shape, f"must be one of {sorted(SHAPES)}")

    def separation(self, roll, tip_roll: float) -> np.ndarray:
        """Relief (m) at roll angles ``roll`` (rad) of a profile ending at ``tip_roll`` (rad)."""
        u = np.clip((np.asarray(roll, dtype=float) - self.start_roll_angle)
                    / (tip_roll - self.start_roll_angle), 0.0, None)
        return self.amount * u ** SHAPES[self.shape]

    @classmethod
    def from_diameter(cls, amount: float, start_diameter: float, pair: GearPair, gear: int,
                      shape: str = "linear") -> "TipRelief":
        """Relief starting at the diameter ``start_diameter`` (m) of gear ``gear`` (1 or 2)."""
        tooth = pair.gear(gear)
        if not 2 * tooth.base_radius < start_diameter < 2 * tooth.effective_tip_radius:
            raise ValidationError("start_diameter", start_diameter,
                                  f"must lie between the base and effective tip diameters of gear {gear}")
        return cls(amount, float(tooth.roll_angle(0.5 * start_diameter)), shape)


@dataclass(frozen=True)
class RootRelief:
    """Root relief of one gear: ``amount`` (m) at the start of the active profile (SAP),
    ending at the involute roll angle ``start_roll_angle`` (rad, above the SAP),
    ``e = C_f ((xi_s - xi) / (xi_s - xi_SAP))^p`` below it; ``shape`` "linear" or
    "parabolic" (the mirror image of :class:`TipRelief`, ISO 21771:2007 profile
    modifications)."""

    amount: float
    start_roll_angle: float
    shape: str = "linear"

    __post_init__ = TipRelief.__post_init__

    def separation(self, roll, sap_roll: float) -> np.ndarray:
        """Relief (m) at roll angles ``roll`` (rad) of a profile whose active part starts at ``sap_roll``."""
        u = np.clip((self.start_roll_angle - np.asarray(roll, dtype=float))
                    / (self.start_roll_angle - sap_roll), 0.0, None)
        return self.amount * u ** SHAPES[self.shape]

    @classmethod
    def from_diameter(cls, amount: float, start_diameter: float, pair: GearPair, gear: int,
                      shape: str = "linear") -> "RootRelief":
        """Root relief ending at the diameter ``start_diameter`` (m) of gear ``gear`` (1 or 2)."""
        tooth = pair.gear(gear)
        d_sap = 2.0 * tooth.base_radius * math.hypot(1.0, sap_roll_angle(pair, gear))
        if not d_sap < start_diameter < 2 * tooth.effective_tip_radius:
            raise ValidationError("start_diameter", start_diameter,
                                  f"must lie between the start of active profile ({d_sap:.6g} m) and the "
                                  f"effective tip diameter of gear {gear}")
        return cls(amount, float(tooth.roll_angle(0.5 * start_diameter)), shape)


@dataclass(frozen=True)
class Modifications:
    """Profile modifications of the pair: tip relief (``pinion``, ``gear``) and root relief
    (``pinion_root``, ``gear_root``) on either gear."""

    pinion: TipRelief | None = None
    gear: TipRelief | None = None
    pinion_root: RootRelief | None = None
    gear_root: RootRelief | None = None

    def check(self, pair: GearPair) -> None:
        """Refuse a tip relief that starts at or beyond the end of the involute, and a root
        relief that ends at or below the start of the active profile."""
        for i, relief in ((1, self.pinion), (2, self.gear)):
            if relief is not None and relief.start_roll_angle >= tip_roll_angle(pair, i):
                raise ValidationError("start_roll_angle", relief.start_roll_angle,
                                      f"the relief of gear {i} must start below its effective tip "
                                      f"(roll angle {tip_roll_angle(pair, i):.6g} rad)")
        for i, relief in ((1, self.pinion_root), (2, self.gear_root)):
            if relief is not None and relief.start_roll_angle <= sap_roll_angle(pair, i):
                raise ValidationError("start_roll_angle", relief.start_roll_angle,
                                      f"the root relief of gear {i} must end above its start of active "
                                      f"profile (roll angle {sap_roll_angle(pair, i):.6g} rad)")


@dataclass(frozen=True)
class GearErrors:
    """Manufacturing errors (m, rad). Empty ``pitch_error`` tuples mean none; otherwise one
    flank position error per tooth (z1 resp. z2 values). See the module docstring."""

    pitch_error1: tuple = ()
    pitch_error2: tuple = ()
    runout1: float = 0.0
    runout_phase1: float = 0.0
    runout2: float = 0.0
    runout_phase2: float = 0.0
    profile_slope1: float = 0.0
    profile_slope2: float = 0.0

    def __post_init__(self):
        for key in ("pitch_error1", "pitch_error2"):
            arr = np.asarray(getattr(self, key), dtype=float).ravel()
            if not np.all(np.isfinite(arr)):
                raise ValidationError(key, arr.tolist(), "every pitch error must be finite (m)")
            object.__setattr__(self, key, tuple(arr.tolist()))
        for key in ("runout1", "runout_phase1", "runout2", "runout_phase2", "profile_slope1", "profile_slope2"):
            v = getattr(self, key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValidationError(key, v, "must be a finite number (m, or rad for a phase)")
            object.__setattr__(self, key, float(v))
        for key in ("runout1", "runout2"):
            if getattr(self, key) < 0:
                raise ValidationError(key, getattr(self, key), "an eccentricity must be >= 0 (m)")

    def check(self, pair: GearPair) -> None:
        for key, z in (("pitch_error1", pair.z1), ("pitch_error2", pair.z2)):
            n = len(getattr(self, key))
            if n not in (0, z):
                raise ValidationError(key, f"{n} values", f"needs one value per tooth ({z}) or none")

    @property
    def varies_per_tooth(self) -> bool:
        """True when the errors differ from tooth to tooth (hunting period needed)."""
        pitch = any(len(p) and np.ptp(p) > 0 for p in (self.pitch_error1, self.pitch_error2))
        return bool(pitch or self.runout1 > 0 or self.runout2 > 0)


def tip_roll_angle(pair: GearPair, gear: int) -> float:
    """Roll angle (rad) at the effective tip (end of the involute) of gear 1 or 2."""
    tooth = pair.gear(gear)
    return float(tooth.roll_angle(tooth.effective_tip_radius))


def sap_roll_angle(pair: GearPair, gear: int) -> float:
    """Roll angle (rad) at the start of the active profile of gear 1 or 2 (path point A for
    the pinion, E for the gear)."""
    p = pair.path
    if gear == 1:
        return p.A / pair.gear(1).base_radius
    return (p.t1t2 - p.E) / pair.gear(2).base_radius


def period_of(pair: GearPair, errors: GearErrors | None) -> int:
    """Table period in mesh cycles: 1 for identical teeth, lcm(z1, z2) otherwise."""
    return math.lcm(pair.z1, pair.z2) if errors is not None and errors.varies_per_tooth else 1


# ---------------------------------------------------------------------- separations
def separations(pair: GearPair, phi, entry, modifications: Modifications | None = None,
                errors: GearErrors | None = None) -> np.ndarray:
    """Separation e (m) of the pair that entered at integer ``entry``, at positions ``phi``.

    ``phi`` (mesh cycles) and ``entry`` broadcast together; the engagement is
    ``xi = phi - entry`` and the contact point ``g = g_A + xi p_b``.
    """
    phi = np.asarray(phi, dtype=float)
    entry = np.asarray(entry)
    g = pair.path.A + (phi - entry) * pair.base_pitch
    roll1 = g / pair.gear(1).base_radius
    roll2 = (pair.path.t1t2 - g) / pair.gear(2).base_radius
    e = np.zeros(np.broadcast(phi, entry).shape)
    if modifications is not None:
        if modifications.pinion is not None:
            e = e + modifications.pinion.separation(roll1, tip_roll_angle(pair, 1))
        if modifications.gear is not None:
            e = e + modifications.gear.separation(roll2, tip_roll_angle(pair, 2))
        if modifications.pinion_root is not None:
            e = e + modifications.pinion_root.separation(roll1, sap_roll_angle(pair, 1))
        if modifications.gear_root is not None:
            e = e + modifications.gear_root.separation(roll2, sap_roll_angle(pair, 2))
    if errors is not None:
        rb1, rb2, p = pair.gear(1).base_radius, pair.gear(2).base_radius, pair.path
        if errors.profile_slope1:
            sap, eap = p.A / rb1, p.E / rb1
            e = e - errors.profile_slope1 * (roll1 - sap) / (eap - sap)
        if errors.profile_slope2:
            sap, eap = (p.t1t2 - p.E) / rb2, (p.t1t2 - p.A) / rb2
            e = e - errors.profile_slope2 * (roll2 - sap) / (eap - sap)
        if errors.pitch_error1:
            e = e + np.asarray(errors.pitch_error1)[np.mod(entry, pair.z1)]
        if errors.pitch_error2:
            e = e + np.asarray(errors.pitch_error2)[np.mod(entry, pair.z2)]
        e = e + errors.runout1 * np.sin(2 * np.pi * phi / pair.z1 + errors.runout_phase1)
        e = e + errors.runout2 * np.sin(2 * np.pi * phi / pair.z2 + errors.runout_phase2)
    return e


# ------------------------------------------------------------------------- the solve
def solve_load_sharing(stiffness, separation, load: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact solve of ``sum_i k_i max(0, x - e_i) = W0`` at every row.

    ``stiffness`` k (N/m) and ``separation`` e (m) are (N, P) arrays, one column per
    candidate pair; a pair not in contact geometrically has k = 0 (its e is ignored).
    ``load`` W0 (N) > 0. Returns ``x_s`` (N,) in m and the pair forces (N, P) in N.
    """
    k = np.atleast_2d(np.asarray(stiffness, dtype=float))
    e = np.atleast_2d(np.asarray(separation, dtype=float))
    if k.shape != e.shape:
        raise ValidationError("separation", e.shape, f"must have the shape of stiffness {k.shape}")
    if not (math.isfinite(load) and load > 0):
        raise ValidationError("static_load", load, "must be a finite number > 0 (N)")
    if np.any(k < 0) or np.any(~np.isfinite(k)):
        raise ValidationError("stiffness", float(np.min(k)), "pair stiffnesses must be finite and >= 0")
    present = k > 0
    if not np.all(present.any(axis=1)):
        raise ValidationError("stiffness", 0.0, "at least one pair must be in contact at every position")
    e_eff = np.where(present, e, np.inf)
    order = np.argsort(e_eff, axis=1)
    ks = np.take_along_axis(k, order, axis=1)
    es = np.take_along_axis(e_eff, order, axis=1)
    cum_k = np.cumsum(ks, axis=1)
    cum_ke = np.cumsum(np.where(ks > 0, ks * np.where(np.isfinite(es), es, 0.0), 0.0), axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        candidate = (load + cum_ke) / cum_k
    next_e = np.concatenate([es[:, 1:], np.full((es.shape[0], 1), np.inf)], axis=1)
    valid = (candidate <= next_e) & (cum_k > 0)
    first = np.argmax(valid, axis=1)  # smallest j whose solution stays below the next gap
    x = candidate[np.arange(k.shape[0]), first]
    force = np.where(present, k * np.clip(x[:, None] - e_eff, 0.0, None), 0.0)
    return x, force


# -------------------------------------------------------------------- whole period
@dataclass(frozen=True)
class SteResult:
    """Loaded STE over one period at static load ``static_load`` (N).

    Arrays over the ``n`` uniform samples ``phi_i = i * period / n`` (mesh cycles):
    ``static_te`` x_s (m), ``loaded_stiffness`` (N/m, sum over the pairs carrying load:
    the slope of the load-deflection curve at x_s), ``geometric_stiffness`` (N/m, sum over
    all pairs on the path of contact). Per candidate pair (columns): ``entry`` (integer
    mesh position where it entered), ``xi`` (engagement, mesh cycles), ``pair_stiffness``
    (N/m, 0 when not on the path), ``separation`` (m), ``force`` (N).
    """

    phi: np.ndarray
    period: int
    static_load: float
    static_te: np.ndarray
    loaded_stiffness: np.ndarray
    geometric_stiffness: np.ndarray
    entry: np.ndarray
    xi: np.ndarray
    pair_stiffness: np.ndarray
    separation: np.ndarray
    force: np.ndarray = field(repr=False)

    @property
    def peak_to_peak(self) -> float:
        """Peak-to-peak of the loaded STE (m)."""
        return float(np.ptp(self.static_te))


def loaded_ste(pair: GearPair, static_load: float, *, modifications: Modifications | None = None,
               errors: GearErrors | None = None, samples_per_cycle: int = 200, n_points: int = 32,
               plane_strain: bool = True) -> SteResult:
    """Loaded STE and pair forces over one period (1 or lcm(z1, z2) mesh cycles).

    ``static_load`` W0 (N); ``samples_per_cycle`` uniform samples per mesh cycle;
    ``n_points``, ``plane_strain``: see :func:`.stiffness.tooth_compliance`.
    """
    if isinstance(samples_per_cycle, bool) or not isinstance(samples_per_cycle, (int, np.integer)) \
            or samples_per_cycle < 8:
        raise ValidationError("samples_per_cycle", samples_per_cycle, "must be an integer >= 8")
    if modifications is not None:
        modifications.check(pair)
    if errors is not None:
        errors.check(pair)
    n = int(samples_per_cycle)
    eps = pair.contact_ratio
    q = np.arange(int(math.ceil(eps)) + 1)
    # one cycle: the pair entered q cycles ago is at xi = j/n + q (exact fractions)
    xi_cycle = np.arange(n)[:, None] / n + q[None, :]
    on_path = xi_cycle < eps
    k_cycle = np.zeros(xi_cycle.shape)
    k_cycle[on_path] = pair_stiffness(pair, xi_cycle[on_path], n_points=n_points, plane_strain=plane_strain)
    period = period_of(pair, errors)
    cycle = np.repeat(np.arange(period), n)
    phi = np.arange(period * n) / n
    entry = cycle[:, None] - q[None, :]
    xi = np.tile(xi_cycle, (period, 1))
    k = np.tile(k_cycle, (period, 1))
    e = separations(pair, phi[:, None], entry, modifications, errors)
    x_s, force = solve_load_sharing(k, e, static_load)
    loaded = np.sum(np.where(force > 0, k, 0.0), axis=1)
    return SteResult(phi=phi, period=period, static_load=float(static_load), static_te=x_s,
                     loaded_stiffness=loaded, geometric_stiffness=k.sum(axis=1), entry=entry, xi=xi,
                     pair_stiffness=k, separation=e, force=force)


def engagement_load_share(pair: GearPair, static_load: float, xi, *,
                          modifications: Modifications | None = None, n_points: int = 32,
                          plane_strain: bool = True) -> np.ndarray:
    """Static load share (-) of one pair at its engagement positions ``xi`` in [0, eps].

    The pair is taken as in contact on the closed interval [0, eps] (its share at the end
    points is the limit from inside); the neighbours ``N = +-1, +-2, ...`` are on the path
    where ``0 <= xi - N < eps``. Modifications are included; tooth-to-tooth errors are
    not (this is the nominal pair that the mesh table's engagement curves describe).
    """
    xi = np.asarray(xi, dtype=float)
    eps = pair.contact_ratio
    qmax = int(math.ceil(eps)) + 1
    offsets = np.arange(-qmax, qmax + 1)  # column c: the pair that entered at -offset
    xi_all = xi[:, None] + offsets[None, :]
    on_path = (xi_all >= 0) & (xi_all < eps)
    centre = offsets == 0
    on_path[:, centre] = (xi >= -1e-12)[:, None] & (xi <= eps + 1e-12)[:, None]
    k = np.zeros(xi_all.shape)
    k[on_path] = pair_stiffness(pair, np.clip(xi_all[on_path], 0.0, eps), n_points=n_points,
                                plane_strain=plane_strain)
    e = separations(pair, xi[:, None], -offsets[None, :], modifications, None)
    _, force = solve_load_sharing(k, e, static_load)
    return force[:, centre].ravel() / static_load


# ------------------------------------------------------------------------ mappings
def modifications_from_mapping(d: dict, pair: GearPair) -> Modifications:
    """Modifications from a TOML ``[modifications]`` table: sub-tables ``pinion`` and/or
    ``gear`` (tip relief) and ``pinion_root`` and/or ``gear_root`` (root relief), each with
    ``amount`` (m or unit string), either ``start_roll_angle`` (rad or string) or
    ``start_diameter`` (m or string: where the relief starts, towards the tip for tip
    relief, towards the root for root relief), and ``shape`` ("linear"/"parabolic")."""
    if not isinstance(d, dict):
        raise ValidationError("modifications", d, "must be a table")
    unknown = sorted(set(d) - {"pinion", "gear", "pinion_root", "gear_root"})
    if unknown:
        raise ValidationError(f"modifications.{unknown[0]}", d[unknown[0]],
                              "unknown key; use pinion, gear (tip relief), pinion_root, gear_root (root relief)")
    out = {}
    for name, gear in (("pinion", 1), ("gear", 2), ("pinion_root", 1), ("gear_root", 2)):
        cls = RootRelief if name.endswith("_root") else TipRelief
        sub = d.get(name)
        if sub is None:
            continue
        prefix = f"modifications.{name}"
        if not isinstance(sub, dict):
            raise ValidationError(prefix, sub, "must be a table with amount and start_roll_angle or start_diameter")
        bad = sorted(set(sub) - {"amount", "start_roll_angle", "start_diameter", "shape"})
        if bad:
            raise ValidationError(f"{prefix}.{bad[0]}", sub[bad[0]], "unknown key; known: amount, "
                                  "start_roll_angle, start_diameter, shape")
        if "amount" not in sub:
            raise ValidationError(f"{prefix}.amount", None, "is required (m)")
        if ("start_roll_angle" in sub) == ("start_diameter" in sub):
            raise ValidationError(f"{prefix}.start_roll_angle", sub.get("start_roll_angle"),
                                  "give exactly one of start_roll_angle and start_diameter")
        amount = to_si(sub["amount"], "m", f"{prefix}.amount")
        shape = sub.get("shape", "linear")
        try:
            if "start_diameter" in sub:
                relief = cls.from_diameter(amount, to_si(sub["start_diameter"], "m", f"{prefix}.start_diameter"),
                                           pair, gear, shape)
            else:
                relief = cls(amount, to_si(sub["start_roll_angle"], "rad", f"{prefix}.start_roll_angle"), shape)
        except ValidationError as exc:
            raise ValidationError(f"{prefix}.{exc.key}", exc.value, exc.rule) from None
        out[name] = relief
    mods = Modifications(**out)
    try:
        mods.check(pair)
    except ValidationError as exc:
        raise ValidationError(f"modifications.{exc.key}", exc.value, exc.rule) from None
    return mods


_ERROR_UNITS = {"pitch_error1": "m", "pitch_error2": "m", "runout1": "m", "runout_phase1": "rad",
                "runout2": "m", "runout_phase2": "rad", "profile_slope1": "m", "profile_slope2": "m"}


def errors_from_mapping(d: dict, pair: GearPair) -> GearErrors:
    """Errors from a TOML ``[errors]`` table; keys as :class:`GearErrors` fields; pitch errors
    are lists (numbers in m or unit strings), one per tooth."""
    if not isinstance(d, dict):
        raise ValidationError("errors", d, "must be a table")
    unknown = sorted(set(d) - set(_ERROR_UNITS))
    if unknown:
        raise ValidationError(f"errors.{unknown[0]}", d[unknown[0]], f"unknown key; known: {sorted(_ERROR_UNITS)}")
    kw = {}
    for key, value in d.items():
        if key.startswith("pitch_error"):
            if not isinstance(value, (list, tuple)):
                raise ValidationError(f"errors.{key}", value, "must be a list with one value per tooth")
            kw[key] = tuple(to_si(v, "m", f"errors.{key}[{i}]") for i, v in enumerate(value))
        else:
            kw[key] = to_si(value, _ERROR_UNITS[key], f"errors.{key}")
    for i in (1, 2):  # a phase of no eccentricity does nothing
        if f"runout_phase{i}" in kw and not kw.get(f"runout{i}", 0.0) > 0:
            raise ValidationError(f"errors.runout_phase{i}", d[f"runout_phase{i}"],
                                  f"has no effect without a runout{i} > 0")
    try:
        errs = GearErrors(**kw)
        errs.check(pair)
    except ValidationError as exc:
        raise ValidationError(exc.key if exc.key.startswith("errors.") else f"errors.{exc.key}",
                              exc.value, exc.rule) from None
    return errs


__all__ = ["TipRelief", "RootRelief", "sap_roll_angle", "Modifications", "GearErrors", "SteResult", "separations", "solve_load_sharing",
           "loaded_ste", "engagement_load_share", "period_of", "tip_roll_angle",
           "modifications_from_mapping", "errors_from_mapping"]
