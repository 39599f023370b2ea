"""Soundness of the free-flight enclosure (kernel.events.free_flight_clear) on tables
whose stiffness and STE do not move together.

The enclosure lets the kernel skip the in-step probes of a free-flight step; it must
never clear a step in which contact (drive side W_drive >= 0 or back side W_back <= 0)
occurs. test_kernel_tables checks it on the presets' tables, where k_m and x_s rise and
fall together, so a bound taken from the wrong end of one range is hidden by the other
(issue 16: the damping range from the wrong ends passed there, and on a table with
varying stiffness and flat STE it cleared 317 of 7406 steps that touch contact). Here:

* flat STE, varying stiffness (k from 0.5 to 1.5 of the mean): the k range alone decides;
* flat stiffness, varying STE: the x_s range alone decides;
* random tables (linear and step interpolation), a heavy mesh damping (zeta = 4) where
  c delta' outweighs k (delta - x_s), a constant c_m and the approximate method;

with steps scanned across both contact edges (adversarial: the deflection and its rate
constant over the step, so the bound is as tight as it gets) and random states and
stages, each cleared step checked against 401 samples of its dense output.
"""

from __future__ import annotations

import numpy as np
import pytest

from dytem_fast.kernel import events as KE, layout as L, rhs as KR, step as KS
from dytem_fast.kernel.pack import params_vector, table_arrays
from dytem_fast.options import Settings
from dytem_fast.mesh.table import MeshTable
from dytem_fast.presets import ozguven1991

N_TABLE = 40


def _table(kind, w0, kmean, seed=0):
    """(k, x_s, interpolation) of the named table kind."""
    rng = np.random.default_rng(seed)
    phi = np.arange(N_TABLE) / N_TABLE
    x0 = w0 / kmean
    if kind == "flat-ste":
        return kmean * (1.0 + 0.5 * np.sin(2 * np.pi * phi)), np.full(N_TABLE, x0), "linear"
    if kind == "flat-stiffness":
        return np.full(N_TABLE, kmean), x0 * (1.0 + 0.8 * np.sin(2 * np.pi * phi)), "linear"
    if kind == "anti-phase":  # x_s = W0/k would rise with 1/k; here it falls with it
        k = kmean * (1.0 + 0.5 * np.sin(2 * np.pi * phi))
        return k, x0 * (1.0 + 0.8 * np.sin(2 * np.pi * phi)), "linear"
    interp = "previous" if kind == "random-steps" else "linear"
    return kmean * rng.uniform(0.4, 1.6, N_TABLE), x0 * rng.uniform(0.0, 2.5, N_TABLE), interp


def _system(kind, *, zeta=0.1, constant_c=False, seed=0):
    base = ozguven1991("A")
    w0, kmean = base.static_load, base.mesh.mean_stiffness
    k, xs, interp = _table(kind, w0, kmean, seed)
    mesh = MeshTable.from_arrays(np.arange(N_TABLE) / N_TABLE, k, xs, static_load=w0,
                                 contact_ratio=1.56, interpolation=interp)
    changes = dict(mesh=mesh, backlash=6 * w0 / kmean, mesh_damping_ratio=zeta)
    if constant_c:
        changes["mesh_damping"] = 2 * zeta * np.sqrt(kmean * base.mesh_mass)
    return base.replace(**changes)


VARIANTS = [
    ("flat-ste", {}, "ste"), ("flat-ste", {"zeta": 4.0}, "ste"),
    ("flat-stiffness", {}, "ste"), ("flat-stiffness", {"zeta": 4.0}, "ste"),
    ("anti-phase", {"zeta": 4.0}, "ste"),
    ("random", {"seed": 1}, "ste"), ("random", {"seed": 2, "zeta": 4.0}, "ste"),
    ("random-steps", {"seed": 3, "zeta": 2.0}, "ste"),
    ("random", {"seed": 4, "zeta": 1.0, "constant_c": True}, "ste"),
    ("random", {"seed": 5}, "approximate"),
]
IDS = [f"{k}-{'-'.join(f'{a}{b}' for a, b in o.items()) or 'default'}-{m}" for k, o, m in VARIANTS]


def _contact_in_step(t, h, y, Ks, p, tab, lo, hi, n=401):
    """True when any of n samples of the step's dense output is in contact."""
    km, xs, period, interp = tab
    out = np.empty(12)
    for q in np.linspace(0.0, 1.0, n):
        KS.dense(q, h, y, Ks, out)
        wd, wb, _, _ = KR.mesh_force(t + q * h, out, p, (km, xs, period, interp, lo, hi))
        if not (wd < 0.0 and wb > 0.0):
            return True
    return False


def _setup(kind, opts, method):
    s = _system(kind, **opts)
    p = params_vector(s, 9000.0, Settings(method=method))
    km, xs, period, interp, *_ = table_arrays(s.mesh)
    return s, p, (km, xs, period, interp)


@pytest.mark.parametrize("kind, opts, method", VARIANTS, ids=IDS)
def test_never_clears_a_step_at_either_edge(kind, opts, method):
    """Adversarial steps: a constant deflection delta and rate delta' (stages zero) over
    steps of a whole mesh cycle and of random fractions of it, scanned across the
    drive-side edge (delta - x_s = -W0/k, where W_drive = 0 at rest) and the back-side
    edge (b further), with rates up to 2 W0/c. The enclosure must refuse every step in
    which a sample of the dense output touches either surface, and clear some steps (it
    is not vacuous) while refusing some that do not touch (it is an enclosure, not exact)."""
    s, p, tab = _setup(kind, opts, method)
    km, xs, period, interp = tab
    r1, fm, b, w0 = p[L.P_R1], p[L.P_FMESH], p[L.P_B], p[L.P_W0]
    kmean = float(np.mean(km))
    x0 = w0 / kmean
    c_mid = p[L.P_CBAR] if method == "approximate" else (
        p[L.P_CM_CONST] if p[L.P_CM_CONST] >= 0 else p[L.P_CM_COEF] * np.sqrt(kmean))
    rng = np.random.default_rng(16)
    Ks = np.zeros((7, 12))
    cleared = touched = 0
    xs_mean = float(np.mean(xs))
    near = np.linspace(-4.0, 2.0, 25) * x0
    for gap in np.concatenate([near, near - b]):
        for v in np.linspace(-2.0, 2.0, 21) * w0 / c_mid:
            for t, h in ((0.0, 1.0 / fm), (rng.uniform(0, 1) / fm, rng.uniform(0.05, 0.6) / fm)):
                y = np.zeros(12)
                y[2] = (gap + xs_mean) / r1
                y[3] = v / r1
                clear = KE.free_flight_clear(t, h, y, Ks, p, (km, xs, period, interp, -np.inf, np.inf))
                contact = _contact_in_step(t, h, y, Ks, p, tab, -np.inf, np.inf)
                assert not (clear and contact), (gap / x0, v * c_mid / w0, t * fm, h * fm)
                cleared += clear
                touched += contact
    n = 2 * near.size * 21 * 2
    print(f"{kind} {opts} {method}: cleared {cleared}, touched {touched} of {n}")
    assert cleared > 0.05 * n and touched > 0.2 * n, (cleared, touched, n)


@pytest.mark.parametrize("kind, opts, method", VARIANTS, ids=IDS)
def test_never_clears_a_step_for_random_states(kind, opts, method):
    """Random full states (every term of delta and delta', large angles as late in a
    run), random stages, steps of up to two mesh cycles, a breakpoint segment inside the
    step in a third of the draws: each cleared step sampled densely, no contact."""
    s, p, tab = _setup(kind, opts, method)
    km, xs, period, interp = tab
    r1, r2, fm, b, w0 = p[L.P_R1], p[L.P_R2], p[L.P_FMESH], p[L.P_B], p[L.P_W0]
    x0 = w0 / float(np.mean(km))
    rng = np.random.default_rng(61)
    cleared = 0
    n = 400
    for _ in range(n):
        scale = b * rng.uniform(0.01, 1.0)
        y = rng.normal(size=12) * scale
        y[2] += rng.uniform(0.0, 50.0)
        gap = -x0 - rng.uniform(-0.3, 1.3) * b  # in, near and beyond the free-flight band
        y[4] = (r1 * y[2] + y[10] - y[8] - float(np.mean(xs)) - gap) / r2
        Ks = rng.normal(size=(7, 12)) * scale * fm * rng.uniform(0.01, 3.0)
        t = rng.uniform(0.0, 0.05)
        h = rng.uniform(0.01, 2.0) / fm
        lo, hi = -np.inf, np.inf
        if rng.random() < 0.3:
            lo = (t + rng.uniform(-0.5, 0.5) * h) * fm
            hi = lo + rng.uniform(0.0, 2.0) * h * fm
        if not KE.free_flight_clear(t, h, y, Ks, p, (km, xs, period, interp, lo, hi)):
            continue
        cleared += 1
        assert not _contact_in_step(t, h, y, Ks, p, tab, lo, hi)
    assert cleared > 0.05 * n, cleared
