"""The paper's example systems A-E (Ozguven 1991, Tables 1 and 2; MODEL.md section 8).

Kubo's test rig: a 25/25 tooth pair, module 4 mm, base diameter 94 mm, on torsionally
compliant shafts between a drive inertia and a load inertia, with bearings of the
stiffness and damping of Table 2. Values are the paper's (lb, in, s) converted with
1 lbf = 4.4482216152605 N and 1 in = 0.0254 m.

The mesh (``mesh="geometry"``, the default) is computed from the gear pair of Table 1
(``dytem_fast.mesh.geometry.kubo1991()``: 25/25 teeth, module 4 mm, tip rounding that
gives the paper's contact ratio 1.56) by ``MeshTable.from_geometry``: tooth-pair
stiffness by the potential-energy method, loaded STE and load sharing at the nominal
load, ISO 6336-3 root stress per unit load, which makes the pinion's and the gear's
stress-based dynamic factors differ as in the paper's figures. The paper took its STE
from the program STEP, whose mean mesh stiffness, 1.477e6 lb/in (2.58662e8 N/m), is 16 %
below our model's for steel (3.093e8 N/m); the preset matches the paper's value by using
the effective Young's modulus :data:`EFFECTIVE_MODULUS` (all the model's compliances are
proportional to 1/E), so the natural frequencies are the paper's Table 2.

``mesh="rectangular"`` gives instead an ideal rectangular stiffness wave of contact ratio
1.56 and the same time mean, double/single stiffness ratio :data:`STIFFNESS_RATIO`, with
the STE of a perfect involute (constant stress per unit load): a simpler excitation whose
amplitude is set by that ratio (STE peak-to-peak W0 (1/k_s - 1/k_d): 3.8 um for 1.5,
6.9 um for 2; the geometry-based table has 3.9 um at the paper's mean stiffness).

>>> from dytem_fast.presets import ozguven1991
>>> sys_a = ozguven1991("A")
>>> round(sys_a.static_load, 1)   # W0 = TD / R1 (N)
2295.3
"""

from __future__ import annotations

import functools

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
STIFFNESS_RATIO = 1.5  # double / single contact stiffness of the rectangular wave
STEEL_MODULUS = 206e9  # Pa
#: Young's modulus that gives the Table 1 pair the paper's mean mesh stiffness (Pa).
EFFECTIVE_MODULUS = STEEL_MODULUS * MEAN_MESH_STIFFNESS / 3.09301465617e8
BASE_RADIUS = 0.047  # m (base diameter 94 mm)
BACKLASH = 0.1e-3  # m
TEETH = 25

NAMES = tuple(f"ozguven1991-{k}" for k in TABLE2)
#: The same systems with the rectangular stiffness wave (``mesh="rectangular"``).
RECTANGULAR_NAMES = tuple(f"{n}-rectangular" for n in NAMES)


def kubo_gears():
    """The Table 1 pair with :data:`EFFECTIVE_MODULUS` (see the module docstring)."""
    import dataclasses

    from .mesh.geometry import kubo1991

    return dataclasses.replace(kubo1991(), youngs_modulus1=EFFECTIVE_MODULUS,
                               youngs_modulus2=EFFECTIVE_MODULUS)


@functools.lru_cache(maxsize=None)
def _mesh_table(mesh: str, w0: float) -> MeshTable:
    """The presets' mesh table (the same for A-E): built once and shared (tables are
    immutable), so a sweep over the presets packs, caches and hashes it once."""
    if mesh == "geometry":
        return MeshTable.from_geometry(kubo_gears(), w0)
    if mesh == "rectangular":
        return MeshTable.rectangular(MEAN_MESH_STIFFNESS, CONTACT_RATIO, STIFFNESS_RATIO, w0)
    raise ValidationError("mesh", mesh, "must be 'geometry' or 'rectangular'")


def ozguven1991(name: str, mesh: str = "geometry") -> GearSystem:
    """System ``name`` ("A".."E", or "ozguven1991-A".."-E") of the paper, in SI units,
    with the mesh ``"geometry"`` (default) or ``"rectangular"`` (module docstring)."""
    key = name.removeprefix("ozguven1991-").upper()
    if key.endswith("-RECTANGULAR"):
        key, mesh = key.removesuffix("-RECTANGULAR"), "rectangular"
    if key not in TABLE2:
        raise ValidationError("preset", name, f"unknown preset; known: {', '.join(NAMES + RECTANGULAR_NAMES)}")
    kb, kt1, kt2, cb = TABLE2[key]
    torque = 954.8 * _TORQUE
    w0 = torque / BASE_RADIUS
    table = _mesh_table(mesh, w0)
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
        drive_torque=torque,  # TL = TD R2/R1 = TD (R1 = R2), derived
        mesh=table,
        backlash=BACKLASH,
        mesh_damping_ratio=0.10,
        shaft_damping_ratio=0.005,
        name=f"ozguven1991-{key}" + ("" if mesh == "geometry" else "-rectangular"),
    )


def preset(name: str) -> GearSystem:
    """Any preset by its full name (``"ozguven1991-C"``, ``"ozguven1991-C-rectangular"``)."""
    if name.startswith("ozguven1991"):
        return ozguven1991(name)
    raise ValidationError("preset", name, f"unknown preset; known: {', '.join(NAMES + RECTANGULAR_NAMES)}")
