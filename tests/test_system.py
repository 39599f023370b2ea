"""GearSystem and MeshTable: construction, validation, variations and file round trips.

Expected values come from the documented formulas (MODEL.md sections 3, 6, 8) and from
the unit definitions (1 lbf = 4.4482216152605 N, 1 in = 0.0254 m), not from the package.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dytem_fast.errors import ValidationError
from dytem_fast.mesh.table import MeshTable
from dytem_fast.system import OVERRIDES, GearSystem

LBF, INCH = 4.4482216152605, 0.0254


# ====================================================================== GearSystem
def test_preset_values_in_si(presets):
    # MODEL.md section 8, SI column, to the 6 digits printed there
    a, c, d, e = presets["A"], presets["C"], presets["D"], presets["E"]
    assert a.inertia_pinion == pytest.approx(1.15245e-3, rel=1e-5)
    assert a.inertia_drive == pytest.approx(5.76223e-3, rel=1e-5)
    assert a.mass_pinion == pytest.approx(0.938680, rel=1e-5)
    assert a.drive_torque == pytest.approx(107.878, rel=1e-5)
    assert a.mesh.mean_stiffness == pytest.approx(2.58662e8, rel=1e-5)
    assert a.bearing_stiffness_pinion == pytest.approx(3.50254e12, rel=1e-5)
    assert c.bearing_stiffness_gear == pytest.approx(2.58662e9, rel=1e-5)
    assert d.bearing_stiffness_pinion == pytest.approx(2.58662e8, rel=1e-5)
    assert a.shaft_stiffness_pinion == pytest.approx(1920.74, rel=1e-5)
    assert a.shaft_stiffness_gear == pytest.approx(3389.54, rel=1e-5)
    assert presets["B"].shaft_stiffness_pinion == pytest.approx(192074.0, rel=1e-5)
    assert c.bearing_damping_pinion == pytest.approx(8756.34, rel=1e-5)
    assert e.bearing_damping_gear == pytest.approx(87563.4, rel=1e-5)
    assert a.backlash == pytest.approx(1e-4)
    # geometry-based mesh: the Table 1 pair with tip rounding, contact ratio 1.56 (paper)
    assert a.mesh.contact_ratio == pytest.approx(1.56, abs=0.005)
    assert a.mesh.source == "geometry"
    assert presets["A"].replace(mesh=MeshTable.rectangular(
        2.58662e8, 1.56, 1.5, a.static_load)).mesh.contact_ratio == pytest.approx(1.56)
    # derived: W0 = TD/R1, m_e = I1 I2 / (I1 R2^2 + I2 R1^2) (eq. 16), TL balances TD
    assert a.static_load == pytest.approx(107.878 / 0.047, rel=1e-5)
    i = a.inertia_pinion
    assert a.mesh_mass == pytest.approx(i * i / (2 * i * 0.047 ** 2), rel=1e-12)
    assert a.load_torque_value * a.base_radius_pinion == pytest.approx(
        a.drive_torque * a.base_radius_gear, rel=1e-12)
    assert a.mesh.static_load == pytest.approx(a.static_load, rel=1e-12)


def test_shaft_damping_from_ratio(presets):
    # MODEL.md section 4: ct1 = 2 zt sqrt(kt1 ID I1 / (ID + I1)); given values override
    s = presets["A"]
    ie1 = s.inertia_drive * s.inertia_pinion / (s.inertia_drive + s.inertia_pinion)
    ie2 = s.inertia_load * s.inertia_gear / (s.inertia_load + s.inertia_gear)
    ct1, ct2 = s.shaft_damping_values
    assert ct1 == pytest.approx(2 * 0.005 * math.sqrt(s.shaft_stiffness_pinion * ie1), rel=1e-12)
    assert ct2 == pytest.approx(2 * 0.005 * math.sqrt(s.shaft_stiffness_gear * ie2), rel=1e-12)
    s2 = s.replace(shaft_damping_pinion=1.5)
    assert s2.shaft_damping_values == (1.5, pytest.approx(ct2))
    s3 = s.replace(shaft_damping_ratio=0.2)
    assert s3.shaft_damping_values[0] == pytest.approx(40 * ct1, rel=1e-12)


@pytest.mark.parametrize("key,text,si", [
    ("shaft_stiffness_pinion", "1.7e4 lbf*in/rad", 1.7e4 * LBF * INCH),
    ("shaft_stiffness", "3.0e4 lbf*in/rad", 3.0e4 * LBF * INCH),
    ("bearing_stiffness_gear", "1.477e7 lbf/in", 1.477e7 * LBF / INCH),
    ("bearing_damping", "50 lbf*s/in", 50 * LBF / INCH),
    ("inertia_pinion", "0.0102 lbf*in*s**2", 0.0102 * LBF * INCH),
    ("mass_gear", "5.36e-3 lbf*s**2/in", 5.36e-3 * LBF / INCH),
    ("backlash", "0.1 mm", 1e-4),
    ("base_radius_pinion", "47 mm", 0.047),
    ("mesh_damping_ratio", "0.05", 0.05),
])
def test_replace_with_unit_strings(presets, key, text, si):
    s = presets["C"]
    s2 = s.replace(**{key: text})
    for field in OVERRIDES[key][1]:
        assert getattr(s2, field) == pytest.approx(si, rel=1e-12), field
    assert isinstance(getattr(s2, OVERRIDES[key][1][0]), float)


def test_aliases_set_both_fields(presets):
    s = presets["C"]
    s2 = s.replace(bearing_stiffness=1e9)
    assert s2.bearing_stiffness_pinion == s2.bearing_stiffness_gear == 1e9
    s3 = s.replace(bearing_damping="1 N*s/mm")
    assert s3.bearing_damping_pinion == s3.bearing_damping_gear == pytest.approx(1000.0)
    s4 = s.replace(shaft_stiffness=5e3)
    assert s4.shaft_stiffness_pinion == s4.shaft_stiffness_gear == 5e3
    # the original is untouched (frozen)
    assert s.bearing_stiffness_pinion == pytest.approx(2.58662e9, rel=1e-5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.backlash = 0.0


def test_mesh_stiffness_override_rescales_table(presets):
    s = presets["C"]
    s2 = s.replace(mesh_stiffness=3e8)
    assert s2.mesh.mean_stiffness == pytest.approx(3e8, rel=1e-12)
    assert s2.mesh.static_load == pytest.approx(s.static_load, rel=1e-12)
    # perfect involute: x_s = W0 / k_m stays exact after rescaling
    assert np.allclose(s2.mesh.static_te, s.static_load / s2.mesh.mesh_stiffness, rtol=1e-12)
    # the stiffness ratio of the wave is kept
    k = s2.mesh.mesh_stiffness
    assert k.max() / k.min() == pytest.approx(
        s.mesh.mesh_stiffness.max() / s.mesh.mesh_stiffness.min(), rel=1e-12)


def test_drive_torque_rebuilds_mesh_at_new_load(presets):
    s = presets["C"].replace(load_torque=presets["C"].drive_torque)  # TL given explicitly
    s2 = s.replace(drive_torque=2 * s.drive_torque)
    w0 = 2 * s.drive_torque / s.base_radius_pinion
    assert s2.static_load == pytest.approx(w0, rel=1e-12)
    assert s2.mesh.static_load == pytest.approx(w0, rel=1e-12)
    assert np.allclose(s2.mesh.static_te, w0 / s2.mesh.mesh_stiffness, rtol=1e-12)
    assert np.array_equal(s2.mesh.mesh_stiffness, s.mesh.mesh_stiffness)
    # the load torque follows, keeping TD R2 = TL R1
    assert s2.load_torque_value * s2.base_radius_pinion == pytest.approx(
        s2.drive_torque * s2.base_radius_gear, rel=1e-12)
    # in lbf*in too
    s3 = s.replace(drive_torque="500 lbf*in")
    assert s3.mesh.static_load == pytest.approx(500 * LBF * INCH / s.base_radius_pinion, rel=1e-12)


def test_drive_torque_with_bare_array_table_refused(presets):
    s = presets["C"]
    m = s.mesh
    bare = MeshTable.from_arrays(m.position, m.mesh_stiffness, m.static_te, static_load=m.static_load,
                                 contact_ratio=m.contact_ratio, interpolation="previous")
    s2 = s.with_mesh(bare)
    with pytest.raises(ValidationError) as exc:
        s2.replace(drive_torque=2 * s.drive_torque)
    assert exc.value.key == "static_load"


def test_with_mesh(presets):
    s = presets["C"]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    m = MeshTable.sinusoid(k, w0, te_amplitude=1e-6)
    s2 = s.with_mesh(m)
    assert s2.mesh is m and s2.backlash == s.backlash and s2.name == s.name
    with pytest.raises(ValidationError) as exc:  # the STE must hold at W0 = TD/R1
        s.with_mesh(MeshTable.sinusoid(k, 2 * w0))
    assert exc.value.key == "mesh"
    with pytest.raises(ValidationError) as exc:
        s.with_mesh("not a table")
    assert exc.value.key == "mesh"


def test_replace_with_non_table_mesh_is_a_validation_error(presets):
    # replace() reads mesh.static_load before GearSystem validates the mesh
    with pytest.raises(ValidationError) as exc:
        presets["C"].replace(mesh="not a table")
    assert exc.value.key == "mesh"


def test_direct_construction_validates(presets):
    s = presets["C"]
    fields = {f.name: getattr(s, f.name) for f in dataclasses.fields(s)}
    GearSystem(**fields)  # the preset's own fields are valid
    for key, bad in (("inertia_pinion", -1.0), ("bearing_stiffness_gear", math.nan),
                     ("mass_gear", "heavy"), ("teeth_gear", 0), ("backlash", -1.0)):
        with pytest.raises(ValidationError) as exc:
            GearSystem(**{**fields, key: bad})
        assert exc.value.key == key and key in str(exc.value)
    # integers are accepted and stored as floats; whole floats as tooth counts
    g = GearSystem(**{**fields, "backlash": 0, "teeth_gear": 25.0})
    assert isinstance(g.backlash, float) and g.teeth_gear == 25 and isinstance(g.teeth_gear, int)


def test_describe_has_units(presets):
    d = presets["A"].describe()
    assert d["static_load"][1] == "N" and d["mesh_mass"][1] == "kg"
    assert d["shaft_stiffness_pinion"][1] == "N*m/rad"
    assert all(isinstance(u, str) and u for _, u in d.values())


# ======================================================================= MeshTable
@pytest.mark.parametrize("eps,ratio", [(1.56, 2.0), (1.56, 1.5), (1.25, 3.0), (1.0, 2.0), (2.0, 1.7)])
def test_rectangular(eps, ratio):
    mean, w0 = 2.5e8, 2000.0
    t = MeshTable.rectangular(mean, eps, ratio, w0)
    assert t.interpolation == "previous" and t.period == 1.0
    assert t.mean_stiffness == pytest.approx(mean, rel=1e-12)
    # zones: double contact on [0, eps-1), single on [eps-1, 1); ks from the mean
    ks = mean / ((eps - 1) * (ratio - 1) + 1)
    phi = np.linspace(0, 3, 3001, endpoint=False) + 1e-7
    k, x = t.evaluate(phi)
    frac = np.mod(phi, 1.0)
    double = frac < eps - 1 - 1e-6
    single = frac >= eps - 1 + 1e-6
    assert np.allclose(k[double], ratio * ks, rtol=1e-12)
    assert np.allclose(k[single], ks, rtol=1e-12)
    assert np.allclose(x, w0 / k, rtol=1e-12)  # perfect involute STE (eq. 12, e_i = 0)
    # time mean of the piecewise constant wave, integrated independently
    assert ((eps - 1) * ratio * ks + (2 - eps) * ks) == pytest.approx(mean, rel=1e-12)
    # 1/mean(1/k) for the approximate method (eq. 22)
    assert t.mean_compliance_stiffness == pytest.approx(
        1 / ((eps - 1) / (ratio * ks) + (2 - eps) / ks), rel=1e-12)
    # breakpoints: the jumps at 0 and eps-1 (none for eps = 1 or 2: constant stiffness)
    if 1 < eps < 2:
        assert np.allclose(t.breakpoints, [0.0, eps - 1], atol=1e-12)
    else:
        assert t.breakpoints.size == 0
        assert np.ptp(t.mesh_stiffness) == 0
    # one pair's load share: 1/2 in double contact, 1 in single, 0 outside engagement
    xi = np.array([0.01, eps - 1 - 0.01, eps - 1 + 0.01, 0.99, 1.01, eps - 0.01, eps + 0.01, -0.01])
    share, s1, s2 = t.engagement(xi)
    if 1 < eps < 2:
        assert np.allclose(share, [0.5, 0.5, 1, 1, 0.5, 0.5, 0, 0])
    assert np.all(share[-2:] == 0) and np.all(s1[-2:] == 0)
    # shares of the pairs in contact add up to 1 at any position (static equilibrium)
    pos = np.linspace(0, 1, 997, endpoint=False)
    total = sum(t.engagement(pos + q)[0] for q in range(3))
    # except within one engagement sample (eps/200) of a zone edge, where the share is
    # linearly interpolated between 1/2 and 1
    edges = np.array([0.0, eps - 1, 1.0])
    bad = np.min(np.abs(pos[:, None] - edges[None, :]), axis=1) < 0.01
    assert np.allclose(total[~bad], 1.0)


def test_rectangular_validation():
    for kw, key in ((dict(mean_stiffness=-1.0, contact_ratio=1.5), "mean_stiffness"),
                    (dict(mean_stiffness=1e8, contact_ratio=2.5), "contact_ratio"),
                    (dict(mean_stiffness=1e8, contact_ratio=0.9), "contact_ratio"),
                    (dict(mean_stiffness=1e8, contact_ratio=1.5, stiffness_ratio=0.0), "stiffness_ratio"),
                    (dict(mean_stiffness=math.nan, contact_ratio=1.5), "mean_stiffness")):
        with pytest.raises(ValidationError) as exc:
            MeshTable.rectangular(**kw)
        assert exc.value.key == key


def test_sinusoid():
    mean, w0, a, te, ph = 3e8, 1500.0, 0.2, 2e-6, 0.7
    t = MeshTable.sinusoid(mean, w0, stiffness_amplitude=a, te_amplitude=te, te_phase=ph,
                           samples=256)
    assert t.interpolation == "linear" and t.samples == 256 and t.breakpoints.size == 0
    pos = t.position
    assert np.allclose(t.mesh_stiffness, mean * (1 + a * np.cos(2 * np.pi * pos)), rtol=1e-14)
    assert np.allclose(t.static_te, w0 / mean + te * np.cos(2 * np.pi * pos + ph), rtol=1e-14)
    assert t.mean_stiffness == pytest.approx(mean, rel=1e-12)
    # between samples: linear interpolation, within the sampling error of a cosine
    phi = np.linspace(-2, 2, 1001)
    k, x = t.evaluate(phi)
    assert np.allclose(k, mean * (1 + a * np.cos(2 * np.pi * phi)), rtol=a * (2 * np.pi / 256) ** 2)
    # 1/mean(1/k) of 1 + a cos: mean * sqrt(1 - a^2) (exact integral)
    assert t.mean_compliance_stiffness == pytest.approx(mean * math.sqrt(1 - a * a), rel=1e-4)
    with pytest.raises(ValidationError) as exc:
        MeshTable.sinusoid(mean, w0, stiffness_amplitude=1.0)
    assert exc.value.key == "stiffness_amplitude"
    with pytest.raises(ValidationError) as exc:
        MeshTable.sinusoid(mean, w0, samples=4)
    assert exc.value.key == "samples"


def test_previous_interpolation_is_right_continuous():
    k = np.array([1.0, 2.0, 3.0, 4.0]) * 1e8
    t = MeshTable.from_arrays(np.arange(4) / 4, k, 1.0 / k, static_load=1.0, contact_ratio=1.5,
                              interpolation="previous")
    assert np.allclose(t.breakpoints, [0, 0.25, 0.5, 0.75])
    got = t.evaluate([0.0, 0.2499, 0.25, 0.5, 0.9999, 1.0, -0.01])[0]
    assert np.allclose(got, [1e8, 1e8, 2e8, 3e8, 4e8, 1e8, 4e8])


@pytest.mark.parametrize("kw,key", [
    (dict(position=[0, 0.3, 0.5, 0.75]), "position"),  # non-uniform
    (dict(position=[0.1, 0.35, 0.6, 0.85]), "position"),  # not starting at 0
    (dict(position=[0, 0.25, 0.5, 0.75, 1.0],), "static_te"),  # length mismatch
    (dict(mesh_stiffness=[1e8, -1e8, 1e8, 1e8]), "mesh_stiffness"),
    (dict(mesh_stiffness=[1e8, 0.0, 1e8, 1e8]), "mesh_stiffness"),
    (dict(static_te=[0, math.nan, 0, 0]), "static_te"),
    (dict(mesh_stiffness=[1e8, math.inf, 1e8, 1e8]), "mesh_stiffness"),
    (dict(period=0.0), "period"),
    (dict(static_load=-1.0), "static_load"),
    (dict(contact_ratio=0.5), "contact_ratio"),
    (dict(interpolation="cubic"), "interpolation"),
    (dict(load_share=[0.5, 1.5, 0.5]), "load_share"),
    (dict(load_share=[0.5, -0.1, 0.5]), "load_share"),
    (dict(load_share=[0.5, 1, 0.5], stress_pinion=[1.0, 1.0]), "stress_pinion"),
    (dict(breakpoints=[0.0, 1.0]), "breakpoints"),
])
def test_from_arrays_validation(kw, key):
    base = dict(position=np.arange(4) / 4, mesh_stiffness=np.full(4, 1e8),
                static_te=np.zeros(4), static_load=1.0, contact_ratio=1.5)
    base.update(kw)
    if "period" in kw:
        base["position"] = np.arange(4) / 4
    with pytest.raises(ValidationError) as exc:
        MeshTable.from_arrays(**base)
    assert exc.value.key == key, str(exc.value)
    assert key in str(exc.value)


def test_from_arrays_period_and_hunting():
    # a hunting-period table over 3 mesh cycles: positions i * 3 / n
    n = 30
    pos = np.arange(n) * 3.0 / n
    k = 1e8 * (1 + 0.1 * np.cos(2 * np.pi * pos / 3))
    t = MeshTable.from_arrays(pos, k, 1.0 / k, 3.0, static_load=1.0, contact_ratio=1.5)
    assert t.period == 3.0
    assert np.allclose(t.evaluate(pos + 3.0)[0], k)  # periodic over 3 cycles
    assert np.allclose(t.position, pos)
    arrays_are_readonly = not t.mesh_stiffness.flags.writeable
    assert arrays_are_readonly


def test_scaled_and_at_load():
    t = MeshTable.rectangular(2e8, 1.6, 2.0, 1000.0)
    t2 = t.scaled(4e8)
    assert t2.mean_stiffness == pytest.approx(4e8, rel=1e-12)
    assert np.allclose(t2.static_te, 1000.0 / t2.mesh_stiffness, rtol=1e-12)
    t3 = t.at_load(3000.0)
    assert t3.static_load == 3000.0
    assert np.allclose(t3.static_te, 3000.0 / t3.mesh_stiffness, rtol=1e-12)
    assert t.at_load(1000.0) is t
    # a bare-array table keeps its separations when rescaled: x_s - W0/k is unchanged
    pos = np.arange(8) / 8
    k = np.full(8, 2e8)
    e = 1e-6 * np.sin(2 * np.pi * pos)
    bare = MeshTable.from_arrays(pos, k, 1000.0 / k + e, static_load=1000.0, contact_ratio=1.5)
    b2 = bare.scaled(1e8)
    assert np.allclose(b2.static_te - 1000.0 / b2.mesh_stiffness, e, rtol=0, atol=1e-18)
    with pytest.raises(ValidationError):
        bare.at_load(2000.0)


@pytest.mark.parametrize("suffix", [".csv", ".parquet"])
@pytest.mark.parametrize("kind", ["rectangular", "sinusoid", "arrays"])
def test_file_round_trip(tmp_path, suffix, kind):
    if kind == "rectangular":
        t = MeshTable.rectangular(2.58662e8, 1.56, 1.5, 2295.3, stress_pinion=2e5, stress_gear=3e5)
    elif kind == "sinusoid":
        t = MeshTable.sinusoid(2e8, 1000.0, stiffness_amplitude=0.1, te_amplitude=1e-6, samples=64)
    else:
        pos = np.arange(12) * 2.0 / 12
        rng = np.random.default_rng(0)
        k = 1e8 * rng.uniform(1, 2, 12)
        share = np.linspace(0.2, 0.8, 7)
        t = MeshTable.from_arrays(pos, k, 1e-6 * rng.uniform(size=12), 2.0, static_load=500.0,
                                  contact_ratio=1.7, load_share=share,
                                  stress_pinion=share * 2, stress_gear=share * 3,
                                  interpolation="previous", breakpoints=[0.5, 1.5])
    path = tmp_path / f"table{suffix}"
    t.write(path)
    u = MeshTable.read(path)
    for name in ("mesh_stiffness", "static_te", "load_share", "stress_pinion", "stress_gear",
                 "breakpoints", "position"):
        # CSV goes through decimal text: pandas writes repr-exact floats (rel 1e-15 slack)
        assert np.allclose(getattr(u, name), getattr(t, name), rtol=1e-15, atol=0), name
    for name in ("period", "static_load", "contact_ratio", "interpolation", "samples"):
        assert getattr(u, name) == getattr(t, name), name
    phi = np.linspace(-1, 3, 401)
    assert np.allclose(u.evaluate(phi)[0], t.evaluate(phi)[0], rtol=1e-15)


def test_read_user_file(tmp_path):
    # a user's CSV: only the three columns; load and contact ratio given as arguments
    pos = np.arange(10) / 10
    k = 1e8 * (1 + 0.2 * (pos < 0.5))
    (tmp_path / "user.csv").write_text(
        "position,mesh_stiffness,static_te\n"
        + "".join(f"{float(p)!r},{float(kk)!r},{float(1000.0 / kk)!r}\n" for p, kk in zip(pos, k)))
    with pytest.raises(ValidationError) as exc:
        MeshTable.read(tmp_path / "user.csv")
    assert exc.value.key == "static_load"
    t = MeshTable.read(tmp_path / "user.csv", static_load=1000.0, contact_ratio=1.4,
                       interpolation="previous")
    assert t.period == pytest.approx(1.0) and t.samples == 10
    assert np.allclose(t.breakpoints, [0.0, 0.5])
    with pytest.raises(ValidationError) as exc:
        MeshTable.read(tmp_path / "missing.csv")
    assert exc.value.key == "mesh_file"
    (tmp_path / "bad.csv").write_text("position,stiffness\n0,1\n")
    with pytest.raises(ValidationError) as exc:
        MeshTable.read(tmp_path / "bad.csv", static_load=1.0, contact_ratio=1.5)
    assert exc.value.key == "mesh_file" and "static_te" in str(exc.value)
