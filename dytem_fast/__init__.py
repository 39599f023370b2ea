"""dytem_fast: parametric sweeps of the six-degree-of-freedom non-linear spur-gear model
of Ozguven (J. Sound Vib. 145, 1991; program DYTEM), on a Numba Dormand-Prince kernel.

Heavy modules (numba, the kernel) are imported on first use, so that ``import
dytem_fast`` and ``dytem --version`` stay fast.
"""

from __future__ import annotations

__version__ = "0.1.0"

_LAZY = {
    "GearSystem": ("dytem_fast.system", "GearSystem"),
    "MeshTable": ("dytem_fast.mesh.table", "MeshTable"),
    "ValidationError": ("dytem_fast.errors", "ValidationError"),
    "natural_frequencies": ("dytem_fast.modes", "natural_frequencies"),
    "modes": ("dytem_fast.modes", "modes"),
    "simulate": ("dytem_fast.api", "simulate"),
    "Response": ("dytem_fast.simulation", "Response"),
    "sweep": ("dytem_fast.api", "sweep"),
    "continuation_sweep": ("dytem_fast.continuation", "continuation_sweep"),
    "arclength_continuation": ("dytem_fast.arclength", "arclength_continuation"),
    "read_results": ("dytem_fast.results", "read_results"),
    "write_results": ("dytem_fast.results", "write_results"),
    "load_system": ("dytem_fast.config", "load_system"),
    "presets": ("dytem_fast.presets", None),
}

__all__ = ["__version__", *_LAZY]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        mod = importlib.import_module(module)
        return mod if attr is None else getattr(mod, attr)
    raise AttributeError(f"module 'dytem_fast' has no attribute {name!r}")
