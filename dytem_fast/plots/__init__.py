"""Figures: dynamic factor and order amplitudes against speed, heat maps of 2-D sweeps,
Campbell diagrams, time histories and the mesh excitation.

Every ``plot_*`` function takes its data and an optional ``ax`` / ``axes`` (to compose
figures of one's own), returns the matplotlib Figure and never calls ``show()``; axes
carry engineering units (µm, N/(mm·µm), N, N·m, rpm). :func:`save_figure` writes a
figure with its provenance (package version, sweep file and its hash) as a footer and
in the file's metadata. The Agg backend is used when no display is available, so the
functions work on servers and in CI.
"""

from ._common import (FACTOR_NAMES, GRID_COLUMNS, SPEED_AXES, add_footer, provenance,
                      save_figure, varied_columns)
from .bifurcation import plot_bifurcation
from .campbell import plot_campbell
from .history import plot_history, plot_mesh
from .speed import (BRANCH_COLOURS, KINDS, mark_critical_speeds, plot_branches,
                    plot_dynamic_factors, plot_heatmap, plot_orders, plot_results,
                    plot_waterfall)

__all__ = ["FACTOR_NAMES", "GRID_COLUMNS", "SPEED_AXES", "BRANCH_COLOURS", "KINDS",
           "add_footer", "provenance", "save_figure", "varied_columns", "plot_bifurcation", "plot_campbell",
           "plot_history", "plot_mesh", "mark_critical_speeds", "plot_branches",
           "plot_dynamic_factors", "plot_heatmap", "plot_orders", "plot_results",
           "plot_waterfall"]
