"""The one-point metrics of simulate() (simulation._ok_point_metrics, Python floats) are
the sweep's vectorised reductions (kernel.pack.metrics_from_reductions, dyte_nan,
order_amplitudes) read on one row, to the bit: same keys in the same order, same types,
same values (zero signs and NaN included), on real runs and on reductions built to hit
the edge cases (ties, signed zeros, empty comparison windows, windows that are not whole
periods, orders at and above the Nyquist order)."""

from __future__ import annotations

import math
import struct
from dataclasses import replace

import numpy as np
import pytest

from dytem_fast import simulate
from dytem_fast.kernel import layout as L
from dytem_fast.options import Settings
from dytem_fast.presets import ozguven1991
from dytem_fast.schema import OK
from dytem_fast.simulation import _ok_point_metrics, _vector_point_metrics, point_metrics

from kernel_point import Point


def same(a: dict, b: dict) -> None:
    assert list(a) == list(b)
    for key in a:
        x, y = a[key], b[key]
        assert type(x) is type(y), (key, type(x), type(y))
        if isinstance(x, float):
            assert struct.pack("<d", x) == struct.pack("<d", y) or (math.isnan(x) and math.isnan(y)), \
                (key, x, y)
        else:
            assert x == y, (key, x, y)


class PeriodMesh:
    """A system's mesh table with another table period (the whole-period test of the
    order amplitudes); everything else read from the table."""

    def __init__(self, mesh, period: float):
        self._mesh = mesh
        self.period = period

    def __getattr__(self, name):
        return getattr(self._mesh, name)


class Stand:
    def __init__(self, system, period=None):
        self.static_load = system.static_load
        self.mesh = system.mesh if period is None else PeriodMesh(system.mesh, period)


def run_red(system, rpm, settings):
    status, red, _ = Point(system, rpm, settings).run()
    assert status == OK
    return red


@pytest.mark.parametrize("name, rpm, kw", [
    ("C", 12000, {}),
    ("C", 8000, dict(model="dyte")),
    ("D", 15000, dict(method="approximate")),
    ("E", 10000, dict(orders=2, points_per_cycle=4)),  # orders at and above ppc / 2
    ("C", 9000, dict(orders=0)),
    ("B", 12500, dict(settle_cycles=1, record_cycles=1, model="dytem-qs")),
])
def test_real_runs(name, rpm, kw):
    system = ozguven1991(name)
    settings = Settings(**{"settle_cycles": 3, "record_cycles": 2, **kw})
    red = run_red(system, rpm, settings)
    same(_ok_point_metrics(system, settings, red), _vector_point_metrics(system, settings, red, OK))


def test_simulate_takes_the_fast_path_and_keeps_its_metrics():
    system = ozguven1991("C")
    r = simulate(system, 11000, settle_cycles=3, record_cycles=2)
    settings = Settings(settle_cycles=3, record_cycles=2)
    red = run_red(system, 11000, settings)
    expect = _vector_point_metrics(system, settings, red, OK)
    got = {k: v for k, v in r.metrics.items() if k not in ("status", "message")}
    same(got, expect)


@pytest.mark.parametrize("seed", range(40))
def test_edge_reductions(seed):
    rng = np.random.default_rng(seed)
    system = ozguven1991("C")
    settings = Settings(settle_cycles=3, record_cycles=int(rng.integers(1, 7)),
                        orders=int(rng.integers(0, 6)),
                        model=["dytem", "dyte"][seed % 2])
    red = np.array(run_red(ozguven1991("C"), 10000, replace(settings, model="dytem")))
    pick = seed % 8
    if pick == 0:  # a tie of the settled change: the zero signs decide
        red[L.R_PRE_MAX_W] = red[L.R_MAX_W] - 1.0
        red[L.R_PRE_MIN_W] = red[L.R_MIN_W] + 1.0
    elif pick == 1:  # no comparison window: +-inf extremes, NaN settle_change
        red[L.R_PRE_N] = 0.0
        red[L.R_PRE_MAX_W] = -np.inf
        red[L.R_PRE_MIN_W] = np.inf
    elif pick == 2:  # a variance that rounds below zero, and one exactly zero
        x = float(rng.normal())
        red[L.R_SUM_X] = x * red[L.R_N]
        red[L.R_SUM_X2] = x * x * red[L.R_N] * (1 - 1e-15)
    elif pick == 3:
        red[L.R_SUM_X] = 0.0
        red[L.R_SUM_X2] = -0.0
    elif pick == 4:  # zero and negative-zero sums everywhere they are read
        for i in (L.R_MAX_W, L.R_MIN_W, L.R_SUM_W, L.R_MAX_X, L.R_MIN_X, L.R_MAX_PAIR):
            red[i] = -0.0 if rng.random() < 0.5 else 0.0
    elif pick == 5:  # order sums of any sign, some zero
        k = red.size - L.R_ORD0
        red[L.R_ORD0:] = rng.normal(size=k) * 10.0 ** rng.integers(-20, 5, size=k)
        red[L.R_ORD0::3] = -0.0
    elif pick == 6:  # a NaN extreme (never from the kernel; np.maximum's NaN rule)
        red[L.R_PRE_MAX_W] = np.nan
    else:  # a shooting row: a window of any whole number of cycles
        red[L.R_N] = float(rng.integers(1, 9) * settings.points_per_cycle)
    for period in (None, 1.0, 2.0, 3.0, 1.5, 2.0 + 1e-12):
        stand = Stand(system, period)
        same(_ok_point_metrics(stand, settings, red),
             _vector_point_metrics(stand, settings, red, OK))


def test_failed_and_empty_runs_take_the_vector_path():
    system = ozguven1991("C")
    settings = Settings(settle_cycles=3, record_cycles=2)
    red = run_red(system, 10000, settings)
    for status in (L.MAX_STEPS, L.NON_FINITE):
        same(point_metrics(system, settings, red, status),
             _vector_point_metrics(system, settings, red, status))
        assert math.isnan(point_metrics(system, settings, red, status)["df_force"])
    empty = red.copy()
    empty[L.R_N] = 0.0
    with np.errstate(all="ignore"):
        same(point_metrics(system, settings, empty, OK),
             _vector_point_metrics(system, settings, empty, OK))


def test_short_runs_skip_the_worker_thread_with_the_same_results(monkeypatch):
    """simulate() calls a run of at most DIRECT_STEPS attempted steps in this thread (the
    hand-over to interrupt's worker costs ~30 us a point); a longer one goes through
    interruptible (Ctrl-C); both give the same metrics and history to the bit. The
    shooting solver's one-period runs (interrupt.interruptible_run) are short too."""
    import dytem_fast.interrupt as intr

    system = ozguven1991("C")
    calls = []
    real = intr.interruptible
    monkeypatch.setattr(intr, "interruptible", lambda call: calls.append(1) or real(call))
    short = simulate(system, 10000, settle_cycles=3, record_cycles=2)
    assert calls == []
    budget = intr.DIRECT_STEPS + 1
    long = simulate(system, 10000, settle_cycles=3, record_cycles=2, max_steps=budget)
    assert calls == [1]
    same(short.metrics, long.metrics)
    assert np.array_equal(short.history_array, long.history_array)
    shot = simulate(system, 10000, start="shooting")
    # of its Newton iterations' and Jacobians' dozens of one-period runs, none; only the
    # recording run of 20 cycles (a budget of 400 000 steps) goes through the worker
    assert shot.metrics["status"] == "ok" and shot.metrics["newton_iterations"] >= 5
    assert calls == [1, 1]
