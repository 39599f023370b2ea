"""Every option of a run, defined once: the run settings of an operating point
(:class:`Settings`), the options of the shooting solver (:class:`ShootingOptions`) and of a
continuation sweep (:func:`check_continuation`), each with its type, default, rule, unit and
meaning.

The tables :data:`RUN_SETTINGS` and :data:`SHOOTING_OPTIONS` are the single source: the
dataclasses are generated from them, ``config.SETTINGS_KEYS`` is their list of names, and
``tests/test_options_schema.py`` checks that the keyword arguments of
:func:`dytem_fast.simulate`, :func:`dytem_fast.sweep` and the options of ``dytem run``
have the same names and defaults. Plain Python (no numba): configuration loads without
compiling anything.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable, NamedTuple

import numpy as np

from .errors import ValidationError
from .schema import METHODS, MODELS, N_RED, PC_HEAD, PC_UNIT, PC_VALUES, SOLVERS, STARTS

#: model "dytem-qs" (quasi-static bearings, kernel.rhs.mesh_force) is accepted where both bearing
#: natural frequencies sqrt(k/m) are at least this multiple of the mesh frequency (rad/s):
#: their dynamic amplification of a mesh harmonic n is 1 / (1 - (n w_m / w_b)^2), and
#: the bearing deflection enters the mesh force only as q k_m / (1 + q k_m)
QS_BEARING_RATIO = 20.0
SETTLED_TOLERANCE = 0.01  # of W0
#: largest ``orders`` setting (mesh orders recorded per point; 2 columns per half order)
MAX_ORDERS = 20
#: largest ``poincare`` and ``max_period`` settings (issue 12)
MAX_POINCARE = 100_000
MAX_PERIOD = 64
#: cost limits of one operating point (issue 15): far above any study (the paper runs
#: 100 + 20 cycles at 50 points), low enough that a slip (1e9) is an error, not a job
#: that fills the memory (the kernel holds 6 x points_per_cycle floats per thread, a
#: history 16 floats per output point) or runs for weeks
SETTINGS_MAX = {"settle_cycles": 100_000, "record_cycles": 10_000, "points_per_cycle": 10_000,
                "substeps": 10_000}
MAX_RECORD_POINTS = 2_000_000
MAX_STEPS_LIMIT = 10**12


# --------------------------------------------------------------------- the rules
def one_of(allowed) -> Callable:
    """A name among ``allowed``."""
    def check(key, val):
        if val not in allowed:
            raise ValidationError(key, val, f"must be one of {', '.join(allowed)}")
    check.rule = f"one of {', '.join(allowed)}"
    return check


def _whole(val) -> bool:
    return not isinstance(val, bool) and isinstance(val, (int, np.integer))


def at_least(lo: int, hi: int | None = None, why: str = "") -> Callable:
    """A whole number >= lo (and <= hi, ``why`` saying what the upper limit protects)."""
    def check(key, val):
        if not _whole(val) or val < lo:
            raise ValidationError(key, val, f"must be a whole number >= {lo}")
        if hi is not None and val > hi:
            shown = f"{hi:.0e}" if hi >= 10_000 else str(hi)  # the cost limits: 1e+05
            raise ValidationError(key, val, f"must be <= {shown} {why}")
    check.rule = f"whole number >= {lo}" + (f", <= {hi}" if hi is not None else "")
    return check


def from_to(lo: int, hi: int) -> Callable:
    """A whole number from lo to hi."""
    shown = f"{hi:.0e}" if hi >= 10**9 else str(hi)  # max_steps: 1e+12

    def check(key, val):
        if not _whole(val) or not lo <= val <= hi:
            raise ValidationError(key, val, f"must be a whole number from {lo} to {shown}")
    check.rule = f"whole number from {lo} to {hi}"
    return check


def optional(inner: Callable) -> Callable:
    """None (the automatic value) or a value that ``inner`` accepts."""
    def check(key, val):
        if val is not None:
            inner(key, val)
    check.rule = f"none (automatic) or {inner.rule}"
    return check


def positive(lo: float | None = None, why: str = "") -> Callable:
    """A finite number > 0 (and >= lo)."""
    def check(key, val):
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val) or val <= 0:
            raise ValidationError(key, val, "must be a finite number > 0")
        if lo is not None and val < lo:
            raise ValidationError(key, val, f"must be >= {lo:g} {why}")
    check.rule = "finite number > 0" + (f", >= {lo:g}" if lo is not None else "")
    return check


def flag(key, val):
    if not isinstance(val, (bool, np.bool_)):
        raise ValidationError(key, val, "must be true or false")


flag.rule = "true or false"


class Option(NamedTuple):
    """One option: its name, Python type, default, check ``(key, value) -> None`` (raises
    ValidationError), SI unit and meaning."""

    name: str
    type: type
    default: object
    check: Callable
    unit: str
    help: str


_COST = "(a cost limit: split the run, or use start = \"shooting\" for steady states)"

#: The run settings of one operating point (simulate, sweep, [settings] of a sweep file).
RUN_SETTINGS = (
    Option("method", str, "ste", one_of(METHODS), "-", "ste (time-varying mesh) or approximate"),
    Option("model", str, "dytem", one_of(MODELS), "-", "dytem (6 DOF), dyte (gear pair only) or "
           "dytem-qs (quasi-static bearings)"),
    Option("start", str, "steady", one_of(STARTS), "-", "steady, transient or shooting"),
    Option("settle_cycles", int, 100, at_least(0, SETTINGS_MAX["settle_cycles"], _COST),
           "mesh cycles", "mesh cycles before recording"),
    Option("record_cycles", int, 20, at_least(1, SETTINGS_MAX["record_cycles"], _COST),
           "mesh cycles", "mesh cycles recorded"),
    Option("points_per_cycle", int, 50, at_least(2, SETTINGS_MAX["points_per_cycle"], _COST),
           "-", "output points per mesh cycle"),
    Option("solver", str, "adaptive", one_of(SOLVERS), "-", "adaptive or fixed"),
    Option("rtol", float, 1e-6, positive(1e-13, "(double precision)"), "-",
           "relative tolerance (adaptive)"),
    Option("atol", float, 1e-12, positive(), "SI", "absolute tolerance, SI units of the states"),
    Option("substeps", int, 8, at_least(1, SETTINGS_MAX["substeps"], _COST), "-",
           "steps per output interval (fixed solver)"),
    Option("max_step", float, 0.25, positive(), "mesh cycles", "largest step"),
    Option("max_steps", int, None, optional(from_to(1, MAX_STEPS_LIMIT)), "-",
           "attempted-step budget (default 20000 per mesh cycle)"),
    Option("locate_switches", bool, True, flag, "-", "locate contact switches on the dense output"),
    Option("breakpoints", bool, True, flag, "-", "end steps on the jumps of the mesh table"),
    Option("orders", int, 5, at_least(0, MAX_ORDERS, "(mesh orders recorded per point)"), "-",
           "mesh orders 0.5 .. orders whose amplitudes are reported"),
    Option("poincare", int, 0, from_to(0, MAX_POINCARE), "-",
           "Poincare samples kept per point (issue 12; 0: none, the kernel does no extra work)"),
    Option("max_period", int, 8, from_to(1, MAX_PERIOD), "excitation periods",
           "the longest period the response classifier names period-k"),
)
#: the run settings that ``simulate`` does not take (Poincare sampling is a sweep's)
SWEEP_ONLY_SETTINGS = ("poincare", "max_period")


def _check_settings(s) -> None:
    """The rules of :data:`RUN_SETTINGS`, then those that join two settings."""
    for opt in RUN_SETTINGS:
        opt.check(opt.name, getattr(s, opt.name))
    if s.record_cycles * s.points_per_cycle > MAX_RECORD_POINTS:
        raise ValidationError("record_cycles", s.record_cycles, f"x points_per_cycle "
                              f"({s.points_per_cycle}) must be <= {MAX_RECORD_POINTS:.0e} "
                              "output points (the history's memory)")
    if 0 < s.poincare < 4:
        raise ValidationError("poincare", s.poincare, "must be 0 (off) or >= 4 (period-k is "
                              "named from its repetition over four periods: k <= poincare / 4)")
    if s.poincare > s.record_cycles:
        raise ValidationError("poincare", s.poincare, f"must be <= record_cycles "
                              f"({s.record_cycles}): one sample per mesh cycle (per table "
                              "period) of the recording window")
    if s.model == "dytem-qs" and s.start == "shooting":
        raise ValidationError("model", s.model, "quasi-static bearings are not available "
                              "with start = 'shooting' (use dytem)")


class _SettingsSizes:
    """What the kernel needs to know of the settings: run length and array sizes."""

    @property
    def total_cycles(self) -> int:
        return self.settle_cycles + self.record_cycles

    @property
    def reduction_size(self) -> int:
        """Length of the kernel's reduction array: the fixed reductions plus the four
        order sums of each half order 0.5, 1, ..., ``orders`` (kernel.output.accumulate_orders)."""
        return N_RED + 4 * 2 * self.orders + self.poincare_block

    @property
    def poincare_block(self) -> int:
        """Length of the kernel's Poincare block (kernel.output.sample_poincare): 0 when off, else
        room for ``poincare`` samples rounded up to a multiple of kernel.layout.PC_UNIT."""
        if self.poincare == 0:
            return 0
        need = PC_HEAD + PC_VALUES * self.poincare
        return PC_UNIT * -(-need // PC_UNIT)

    @property
    def step_budget(self) -> int:
        """max_steps, or 20000 attempted steps per mesh cycle."""
        if self.max_steps is not None:
            return int(self.max_steps)
        return 20000 * self.total_cycles


def _dataclass(name: str, table: tuple, doc: str, check, bases=()) -> type:
    """A frozen dataclass with one field per option of ``table``, checked on creation."""
    fields = [(o.name, o.type | None if o.default is None else o.type, o.default) for o in table]
    return dataclasses.make_dataclass(name, fields, bases=bases, frozen=True,
                                      namespace={"__post_init__": check, "__doc__": doc,
                                                 "__module__": __name__})


Settings = _dataclass("Settings", RUN_SETTINGS, "Run settings of one operating point "
                      "(validated; fields: :data:`RUN_SETTINGS`).", _check_settings,
                      (_SettingsSizes,))
#: the names of the run settings, in order (the [settings] keys of a sweep file)
SETTING_NAMES = tuple(o.name for o in RUN_SETTINGS)


# ------------------------------------------------------------------ shooting
#: default Newton tolerance of the shooting residual (dytem_fast.shooting, module docstring)
SHOOTING_TOL = 1e-6
#: default longest period sought by the shooting fallback, in table periods
SHOOTING_MAX_PERIOD = 8


def _shooting_check(lo=None):
    """A shooting option's rule (a finite number > 0, or a whole number >= lo); errors name
    the key ``shooting.<name>``."""
    inner = positive() if lo is None else at_least(lo)

    def check(key, val):
        try:
            inner(key, val)
        except ValidationError as exc:
            raise ValidationError(f"shooting.{key}", val, exc.rule) from None
    return check


def _shooting_flag(key, val):
    if not isinstance(val, (bool, np.bool_)):
        raise ValidationError(f"shooting.{key}", val, "must be true or false")


#: Options of the shooting solver (dytem_fast.shooting; all dimensionless unless stated).
SHOOTING_OPTIONS = (
    Option("tol", float, SHOOTING_TOL, _shooting_check(), "-",
           "Newton stops when the shooting residual is <= tol"),
    Option("max_iterations", int, 12, _shooting_check(1), "-",
           "Newton iterations (Jacobian solves) at most, per attempt"),
    Option("fd_step", float, 1e-3, _shooting_check(), "energy units",
           "finite-difference step of the Jacobian"),
    Option("trust_radius", float, 0.5, _shooting_check(), "energy units",
           "largest Newton step (1 = a deviation carrying the static mesh strain energy)"),
    Option("floquet_refresh", float, 1e-2, _shooting_check(), "energy units",
           "recompute the Jacobian at the converged orbit when the last one was taken "
           "farther than this from it"),
    Option("subharmonic", bool, True, _shooting_flag, "-",
           "on failure, also try period-k orbits, k = 2 .. max_period table periods"),
    Option("max_period", int, SHOOTING_MAX_PERIOD, _shooting_check(1), "table periods",
           "the longest period sought"),
    Option("fallback", bool, True, _shooting_flag, "-",
           "time-march when Newton fails (else report the failure with NaN metrics)"),
    Option("record_window", bool, False, _shooting_flag, "-",
           "record record_cycles from a converged orbit instead of its one period"),
)


def _check_shooting(s) -> None:
    for opt in SHOOTING_OPTIONS:
        opt.check(opt.name, getattr(s, opt.name))


class _FromAny:
    @classmethod
    def from_any(cls, value):
        """Options from None (defaults), an instance, or a mapping of option names."""
        if value is None:
            return cls()
        if isinstance(value, cls):
            return value
        if isinstance(value, dict):
            names = [f.name for f in dataclasses.fields(cls)]
            unknown = set(value) - set(names)
            if unknown:
                raise ValidationError(f"shooting.{sorted(unknown)[0]}", value[sorted(unknown)[0]],
                                      f"unknown option; known: {', '.join(names)}")
            return cls(**value)
        raise ValidationError("shooting", value, "must be a mapping of shooting options")


ShootingOptions = _dataclass("ShootingOptions", SHOOTING_OPTIONS, "Options of the shooting "
                             "solver (validated; fields: :data:`SHOOTING_OPTIONS`).",
                             _check_shooting, (_FromAny,))


# -------------------------------------------------------------- continuation
#: continuation directions of a sweep by shooting ("none": every speed shot on its own)
DIRECTIONS = ("up", "down", "both", "none")
#: the options of a continuation sweep, besides the run settings (sweep-file [settings] keys)
CONTINUATION_KEYS = ("direction", "middle", "segments", "shooting")


def check_continuation(direction="none", middle=True, segments=None, shooting=None, *,
                       prefix: str = "") -> dict:
    """The options of a continuation sweep, validated (the one place they are checked);
    returns {"direction", "middle", "segments", "shooting"}. ``prefix`` goes before every
    key an error names ("settings." for a sweep file)."""
    if direction not in DIRECTIONS:
        raise ValidationError(f"{prefix}direction", direction, f"must be one of {', '.join(DIRECTIONS)}")
    if not isinstance(middle, bool):
        raise ValidationError(f"{prefix}middle", middle, "must be true or false")
    try:
        ShootingOptions.from_any(shooting)
    except ValidationError as exc:
        raise ValidationError(f"{prefix}{exc.key}", exc.value, exc.rule) from None
    if segments is not None and (isinstance(segments, bool) or not isinstance(segments, int) or segments < 1):
        raise ValidationError(f"{prefix}segments", segments, "must be a whole number >= 1 (leave it "
                              "out: automatic)")
    shooting = {} if shooting is None else shooting
    return {"direction": direction, "middle": middle, "segments": segments,
            "shooting": dict(shooting) if isinstance(shooting, dict) else shooting}


# -------------------------------------------------------------- run-up / run-down
#: march directions of a time-marched run-up / run-down (issue 12, dytem_fast.runup):
#: "both" runs "up" then "down" (two chains per system variant)
MARCHES = ("up", "down", "both")


def check_march(march, rpm: np.ndarray) -> tuple[str, ...]:
    """The march directions of a run-up / run-down ``march`` over the speeds ``rpm``."""
    if march not in MARCHES:
        raise ValidationError("march", march, f"must be one of {', '.join(MARCHES)}")
    if np.unique(rpm).size != rpm.size:
        raise ValidationError("rpm", rpm.tolist() if rpm.size < 20 else f"{rpm.size} speeds",
                              "a run-up / run-down steps along speed: distinct speeds needed "
                              "(a speed given twice)")
    return ("up", "down") if march == "both" else (march,)
