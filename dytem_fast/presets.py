"""The paper's example systems A-E (Ozguven 1991, Tables 1 and 2; MODEL.md section 8).

Kubo's test rig: a 25/25 tooth pair, module 4 mm, base diameter 94 mm, on torsionally
compliant shafts between a drive inertia and a load inertia, with bearings of the
stiffness and damping of Table 2. Values are the paper's (lb, in, s) converted with
1 lbf = 4.4482216152605 N and 1 in = 0.0254 m.

The mesh is a rectangular stiffness wave of contact ratio 1.56 whose time mean is the
paper's 1.477e6 lb/in (2.58662e8 N/m), with the STE of a perfect involute at the nominal
load (MODEL.md section 6). The paper does not give its STE curve (it came from the
program STEP), and the double/single stiffness ratio of the wave sets the excitation
amplitude (STE peak-to-peak W0 (1/k_s - 1/k_d)), so the ratio is a modelling choice
that the results depend on; ``STIFFNESS_RATIO`` = 1.5 is ours:

* 2 (identical pairs, the ideal wave) gives an STE peak-to-peak of 6.9 um, tooth
  separation over 40 % of the cycle and dynamic factors above 5;
* 1.5 gives 3.8 um; the geometry-based table of the Table 1 pair
  (``MeshTable.from_geometry(dytem_fast.mesh.geometry.kubo1991(), W0)``) gives a
  max/min stiffness ratio of 1.8 and 4.7 um (5.6 um when scaled to the paper's mean
  stiffness), with sharp pair entries and exits.

With 1.5 the five systems show every qualitative finding of the paper (MODEL.md
section 9, checked in tests/test_sweep.py); the curves of the other two excitations are
in the issue notes.

>>> from dytem_fast.presets import ozguven1991
>>> sys_a = ozguven1991("A")
>>> round(sys_a.static_load, 1)   # W0 = TD / R1 (N)
2295.3
"""

from __future__ import annotations

from .errors import ValidationError
from .mesh.table import MeshTable
from .system import GearSystem

LBF = 4.4482216152605  # N
INCH = 0.0254  # m

_INERTIA = LBF * INCH  # lb in s^2 -> kg m^2
_MASS = LBF / INCH  # lb s^2/in -> kg
_TORQUE = LBF * INCH  # lb in -> N m
_LIN_STIFF = LBF / INCH  # lb/in -> N/m
_ROT_STIFF = LBF * INCH  # lb in/rad -> N m/rad
_LIN_DAMP = LBF / INCH  # lb s/in -> N s/m

#: Table 2: bearing stiffness k1 = k2 (lb/in), kt1, kt2 (lb in/rad), c1 = c2 (lb s/in).
TABLE2 = {
    "A": (2.0e10, 1.7e4, 3.0e4, 2000.0),
    "B": (2.0e10, 1.7e6, 3.0e6, 2000.0),
    "C": (1.477e7, 1.7e4, 3.0e4, 50.0),
    "D": (1.477e6, 1.7e4, 3.0e4, 50.0),
    "E": (1.477e7, 1.7e4, 3.0e4, 500.0),
}

#: Natural frequencies the paper reports in Table 2 (rad/s, the non-zero ones it prints).
TABLE2_FREQUENCIES = {
    "A": (907.0, 2179.0, 31525.0),
    "B": (8400.0, 20734.0, 35765.0),
    "C": (907.0, 2179.0, 27890.0, 52496.0, 59356.0),
    "D": (906.0, 2178.0, 12898.0, 16601.0, 40674.0),
    "E": (907.0, 2179.0, 27890.0, 52496.0, 59356.0),
}

MEAN_MESH_STIFFNESS = 1.477e6 * _LIN_STIFF  # N/m
CONTACT_RATIO = 1.56
STIFFNESS_RATIO = 1.5  # double / single contact stiffness of the preset mesh wave
BASE_RADIUS = 0.047  # m (base diameter 94 mm)
BACKLASH = 0.1e-3  # m
TEETH = 25

NAMES = tuple(f"ozguven1991-{k}" for k in TABLE2)


def ozguven1991(name: str) -> GearSystem:
    """System ``name`` ("A".."E", or "ozguven1991-A".."-E") of the paper, in SI units."""
    key = name.removeprefix("ozguven1991-").upper()
    if key not in TABLE2:
        raise ValidationError("preset", name, f"unknown preset; known: {', '.join(NAMES)}")
    kb, kt1, kt2, cb = TABLE2[key]
    torque = 954.8 * _TORQUE
    mesh = MeshTable.rectangular(MEAN_MESH_STIFFNESS, CONTACT_RATIO, STIFFNESS_RATIO, torque / BASE_RADIUS)
    return GearSystem(
        inertia_drive=0.051 * _INERTIA,
        inertia_pinion=0.0102 * _INERTIA,
        inertia_gear=0.0102 * _INERTIA,
        inertia_load=0.0102 * _INERTIA,
        mass_pinion=5.36e-3 * _MASS,
        mass_gear=5.36e-3 * _MASS,
        base_radius_pinion=BASE_RADIUS,
        base_radius_gear=BASE_RADIUS,
        teeth_pinion=TEETH,
        teeth_gear=TEETH,
        shaft_stiffness_pinion=kt1 * _ROT_STIFF,
        shaft_stiffness_gear=kt2 * _ROT_STIFF,
        bearing_stiffness_pinion=kb * _LIN_STIFF,
        bearing_stiffness_gear=kb * _LIN_STIFF,
        bearing_damping_pinion=cb * _LIN_DAMP,
        bearing_damping_gear=cb * _LIN_DAMP,
        drive_torque=torque,
        load_torque=torque,
        mesh=mesh,
        backlash=BACKLASH,
        mesh_damping_ratio=0.10,
        shaft_damping_ratio=0.005,
        name=f"ozguven1991-{key}",
    )


def preset(name: str) -> GearSystem:
    """Any preset by its full name (``"ozguven1991-C"``)."""
    if name.startswith("ozguven1991"):
        return ozguven1991(name)
    raise ValidationError("preset", name, f"unknown preset; known: {', '.join(NAMES)}")
