"""Test helper: one operating point's kernel inputs built from a GearSystem and Settings
(as simulate() builds them), so that kernel tests call the drivers and the stepper's
parts by name instead of spelling out positional argument lists."""

from __future__ import annotations

import numpy as np

from dytem_fast.kernel import driver, layout as L
from dytem_fast.kernel.pack import initial_state, params_vector, table_arrays
from dytem_fast.options import Settings


class Point:
    """The inputs of one point: ``p`` (parameter vector), ``tables``
    (pack.PointTables), ``y0``; :meth:`run` integrates it with a driver entry."""

    def __init__(self, system, rpm: float, settings: Settings | None = None, y0=None):
        self.settings = settings if settings is not None else Settings()
        self.p = params_vector(system, rpm, self.settings)
        self.tables = table_arrays(system.mesh)
        self.y0 = initial_state(system, self.settings) if y0 is None else np.asarray(y0, float)

    def mesh(self, phi_lo: float = -np.inf, phi_hi: float = np.inf) -> tuple:
        return self.tables.mesh(phi_lo, phi_hi)

    def run(self, entry=driver.run_point, *, hist_rows: int = 0, locate: int | None = None,
            use_bp: int | None = None, n_settle: int | None = None,
            n_record: int | None = None, stop=L.NO_STOP):
        """(status, reductions, history) of the run by ``entry`` (run_point, or one of the
        jitted entries run_point_any / run_point_dytem_ste); locate, use_bp, n_settle
        and n_record default to the settings'."""
        s = self.settings
        red = np.zeros(s.reduction_size)
        hist = np.zeros((hist_rows, L.N_HIST))
        status = entry(
            self.p, *self.tables, self.y0,
            s.settle_cycles if n_settle is None else n_settle,
            s.record_cycles if n_record is None else n_record, s.points_per_cycle,
            int(s.solver == "fixed"), s.substeps, s.rtol, s.atol,
            s.max_step / self.p[L.P_FMESH], s.step_budget,
            int(s.locate_switches) if locate is None else locate,
            int(s.breakpoints) if use_bp is None else use_bp, red, hist, stop)
        return int(status), red, hist
