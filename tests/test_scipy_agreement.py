"""The kernel against scipy.integrate.solve_ivp on the hand-written right-hand side of
conftest.Reference (MODEL.md sections 2-5, 10), in a strongly non-linear case: contact
loss and back-side collisions every mesh cycle.

The reference shares nothing with the kernel except the mesh table, read through
``MeshTable.evaluate``. It is integrated with DOP853 (rtol 1e-11) segment by segment
between the table samples, so that no step straddles a kink of the linearly
interpolated STE; the contact switches (kinks of W, MODEL.md section 3) are located as
terminal events and the integration restarts there, so every step is smooth.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from dytem_fast import simulate
from dytem_fast.kernel import rhs as KR
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable

RPM = 8000.0
PPC = 64  # output points per cycle = table samples: outputs sit on segment ends
SETTLE, RECORD = 2, 4
#: the two cases: (speed in rpm, output points per cycle)
CASES = {"sinusoid": (8000.0, 64), "rectangular": (10000.0, 50)}


def _case_system(presets, case):
    """System C, all regimes visited every cycle:

    * "sinusoid": constant stiffness, harmonic STE of amplitude 2 W0/k (linear
      interpolation of 64 samples), backlash 2 W0/k (~18 um), 8000 rpm;
    * "rectangular": the ideal rectangular wave (contact ratio 1.56) with a double/single
      stiffness ratio of 3 ("previous" interpolation: jumps at 0 and 0.56 cycle, which are
      output points at 50 per cycle), backlash W0/k, 10 000 rpm, near the mesh resonance.
    """
    s = presets["C"]
    k, w0 = s.mesh.mean_stiffness, s.static_load
    if case == "sinusoid":
        mesh = MeshTable.sinusoid(k, w0, te_amplitude=2.0 * w0 / k, samples=PPC)
        return s.replace(mesh=mesh, backlash=2.0 * w0 / k)
    mesh = MeshTable.rectangular(k, 1.56, 3.0, w0)
    return s.replace(mesh=mesh, backlash=1.0 * w0 / k)


@pytest.fixture(scope="module")
def impact_system(presets):
    return _case_system(presets, "sinusoid")


def _integrate_reference(ref, n_cycles, ppc):
    """Rows (W, DTE, bearing force, regime, W_drive, W_back) at t_j = j / (ppc f_m),
    j = 0 .. n_cycles*ppc, and the number of contact switches met on the way."""
    y = ref.initial_state()
    dt = 1.0 / (ppc * ref.fm)
    n_out = n_cycles * ppc
    scale = (np.array([1e-4, 1.0] * 4 + [1e-6, 1e-2] * 2) if ref.model == "dytem"
             else np.array([1e-5, 1e-1]))

    def row(t, y):
        return (*ref.outputs(t, y), *ref.force(t, y)[2:])

    def ev_drive(t, y):
        return ref.force(t, y)[2]

    def ev_back(t, y):
        return ref.force(t, y)[3]

    for ev in (ev_drive, ev_back):
        ev.terminal = True
    out = [row(0.0, y)]
    switches = 0
    for j in range(n_out):
        t0, t1 = j * dt, (j + 1) * dt
        # inside output interval j the table is smooth (its kinks and jumps are output
        # points): read it on this interval's piece only
        ref.phi_window = ((j + 1e-9) / ppc, (j + 1 - 1e-9) / ppc)
        t = t0
        while t < t1 - 1e-12 * dt:
            sol = solve_ivp(ref.rhs, (t, t1), y, method="DOP853", rtol=1e-11,
                            atol=1e-13 * scale, events=(ev_drive, ev_back))
            assert sol.status >= 0, sol.message
            y = sol.y[:, -1]
            t = sol.t[-1]
            if sol.status == 1:  # a switch: step just past it (1e-9 of an output interval,
                # an explicit Euler step: its error is O(1e-18 dt^2)) so that the event is
                # not found again at the start of the next call
                switches += 1
                t_next = min(t + 1e-9 * dt, t1)
                y = y + (t_next - t) * ref.rhs(t, y)
                t = t_next
        # outputs at t1 from the right-hand piece: the table is right-continuous (sample
        # i holds on [phi_i, phi_i+1)), so at a jump the output takes the value after it
        ref.phi_window = ((j + 1 + 1e-9) / ppc, (j + 2 - 1e-9) / ppc)
        out.append(row(t1, y))
    ref.phi_window = None
    return np.array(out), switches


@pytest.fixture(scope="module")
def reference_runs(presets, Ref):
    """scipy reference outputs of the recording window, per case and model (computed once,
    on demand)."""
    cache = {}

    def get(case, model):
        if (case, model) not in cache:
            rpm, ppc = CASES[case]
            system = _case_system(presets, case)
            ref = Ref(system, rpm, model=model)
            out, switches = _integrate_reference(ref, SETTLE + RECORD, ppc)
            cache[case, model] = (system, ref, out[SETTLE * ppc:(SETTLE + RECORD) * ppc],
                                  switches)
        return cache[case, model]

    return get


# kernel rtol -> accepted max |W - W_ref| / (W range). Both solutions converge to each
# other as rtol falls (measured in the sinusoid case, DYTEM / DYTE: 4.6e-6 / 1.9e-5 at
# rtol 1e-7 (DYTE with locate_switches=False; see the missed-impact test), 1.3e-7 / 3.3e-7
# at 1e-9, 1.5e-8 / 3e-8 at 1e-10, so the reference itself is good to ~1e-9; in the
# rectangular case 3.6e-8 / 4.8e-8 at 1e-7 and 7e-10 / 5e-10 at 1e-9). Margins >= 6x.
TOLERANCES = {1e-7: 2e-4, 1e-9: 2e-6}


AGREEMENT = [(case, model, rtol) for case in CASES for model in ("dytem", "dyte")
             for rtol in (1e-9, 1e-7)]


@pytest.fixture(scope="module", params=AGREEMENT, ids=lambda p: f"{p[0]}-{p[1]}-rtol{p[2]:g}")
def agreement(request, reference_runs):
    case, model, rtol = request.param
    system, ref, out, switches = reference_runs(case, model)
    rpm, ppc = CASES[case]
    r = simulate(system, rpm, model=model, settle_cycles=SETTLE, record_cycles=RECORD,
                 points_per_cycle=ppc, rtol=rtol, atol=1e-14)
    return f"{case}-{model}", rtol, ref, out, switches, r


def test_initial_state_matches_reference(impact_system, Ref):
    # pack.initial_state against MODEL.md section 5 written out in conftest
    for model in ("dytem", "dyte"):
        y0 = initial_state(impact_system, Settings(model=model))
        want = Ref(impact_system, RPM, model=model).initial_state()
        if model == "dyte":
            R1, R2 = impact_system.base_radius_pinion, impact_system.base_radius_gear
            got = np.array([R1 * y0[2] - R2 * y0[4], R1 * y0[3] - R2 * y0[5]])
        else:
            got = y0
        assert np.allclose(got, want, rtol=1e-13, atol=1e-20)


def test_all_regimes_visited(agreement):
    _, _, ref, out, _, r = agreement
    assert r.metrics["status"] == "ok"
    assert set(np.unique(out[:, 3]).astype(int)) == {1, 2, 3}
    assert set(r.history.regime.unique()) == {1, 2, 3}
    assert r.metrics["min_mesh_force"] < -ref.W0  # real back-side impacts
    assert r.metrics["backside_fraction"] > 0.1 and r.metrics["separation_fraction"] > 0.05


def test_mesh_force_history_matches_scipy(agreement):
    """Mesh force, DTE and bearing force at the output points of the recording window,
    relative to their ranges (the force swings over ~8 W0, -2.8 W0 .. 5 W0), within
    TOLERANCES[rtol]. The regime must agree at every point where the reference is not
    within 1e-6 W0 of a switching surface, and the kernel must locate as many switches as
    the reference met (4 per cycle here)."""
    model, rtol, ref, out, switches, r = agreement
    h = r.history
    ppc = len(out) // RECORD
    assert len(h) == RECORD * ppc
    t_want = np.arange(SETTLE * ppc, (SETTLE + RECORD) * ppc) / (ppc * ref.fm)
    assert np.allclose(h.time.to_numpy(), t_want, rtol=1e-12, atol=0)
    w = h.mesh_force.to_numpy()
    span = np.ptp(out[:, 0])
    err_w = np.max(np.abs(w - out[:, 0])) / span
    err_x = np.max(np.abs(h.dte.to_numpy() - out[:, 1])) / np.ptp(out[:, 1])
    err_b = np.max(np.abs(h.bearing_force_pinion.to_numpy() - out[:, 2])) / span
    print(f"{model} rtol {rtol:g}: max |dW| / range = {err_w:.2e}, DTE {err_x:.2e}, "
          f"bearing {err_b:.2e}, switches {r.metrics['located_switches']} (reference {switches})")
    tol = TOLERANCES[rtol]
    assert err_w < tol
    assert err_x < tol
    assert err_b < tol
    clear = np.minimum(np.abs(out[:, 4]), np.abs(out[:, 5])) > 1e-6 * ref.W0
    assert clear.sum() > 0.9 * clear.size
    assert np.array_equal(h.regime.to_numpy()[clear], out[clear, 3].astype(int))
    assert r.metrics["located_switches"] == switches


# =========================================== building blocks against the reference
@pytest.mark.parametrize("case", list(CASES))
@pytest.mark.parametrize("method", ["ste", "approximate"])
@pytest.mark.parametrize("model", ["dytem", "dyte"])
def test_kernel_rhs_matches_reference_in_every_regime(presets, Ref, case, method, model):
    """The jitted rhs (switch applied, lock=0) against the hand-written one at random
    states around equilibrium that fall in each regime, for both methods (MODEL.md eq. 14
    and 22-24) and both models. Tolerance 1e-8 of each component's scale (the DTE is a
    difference of O(1e-3 m) numbers, so ~1e-13 relative round-off is amplified ~300x)."""
    rng = np.random.default_rng(7)
    s = _case_system(presets, case)
    rpm = CASES[case][0]
    ref = Ref(s, rpm, model=model, method=method)
    st = Settings(model=model, method=method)
    p = params_vector(s, rpm, st)
    km, xs, period, interp, *_ = table_arrays(s.mesh)
    y_eq = initial_state(s, st)
    seen = set()
    for _ in range(300):
        t = rng.uniform(0, 3) / ref.fm
        y = y_eq.copy()
        dx = rng.uniform(-4, 4) * ref.W0 / s.mesh.mean_stiffness
        y[2] += dx / s.base_radius_pinion  # move the pinion: change delta by dx
        y[3] += rng.uniform(-1, 1)  # and its speed
        if model == "dytem":
            y[8] += rng.uniform(-1, 1) * 1e-6
            y[11] += rng.uniform(-1, 1) * 1e-2
        dy = np.zeros(12)
        w = KR.rhs(t, y, dy, p, (km, xs, period, interp, -math.inf, math.inf), 0)
        if model == "dyte":
            yr = np.array([s.base_radius_pinion * y[2] - s.base_radius_gear * y[4],
                           s.base_radius_pinion * y[3] - s.base_radius_gear * y[5]])
            want = ref.rhs(t, yr)
            got = np.array([yr[1], s.base_radius_pinion * dy[3] - s.base_radius_gear * dy[5]])
            assert np.all(dy[6:] == 0) and dy[0] == dy[1] == 0
            # the kernel's own position derivatives, not the copy above, against the reference
            np.testing.assert_allclose(s.base_radius_pinion * dy[2] - s.base_radius_gear * dy[4],
                                       want[0], rtol=1e-12, atol=1e-15)
        else:
            yr = y
            want = ref.rhs(t, yr)
            got = dy
        wr, reg, wd, wb = ref.force(t, yr)
        if min(abs(wd), abs(wb)) < 1e-6 * ref.W0:
            continue  # too close to a switching surface to call
        frac = (ref.fm * t) % 1.0
        if case == "rectangular" and min(abs(frac - 0.56), frac, 1 - frac) < 1e-9:
            continue  # on a stiffness jump
        seen.add(reg)
        assert w == pytest.approx(wr, rel=1e-8, abs=1e-8 * ref.W0)
        tol = 1e-8 * (np.abs(want) + (ref.W0 * 50 + 1e3))
        assert np.all(np.abs(got - want) <= tol), (model, reg, got, want)
    assert seen == {1, 2, 3}


def test_no_switch_missed_inside_a_step(presets, reference_runs):
    """Every contact switch must be located, whatever the tolerance. The kernel freezes the
    regime over a step; an excursion that starts and ends inside one step (a back-side
    impact of 0.16 cycle inside a 0.25-cycle free-flight step: in DYTE the free flight is a
    parabola, the error estimate vanishes and the step grows to max_step) is invisible at
    the step end and is found by the probes of the dense output inside the step
    (kernel.events.N_PROBE_FREE). The reference meets 4 switches per cycle."""
    for model in ("dytem", "dyte"):
        system, ref, _, switches = reference_runs("sinusoid", model)
        for rtol in (1e-6, 3e-7, 1e-7, 3e-8, 1e-8):
            m = simulate(system, CASES["sinusoid"][0], model=model, settle_cycles=SETTLE,
                         record_cycles=RECORD, points_per_cycle=PPC, rtol=rtol,
                         history=False).metrics
            assert m["located_switches"] == switches, (model, rtol)


@pytest.mark.parametrize("interp", ["linear", "previous"])
def test_kernel_lookup_matches_table_evaluate(interp):
    """The kernel's table look-up and MeshTable.evaluate are documented to be the same
    function. Checked on a 4-sample table at random positions and, in particular, just
    below and just above period boundaries (phi = m -+ 1e-12), where round-off in
    phi = f t puts the kernel on every run."""
    km = np.array([1.0, 2.0, 3.0, 4.0]) * 1e8
    xs = np.array([4.0, 1.0, 3.0, 2.0]) * 1e-6
    tab = MeshTable.from_arrays(np.arange(4) / 4, km, xs, static_load=1.0, contact_ratio=1.5,
                                interpolation=interp)
    rng = np.random.default_rng(3)
    phis = list(rng.uniform(-3, 7, 200))
    for m in (1.0, 2.0, 7.0):
        phis += [m - 1e-12, m + 1e-12, m - 1e-7]
    code = 0 if interp == "linear" else 1
    for phi in phis:
        k_want, x_want = (float(v) for v in tab.evaluate(phi))
        k_got, x_got = KR.lookup(phi, (tab.mesh_stiffness, tab.static_te, tab.period, code, -math.inf, math.inf))
        if interp == "previous" and abs(phi * 4 - round(phi * 4)) < 1e-8:
            continue  # the kernel deliberately takes the right-hand sample at a jump
        # continuity of linear interpolation: within 1e-6 of a sample the two may differ
        # by the slope times 1e-9 of a sample spacing (the kernel's nudge), no more.
        assert k_got == pytest.approx(k_want, rel=1e-7), phi
        assert x_got == pytest.approx(x_want, rel=1e-7), phi
