"""Defaults and value lists that the presets and sweep files happen to hide (issue 16):
the GearSystem defaults a preset always sets, and the ``{start, stop, ...}`` forms of a
sweep file's value lists on ranges that do not start at 0."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast.config import load_sweep
from dytem_fast.errors import ValidationError
from dytem_fast.system import GearSystem

SWEEP = """output = "{out}"
rpm = {rpm}

[[case]]
system = "ozguven1991-C"

[vary]
bearing_stiffness = {vary}
"""


def _sweep(tmp_path, rpm, vary="[1e9]"):
    path = tmp_path / "s.toml"
    path.write_text(SWEEP.format(out=(tmp_path / "o.parquet").as_posix(), rpm=rpm, vary=vary))
    return load_sweep(path)


def test_defaults_of_the_model(asymmetric):
    """MODEL.md section 8: mesh damping ratio 0.10, shaft damping ratio 0.005; no
    backlash unless given; TL from the torque balance; shaft and mesh dampings from
    the ratios (eq. 15, 17-20)."""
    fields = {f: getattr(asymmetric, f) for f in (
        "inertia_drive", "inertia_pinion", "inertia_gear", "inertia_load", "mass_pinion",
        "mass_gear", "base_radius_pinion", "base_radius_gear", "teeth_pinion", "teeth_gear",
        "shaft_stiffness_pinion", "shaft_stiffness_gear", "bearing_stiffness_pinion",
        "bearing_stiffness_gear", "bearing_damping_pinion", "bearing_damping_gear",
        "drive_torque", "mesh")}
    s = GearSystem(**fields)
    assert s.mesh_damping_ratio == 0.1
    assert s.shaft_damping_ratio == 0.005
    assert s.backlash == 0.0
    assert s.mesh_damping is None and s.load_torque is None
    assert s.shaft_damping_pinion is None and s.shaft_damping_gear is None
    ie1 = s.inertia_drive * s.inertia_pinion / (s.inertia_drive + s.inertia_pinion)
    assert s.shaft_damping_values[0] == pytest.approx(
        2 * 0.005 * math.sqrt(s.shaft_stiffness_pinion * ie1), rel=1e-15)


@pytest.mark.parametrize("rpm, want", [
    ("{ start = 4000, stop = 6000, num = 5 }", [4000, 4500, 5000, 5500, 6000]),
    ("{ start = 4000, stop = 6000, num = 5, spacing = \"linear\" }", [4000, 4500, 5000, 5500, 6000]),
    ("{ start = 4000, stop = 4300, step = 100 }", [4000, 4100, 4200, 4300]),
    ("{ start = 4000, stop = 4350, step = 100 }", [4000, 4100, 4200, 4300]),
    ("{ start = 1000, stop = 100000, num = 3, spacing = \"log\" }", [1000, 10000, 100000]),
    ("{ start = 7000, stop = 7000, num = 1 }", [7000]),
    ("[9000, 4000]", [9000, 4000]),
])
def test_speed_lists(tmp_path, rpm, want):
    spec = _sweep(tmp_path, rpm)
    np.testing.assert_allclose(spec.rpm, want, rtol=1e-12)


def test_varied_value_ranges(tmp_path):
    spec = _sweep(tmp_path, "[9000]", vary='{ start = "1e6 lbf/in", stop = "3e6 lbf/in", num = 3 }')
    lbf_in = 4.4482216152605 / 0.0254
    np.testing.assert_allclose(spec.vary["bearing_stiffness"], np.array([1e6, 2e6, 3e6]) * lbf_in,
                               rtol=1e-12)
    spec = _sweep(tmp_path, "[9000]", vary='{ start = 2e8, stop = 2e10, num = 3, spacing = "log" }')
    np.testing.assert_allclose(spec.vary["bearing_stiffness"], [2e8, 2e9, 2e10], rtol=1e-12)


@pytest.mark.parametrize("rpm, key", [
    ("{ start = 6000, stop = 4000, step = 100 }", "rpm.stop"),
    ("{ start = 4000, stop = 6000, step = 0 }", "rpm.step"),
    ("{ start = 4000, stop = 6000, num = 0 }", "rpm.num"),
    ("{ start = 0, stop = 6000, num = 3, spacing = \"log\" }", "rpm.start"),
    ("{ start = 4000, stop = 6000, num = 3, spacing = \"cubic\" }", "rpm.spacing"),
])
def test_bad_ranges_name_their_key(tmp_path, rpm, key):
    with pytest.raises(ValidationError) as exc:
        _sweep(tmp_path, rpm)
    assert exc.value.key == key
