"""The kernel reads mesh tables exactly as MeshTable.evaluate documents, including at the
wrap-around and on sample boundaries, and sweeps over gear-geometry parameters work."""

import numpy as np
import pytest
from typer.testing import CliRunner

from dytem_fast import MeshTable, simulate, sweep
from dytem_fast.cli import app
from dytem_fast.config import load_mesh, load_system
from dytem_fast.kernel import events as KE, layout as L, rhs as KR, step as KS
from dytem_fast.kernel.pack import table_arrays
from dytem_fast.mesh.geometry import kubo1991


def kernel_eval(mesh, phi):
    km, xs, period, interp, *_ = table_arrays(mesh)
    out = np.array([KR.lookup(p, (km, xs, period, interp, -np.inf, np.inf)) for p in phi])
    return out[:, 0], out[:, 1]


@pytest.mark.parametrize("mesh", [
    MeshTable.sinusoid(2e8, 1000.0, stiffness_amplitude=0.3, te_amplitude=1e-6, samples=16),
    MeshTable.rectangular(2e8, 1.56, 1.5, 1000.0),
    MeshTable.from_arrays(np.arange(6) * 3 / 6, [1, 2, 3, 4, 5, 9.0], np.zeros(6), 3.0,
                          static_load=1.0, contact_ratio=1.4),
])
def test_kernel_lookup_matches_table(mesh):
    rng = np.random.default_rng(1)
    period = mesh.period
    spacing = period / mesh.samples
    phi = np.concatenate([
        rng.uniform(-3 * period, 40 * period, 500),
        # just below and at sample boundaries and period ends, far out in time
        (np.arange(0, 7) + 1000) * period - 1e-7 * spacing,
        (np.arange(0, 7) + 10) * period - 3e-10 * spacing,  # inside the right-continuity band
        (np.arange(0, 7) + 1000) * period,
        np.arange(mesh.samples) * spacing + 0.5 * spacing,
    ])
    k_ref, x_ref = mesh.evaluate(phi)
    k, x = kernel_eval(mesh, phi)
    scale_k = np.ptp(mesh.mesh_stiffness) + 1e-300
    # the kernel treats phi within 1e-9 sample of a boundary as the boundary (right
    # continuity): a linear table may then differ by 1e-9 of one sample's change
    assert np.max(np.abs(k - k_ref)) <= 1e-7 * scale_k + 1e-12 * np.max(k_ref) or \
        mesh.interpolation == "previous" and np.mean(k == k_ref) > 0.98
    assert np.all(np.abs(k - k_ref) <= scale_k)  # never outside the table's range
    assert np.all((k >= mesh.mesh_stiffness.min() * (1 - 1e-12)) & (k <= mesh.mesh_stiffness.max() * (1 + 1e-12)))


def test_breakpoints_do_not_change_the_answer():
    """Ending steps at the table's steep ramps is a numerical choice: the response must be
    the same with and without it (at tight tolerance), only cheaper with it."""
    sys_ = load_system("sweeps/kubo_gears.toml")
    on = simulate(sys_, 6000, rtol=1e-9, history=False, settle_cycles=40, record_cycles=5).metrics
    off = simulate(sys_, 6000, rtol=1e-9, breakpoints=False, history=False, settle_cycles=40,
                   record_cycles=5).metrics
    assert sys_.mesh.breakpoints.size >= 2
    for key in ("df_pinion", "df_gear", "max_mesh_force", "dte_pp"):
        assert on[key] == pytest.approx(off[key], rel=1e-6), key
    assert on["rejected_steps"] < off["rejected_steps"]


def test_geometry_mesh_gives_different_pinion_and_gear_factors():
    sys_ = load_system("sweeps/kubo_gears.toml")
    m = simulate(sys_, 9000, history=False, settle_cycles=40, record_cycles=5).metrics
    assert m["status"] == "ok"
    assert abs(m["df_pinion"] - m["df_gear"]) > 0.05


def test_tip_relief_sweep_and_its_effect():
    sys_ = load_system("sweeps/kubo_gears.toml")
    df = sweep(sys_, [5000.0], vary={"tip_relief": ["0 um", "10 um"]}, settle_cycles=30, record_cycles=5)
    assert df["tip_relief"].tolist() == pytest.approx([0.0, 1e-5], rel=1e-12)  # pint: um -> m
    # 10 um of short relief is near the optimum for this pair at its design load: the
    # STE peak-to-peak falls (see tests/test_mesh_ste.py) and so does the DTE.
    assert df["dte_pp"].iloc[1] < 0.5 * df["dte_pp"].iloc[0]
    with pytest.raises(Exception, match="tip_relief"):
        load_system("ozguven1991-C-rectangular").replace(tip_relief=1e-5)


def test_mesh_command(tmp_path):
    runner = CliRunner()
    gear_file = tmp_path / "g.toml"
    gear_file.write_text('static_load = "2295 N"\n[gears]\nz1 = 25\nz2 = 25\nmodule = "4 mm"\n'
                         'face_width = "15 mm"\n')
    res = runner.invoke(app, ["mesh", str(gear_file), "-o", str(tmp_path / "m.parquet"),
                              "--plot", str(tmp_path / "m.png")])
    assert res.exit_code == 0, res.output
    assert "contact_ratio" in res.output and "STE peak-to-peak" in res.output
    table = MeshTable.read(tmp_path / "m.parquet")
    assert table.contact_ratio == pytest.approx(kubo_like_ratio(), rel=1e-9)
    assert (tmp_path / "m.png").stat().st_size > 10_000
    res = runner.invoke(app, ["mesh", "ozguven1991-A"])
    assert res.exit_code == 0 and "geometry" in res.output
    res = runner.invoke(app, ["mesh", "ozguven1991-A-rectangular"])
    assert res.exit_code == 0 and "rectangular" in res.output
    gear_file.write_text('[gears]\nz1 = 25\nz2 = 25\nmodule = "4 mm"\nface_width = "15 mm"\n')
    res = runner.invoke(app, ["mesh", str(gear_file)])
    assert res.exit_code == 2 and "static_load" in res.output


def kubo_like_ratio():
    from dytem_fast.mesh.geometry import GearPair

    return GearPair(z1=25, z2=25, module=4e-3, face_width=15e-3).contact_ratio


def test_load_mesh_from_system_file_uses_geometry():
    mesh = load_mesh("sweeps/kubo_gears.toml")
    assert mesh.source == "geometry"
    assert mesh.contact_ratio == pytest.approx(kubo1991().contact_ratio)
    assert mesh.contact_ratio == pytest.approx(1.56, abs=0.005)


# ------------------------------------------- the free-flight enclosure that skips probes
def test_bernstein_range_encloses_the_dense_output():
    """_poly_range bounds the dense output of a linear functional over the whole step:
    checked against 401 evaluations of KS.dense on random stages (and it is tight at the
    step ends, which belong to the polynomial)."""
    rng = np.random.default_rng(7)
    th = np.linspace(0.0, 1.0, 401)
    out = np.empty(12)
    for _ in range(300):
        y = rng.normal(size=12)
        Ks = rng.normal(size=(7, 12)) * rng.uniform(0.1, 10.0)
        h = rng.uniform(1e-6, 1e-2)
        lo, hi = KE._poly_range(y[0], *Ks[:, 0], h)
        vals = []
        for t in th:
            KS.dense(t, h, y, Ks, out)
            vals.append(out[0])
        vals = np.array(vals)
        slack = 1e-13 * (abs(lo) + abs(hi))  # round-off: the kernel keeps a margin of 1e-9 W0
        assert lo - slack <= vals.min() and vals.max() <= hi + slack


def test_bernstein_coefficients_reproduce_the_dense_output():
    """The Bernstein form is the dense output itself (not only an enclosure of it):
    sum_j b_j C(4, j) theta^j (1 - theta)^(4 - j) equals KS.dense to round-off."""
    from math import comb

    rng = np.random.default_rng(11)
    out = np.empty(12)
    for _ in range(200):
        y = rng.normal(size=12)
        Ks = rng.normal(size=(7, 12))
        h = rng.uniform(1e-4, 1.0)
        bj = KE._bernstein(y[5], *Ks[:, 5], h)
        for th in rng.uniform(0.0, 1.0, 9):
            KS.dense(th, h, y, Ks, out)
            form = sum(bj[j] * comb(4, j) * th ** j * (1 - th) ** (4 - j) for j in range(5))
            assert abs(form - out[5]) <= 1e-13 * (1 + sum(abs(x) for x in bj))


@pytest.mark.parametrize("interp", ["linear", "previous"])
def test_table_range_covers_every_lookup(interp):
    """_table_range against lookup on a fine grid of each interval: random intervals of
    up to three periods (wrapping), ends on and just off sample boundaries, far out in
    time (1e7 cycles, where lookup's period reduction and a plain division round
    differently)."""
    rng = np.random.default_rng(5)
    n = 7
    km = rng.uniform(1.0, 9.0, n)
    xs = rng.normal(size=n)
    period = 1.3
    code = 0 if interp == "linear" else 1
    spacing = period / n
    for _ in range(400):
        base = rng.choice([0.0, 3.0, 1e7 * period])
        a = base + rng.integers(0, 3 * n) * spacing + rng.choice([0.0, 1e-10, -1e-10, 0.37]) * spacing
        b = a + rng.choice([0.0, rng.uniform(0, 0.5), rng.uniform(0, 3.0)]) * period
        k_lo, k_hi, x_lo, x_hi = KE._table_range(a, b, (km, xs, period, code, -np.inf, np.inf))
        for phi in np.linspace(a, b, 301):
            k, x = KR.lookup(phi, (km, xs, period, code, -np.inf, np.inf))
            assert k_lo <= k <= k_hi and x_lo <= x <= x_hi, (a, b, phi)


@pytest.mark.parametrize("name, method, backlash", [
    ("ozguven1991-A", "ste", None), ("ozguven1991-B", "ste", 1e-6),
    ("ozguven1991-A-rectangular", "ste", 2e-6), ("ozguven1991-C", "approximate", None)])
def test_free_flight_clear_is_never_wrong(name, method, backlash):
    """Where free_flight_clear says a step stays in free flight, the dense output has no
    point in contact (drive or back side): random steps of random length near and far
    from both surfaces, 5 % to 90 % of them cleared (so the check is not vacuous; few for
    a backlash below the STE's swing, 1 um against 5.6 um for B: the band moves)."""
    from dytem_fast.kernel.pack import params_vector
    from dytem_fast.options import Settings
    from dytem_fast.presets import preset

    system = preset(name)
    if backlash is not None:
        system = system.replace(backlash=backlash)
    p = params_vector(system, 9000.0, Settings(method=method))
    km, xs, period, interp, *_ = table_arrays(system.mesh)
    w0, kbar = p[L.P_W0], float(np.mean(km))
    x0 = w0 / kbar  # static deflection: free flight is x0 + b > -(delta - x_s) > x0
    b = p[L.P_B]
    r1, fm = p[L.P_R1], p[L.P_FMESH]
    rng = np.random.default_rng(3)
    th = np.linspace(0.0, 1.0, 65)
    out = np.empty(12)
    cleared = 0
    n = 600
    for _ in range(n):
        y = np.zeros(12)
        # the deflection delta = r1 y2 - r2 y4 (+ y10 - y8), set through y2: in, near and
        # beyond the free-flight band, moving over a step by up to a few band widths
        gap = -x0 - rng.uniform(-0.2, 1.2) * b
        y[2] = (gap + float(np.mean(xs))) / r1
        y[3] = rng.normal() * b * fm / r1
        Ks = np.zeros((7, 12))
        Ks[:, 2] = rng.normal(size=7) * b * fm / r1 * rng.uniform(0.01, 3.0)
        Ks[:, 3] = rng.normal(size=7) * b * fm ** 2 / r1 * rng.uniform(0.01, 3.0)
        t = rng.uniform(0.0, 0.05)
        h = rng.uniform(0.01, 0.5) / fm
        clear = KE.free_flight_clear(t, h, y, Ks, p, (km, xs, period, interp, -np.inf, np.inf))
        if not clear:
            continue
        cleared += 1
        for q in th:
            KS.dense(q, h, y, Ks, out)
            wd, wb, _, _ = KR.mesh_force(t + q * h, out, p, (km, xs, period, interp, -np.inf, np.inf))
            assert wd < 0.0 and wb > 0.0, (q, wd, wb)
    assert 0.05 * n <= cleared <= 0.9 * n, cleared


@pytest.mark.parametrize("name, model, zeta", [
    ("ozguven1991-A", "dytem", None), ("ozguven1991-B", "dytem", None),
    ("ozguven1991-A", "dyte", None), ("ozguven1991-A", "dytem", 4.0)])
def test_free_flight_clear_is_never_wrong_for_any_state(name, model, zeta):
    """As above with every state component and stage random (all terms of the deflection
    and its rate, fast separating and approaching motions), steps of up to three mesh
    cycles and a breakpoint segment [phi_lo, phi_hi] inside the step; with a heavily
    damped mesh (zeta 4) the damping term c delta' can outweigh k (delta - x_s), so both
    ends of the k and c ranges matter."""
    from dytem_fast.kernel.pack import params_vector
    from dytem_fast.options import Settings
    from dytem_fast.presets import preset

    system = preset(name).replace(backlash=2e-5)
    if zeta is not None:
        system = system.replace(mesh_damping_ratio=zeta)
    p = params_vector(system, 9000.0, Settings(model=model))
    km, xs, period, interp, *_ = table_arrays(system.mesh)
    x0 = p[L.P_W0] / float(np.mean(km))
    b, fm = p[L.P_B], p[L.P_FMESH]
    r1, r2 = p[L.P_R1], p[L.P_R2]
    rng = np.random.default_rng(9)
    out = np.empty(12)
    cleared = 0
    n = 1500
    for _ in range(n):
        scale = b * rng.uniform(0.01, 2.0)
        y = rng.normal(size=12) * scale
        y[2] += rng.uniform(0.0, 50.0)  # large angles, as late in a run
        y[4] = (r1 * y[2] + y[10] - y[8] - float(np.mean(xs)) + x0 + rng.uniform(-0.2, 1.2) * b) / r2
        Ks = rng.normal(size=(7, 12)) * scale * fm * rng.uniform(0.01, 5.0)
        if model == "dyte":
            y[6:] = 0.0
            Ks[:, 6:] = 0.0
        t = rng.uniform(0.0, 0.05)
        h = rng.uniform(0.01, 3.0) / fm
        lo = (t + rng.uniform(-0.5, 0.5) * h) * fm if rng.random() < 0.3 else -np.inf
        hi = lo + rng.uniform(0.0, 2.0) * h * fm if np.isfinite(lo) else np.inf
        if not KE.free_flight_clear(t, h, y, Ks, p, (km, xs, period, interp, lo, hi)):
            continue
        cleared += 1
        for q in np.linspace(0.0, 1.0, 65):
            KS.dense(q, h, y, Ks, out)
            wd, wb, _, _ = KR.mesh_force(t + q * h, out, p, (km, xs, period, interp, lo, hi))
            assert wd < 0.0 and wb > 0.0, (q, wd, wb)
    assert 0.05 * n <= cleared <= 0.9 * n, cleared


@pytest.mark.parametrize("zeta", [0.1, 4.0])
def test_free_flight_clear_at_its_edge(zeta):
    """Adversarial steps over a whole mesh cycle (so k and x_s take their full table
    range) with a constant deflection and rate, scanned across the edge where contact
    first appears: the enclosure must refuse every step that touches (drive or back
    side), whichever ends of the k and c ranges decide it, and clear some that do not."""
    from dytem_fast.kernel.pack import params_vector
    from dytem_fast.options import Settings
    from dytem_fast.presets import preset

    system = preset("ozguven1991-A").replace(backlash=2e-5, mesh_damping_ratio=zeta)
    p = params_vector(system, 9000.0, Settings())
    km, xs, period, interp, *_ = table_arrays(system.mesh)
    r1, fm, b = p[L.P_R1], p[L.P_FMESH], p[L.P_B]
    x0 = p[L.P_W0] / float(np.mean(km))
    c_mid = p[L.P_CM_COEF] * np.sqrt(np.mean(km))
    h = 1.0 / fm
    out = np.empty(12)
    Ks = np.zeros((7, 12))
    cleared = touched = 0
    near = np.linspace(-3.0, 1.0, 17) * x0  # across the drive-side edge (delta - x_s = -x0)
    for gap in np.concatenate([near, near - b]):  # ... and across the back-side edge
        for v in np.linspace(-4.0, 4.0, 81) * p[L.P_W0] / c_mid:
            y = np.zeros(12)
            y[2] = (gap + float(np.mean(xs))) / r1
            y[3] = v / r1
            clear = KE.free_flight_clear(0.0, h, y, Ks, p, (km, xs, period, interp, -np.inf, np.inf))
            contact = False
            for q in np.linspace(0.0, 1.0, 401):
                KS.dense(q, h, y, Ks, out)
                wd, wb, _, _ = KR.mesh_force(q * h, out, p, (km, xs, period, interp, -np.inf, np.inf))
                contact = contact or not (wd < 0.0 and wb > 0.0)
            assert not (clear and contact), (gap, v)
            cleared += clear
            touched += contact
    assert cleared > 50 and touched > 50, (cleared, touched)


# ------------------------------- the enclosure from what the step has (issue 14, kernel)
def test_dense_output_interpolates_the_step_ends_and_slopes():
    """What _bernstein_fsal relies on, from the tableau's floats: the rows of P sum to B
    (p(1) is the 5th-order solution) and sum_q (q+1) P[s][q] is 1 for the FSAL stage, 0
    for the others (p'(1) = h k6), to the 4e-15 its round-off argument allows."""
    from dytem_fast.kernel.tableau import B, P

    for s in range(7):
        assert abs(sum(P[s]) - B[s]) < 1e-15
        slope = sum((q + 1) * P[s][q] for q in range(4))
        assert abs(slope - (1.0 if s == 6 else 0.0)) < 4e-15, (s, slope)
        assert P[s][0] == (1.0 if s == 0 else 0.0)
    assert P[1] == (0.0, 0.0, 0.0, 0.0)


def test_bernstein_fsal_is_the_reference_form():
    """_bernstein_fsal (the kernel's: the end coefficients from the step's ends and end
    slopes) against _bernstein (all four power coefficients from the stages) on random
    stages, the end value as the step forms ynew: b0, b1, b2 the same to the bit, b3, b4
    the same to round-off of the terms (a few ulps; the enclosure's tolerance is 1e-14 of
    them). A wrong coefficient (say b3 from k5) fails by orders of magnitude."""
    from dytem_fast.kernel.tableau import B

    rng = np.random.default_rng(14)
    for _ in range(2000):
        c0 = rng.normal() * 10.0 ** rng.uniform(-6, 2)
        k = rng.normal(size=7) * 10.0 ** rng.uniform(-3, 3)
        h = 10.0 ** rng.uniform(-7, -2)
        c1 = c0 + h * sum(B[s] * k[s] for s in range(7))
        ref = KE._bernstein(c0, *k, h)
        new = KE._bernstein_fsal(c0, c1, k[0], *k[2:], h)
        assert new[:3] == ref[:3]
        scale = abs(c0) + h * np.sum(np.abs(k))
        for j in (3, 4):
            assert abs(new[j] - ref[j]) <= 2e-15 * scale, (j, new[j], ref[j], scale)


def _free_flight_steps(name, rpm, n_settle):
    """Real steps: from the end state of a kernel run (A at 10 000 rpm separates in 46 %
    of its recording window) on to where the gears separate, steps of 1e-3 to 0.5 mesh
    cycles taken by dp_step_fsal in the frozen free-flight regime, advancing along the
    trajectory while it stays there.
    Yields (t, h, y, ynew, Ks, k6, x6, ka, xa, p, mesh): (ka, xa) the table at t from
    the FSAL stage of the step that ended there (NaN for the first)."""
    from dytem_fast.kernel import driver
    from dytem_fast.kernel.pack import initial_state, params_vector
    from dytem_fast.options import Settings
    from dytem_fast.presets import ozguven1991

    system = ozguven1991(name)
    st = Settings(settle_cycles=n_settle, record_cycles=1)
    p = params_vector(system, rpm, st)
    tab = table_arrays(system.mesh)
    km, xs, period, interp, bps, share, s1, s2, eps = tab
    red = np.zeros(L.N_RED)
    status = driver.run_point(p, km, xs, period, interp, bps, share, s1, s2, eps,
                              initial_state(system, st), n_settle, 1, 20, 0, 1, 1e-6, 1e-12,
                              0.25 / p[L.P_FMESH], 10 ** 7, 1, 1, red, np.zeros((0, L.N_HIST)),
                              L.NO_STOP)
    assert status == L.OK
    t = red[L.R_T_END]
    y = red[L.R_Y_END:L.R_Y_END + 12].copy()
    fm = p[L.P_FMESH]
    pt = driver.params_tuple(p)
    mesh = (km, xs, period, interp, -np.inf, np.inf)
    rng = np.random.default_rng(int(rpm) + n_settle)
    Ks, ynew, ytmp = np.zeros((7, 12)), np.empty(12), np.empty(12)
    dt = 2e-3 / fm
    # the run ends at a whole mesh cycle, in contact on these periodic motions: on along
    # the trajectory (switch at every stage) to where the gears separate
    for _ in range(1000):
        wd, wb, _, _ = KR.mesh_force(t, y, pt, mesh)
        if KR.regime_of(wd, wb) == 2:
            break
        KR.rhs(t, y, Ks[0], pt, mesh, 0)
        KS.dp_step_fsal(t, y, dt, Ks, ynew, ytmp, pt, mesh, 0, 1e-6, 1e-12, 12)
        t += dt
        y[:] = ynew
    ka, xa = np.nan, 0.0
    for _ in range(400):
        wd, wb, _, _ = KR.mesh_force(t, y, pt, mesh)
        if KR.regime_of(wd, wb) != 2:
            return
        KR.rhs(t, y, Ks[0], pt, mesh, 2)
        h = 10.0 ** rng.uniform(-3, np.log10(0.5)) / fm
        _, _, _, k6, x6 = KS.dp_step_fsal(t, y, h, Ks, ynew, ytmp, pt, mesh, 2, 1e-6, 1e-12, 12)
        yield t, h, y.copy(), ynew.copy(), Ks.copy(), k6, x6, ka, xa, pt, mesh
        # on by a short step (stays on the free-flight arc for many draws)
        KR.rhs(t, y, Ks[0], pt, mesh, 2)
        _, _, _, ka, xa = KS.dp_step_fsal(t, y, dt, Ks, ynew, ytmp, pt, mesh, 2, 1e-6, 1e-12, 12)
        t += dt
        y[:] = ynew


@pytest.mark.parametrize("name, rpm, settles", [("A", 10000.0, (30, 31, 33, 36, 40)),
                                                ("B", 12500.0, (30, 32, 35, 37))])
def test_kernel_enclosure_on_real_free_flight_steps(name, rpm, settles):
    """The kernel's call, free_flight_clear_at with the step's own ynew and its FSAL
    look-up (k6, x6) and the table at the start from the step before (or looked up), on
    real free-flight steps: the same answer as free_flight_clear (which forms the end
    from the stages and looks the table up at both ends), the table at the start the
    same as its look-up (the driver's reuse is exact), and every cleared step
    free of contact on 129 samples of its dense output. Short free-flight arcs give
    few steps; over all, many steps, some cleared and some refused (not vacuous)."""
    out = np.empty(12)
    n = cleared = 0
    for n_settle in settles:
        for t, h, y, ynew, Ks, k6, x6, ka, xa, p, mesh in _free_flight_steps(name, rpm,
                                                                             n_settle):
            d1 = KE.deflection(ynew, p)
            v1 = KE.deflection_rate(ynew, p)
            clear = KE.free_flight_clear_at(t, h, y, d1, v1, Ks, p, mesh, ka, xa, k6, x6)
            assert clear == KE.free_flight_clear(t, h, y, Ks, p, mesh), (t, h)
            assert clear == KE.free_flight_clear_at(t, h, y, d1, v1, Ks, p, mesh, np.nan, 0.0,
                                                    k6, x6)
            if not np.isnan(ka):
                assert (ka, xa) == KR.lookup(p[L.P_FMESH] * t, mesh)
            n += 1
            cleared += clear
            if clear:
                for q in np.linspace(0.0, 1.0, 129):
                    KS.dense(q, h, y, Ks, out)
                    wd, wb, _, _ = KR.mesh_force(t + q * h, out, p, mesh)
                    assert wd < 0.0 and wb > 0.0, (t, h, q, wd, wb)
    assert n >= 100 and 0 < cleared < n, (n, cleared)


def test_dense_mesh_state_is_dense_to_the_bit():
    """The probes' partial dense output (the eight components the mesh force reads) equals
    KS.dense bit for bit there, also inlined with the constant theta = 1/2 of the contact
    probe (its weights folded at compile time), and leaves the other four untouched."""
    from numba import njit

    @njit
    def at_half(h, y, ks, out):
        KS.dense_mesh_state(0.5, h, y, ks, out)

    rng = np.random.default_rng(17)
    mesh_part = [2, 3, 4, 5, 8, 9, 10, 11]
    full, part = np.empty(12), np.empty(12)
    for _ in range(300):
        y = rng.normal(size=12) * 10.0 ** rng.uniform(-8, 2, 12)
        Ks = rng.normal(size=(7, 12)) * 10.0 ** rng.uniform(-4, 6, (7, 1))
        h = 10.0 ** rng.uniform(-9, -2)
        for th in (0.5, *rng.uniform(0.0, 1.0, 4)):
            KS.dense(th, h, y, Ks, full)
            part[:] = np.nan
            (at_half if th == 0.5 else lambda *a: KS.dense_mesh_state(th, *a))(h, y, Ks, part)
            assert np.array_equal(part[mesh_part], full[mesh_part]), th
            assert np.isnan(part[[0, 1, 6, 7]]).all()
