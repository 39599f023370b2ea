"""Order spectra: amplitudes of a signal at multiples of the mesh frequency.

A gear engineer reads transmission error by *mesh order*: order k is k times the mesh
frequency f_m = z1 n1 / 60, order 1/2 the subharmonic. For a signal sampled uniformly at
``ppc`` points per mesh cycle over a window of a whole number of its periods, the
one-sided discrete Fourier transform gives each order's amplitude exactly (no leakage,
no window function needed):

    A_k = (2 / N) | sum_r x_r exp(-2 pi i k r / ppc) |,   r = 0 .. N - 1,

so ``x(t) = a0 + A cos(2 pi k f_m t + p)`` gives A at order k and 0 at the other orders
of the grid (Oppenheim & Schafer, Discrete-Time Signal Processing, 3rd ed., sec. 8.5).
The same sums are accumulated inside the kernel for the sweep columns
``dte_order_<k>`` / ``force_order_<k>`` (``kernel.output.accumulate_orders``,
:func:`dytem_fast.kernel.pack.order_amplitudes`); this module works on recorded
histories (``Response.history``) and needs no Numba.
"""

from __future__ import annotations

import numpy as np

from .errors import ValidationError


def _window(signal, points_per_cycle: int) -> tuple[np.ndarray, int]:
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1 or x.size == 0:
        raise ValidationError("signal", x.shape, "must be a non-empty 1-D array")
    if isinstance(points_per_cycle, bool) or int(points_per_cycle) != points_per_cycle or points_per_cycle < 2:
        raise ValidationError("points_per_cycle", points_per_cycle, "must be a whole number >= 2")
    ppc = int(points_per_cycle)
    if x.size % ppc:
        raise ValidationError("signal", x.size, f"length must be a whole number of mesh cycles "
                              f"({ppc} points each)")
    if not np.all(np.isfinite(x)):
        raise ValidationError("signal", "non-finite", "must hold finite values only")
    return x, ppc


def order_amplitudes(signal, points_per_cycle: int, orders) -> np.ndarray:
    """Amplitudes (unit of ``signal``) at the given mesh ``orders`` (e.g. 0.5, 1, 2) of a
    signal sampled at ``points_per_cycle`` points per mesh cycle over a whole number of
    cycles. An order that is not a multiple of 1 / (window cycles), or at or above the
    Nyquist order ``points_per_cycle / 2``, is refused: its bin would leak or alias."""
    x, ppc = _window(signal, points_per_cycle)
    cycles = x.size // ppc
    orders = np.atleast_1d(np.asarray(orders, dtype=float))
    bins = orders * cycles
    if np.any(np.abs(bins - np.round(bins)) > 1e-9) or np.any(orders <= 0):
        raise ValidationError("orders", orders.tolist(), f"must be positive multiples of "
                              f"1/{cycles} (the window holds {cycles} mesh cycles)")
    if np.any(orders >= ppc / 2):
        raise ValidationError("orders", orders.tolist(), f"must be below the Nyquist order "
                              f"{ppc / 2:g} ({ppc} points per cycle)")
    r = np.arange(x.size)
    # phase 2 pi k r / ppc reduced with integer arithmetic: bin b over N points
    b = np.round(bins).astype(np.int64)
    phase = 2 * np.pi * ((np.outer(b, r) % x.size) / x.size)
    xc = x - x.mean()  # the mean does not enter a non-zero bin; removing it cuts round-off
    return 2.0 / x.size * np.abs(np.exp(-1j * phase) @ xc)


def spectrum(signal, points_per_cycle: int, max_order: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The one-sided amplitude spectrum of a signal over a whole number of mesh cycles:
    (orders, amplitudes), orders in steps of 1 / (window cycles) from the first non-zero
    bin up to ``max_order`` (default: below Nyquist)."""
    x, ppc = _window(signal, points_per_cycle)
    cycles = x.size // ppc
    amp = 2.0 / x.size * np.abs(np.fft.rfft(x - x.mean()))
    orders = np.arange(amp.size) / cycles
    keep = (orders > 0) & (orders < ppc / 2)
    if max_order is not None:
        keep &= orders <= max_order + 1e-12
    return orders[keep], amp[keep]


def response_orders(response, orders=(0.5, 1, 1.5, 2, 2.5, 3, 3.5, 4, 4.5, 5)) -> dict[str, np.ndarray]:
    """DTE (m) and mesh-force (N) order amplitudes of a ``simulate`` response from its
    recorded history (the same numbers as its ``dte_order_*`` metrics)."""
    h = response.history
    if h is None or h.empty:
        raise ValueError("the response holds no history (simulate(..., history=True))")
    ppc = response.settings.points_per_cycle
    return {"orders": np.asarray(orders, dtype=float),
            "dte": order_amplitudes(h["dte"].to_numpy(), ppc, orders),
            "mesh_force": order_amplitudes(h["mesh_force"].to_numpy(), ppc, orders)}
