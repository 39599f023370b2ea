"""What kind of steady response a point is (issue 12): period-k, quasi-periodic, chaotic,
unsettled or failed, decided from its Poincaré samples.

The kernel samples the state once per excitation period (the mesh period, or the table's
hunting period where the mesh table repeats only after several mesh cycles) over the
recording window (``kernel.output.sample_poincare``); :func:`poincare_samples` returns the last
``Settings.poincare`` of them per point. A sample is (DTE, its rate, mesh force, pinion
shaft torque); the classifier works in the section plane (DTE, DTE rate), the rate made
comparable by the mesh frequency, both relative to the DTE range s of the recording
window (largest minus smallest DTE at all its output points):

    u_q = (x_q, v_q / (2 pi f_mesh)) / s

The tests, in this order (the tolerances are module constants):

1. ``failed``: the kernel run did not finish (status not ok) or a sample is not finite.
2. ``period-k``: the smallest k <= min(``max_period``, m / 4) (m samples) for which
   the points fall into k clusters, those of the samples q = j mod k (j = 0 .. k-1),
   each within PERIOD_TOL of its centroid: the response repeats every k excitation
   periods. A linear system and any settled period-one response give k = 1. (Testing
   the centroids, not |u_{q+k} - u_q|, keeps a decaying transient near half the
   excitation frequency from passing as period-2: its points two apart are closer
   than its points one apart.)
3. ``unsettled`` (not stationary): the extent of the points in either coordinate
   changes by more than STATIONARY_TOL (relative) between the first and the second half
   of the samples: a transient still decaying (or growing), e.g. after a jump.
4. The Poincaré sequence of the DTE is fitted by linear prediction (Prony's method,
   :func:`prony`) as a sum of min(LP_ORDER, (m - 1) // 4) complex exponentials z^q:
   a relative residual above LP_RESIDUAL is no discrete spectrum: ``chaotic``.
5. ``unsettled``: the component with the most energy decays or grows, | |z| - 1 | >
   DECAY_TOL per sample (a lightly damped mode still ringing down: System A's drive
   mode loses 0.11 % a mesh cycle at 6000 rpm, so it needs thousands of cycles), or its
   frequency is commensurate, within RATIONAL_TOL of j / k with k <= max_period (a
   period-k response still approaching its orbit, e.g. at the ends of a period-two
   window).
6. ``quasi-periodic``: a discrete spectrum of sustained lines. A response on a torus
   (two incommensurate frequencies: the mesh frequency and a free mode's, or a
   Neimark-Sacker orbit's) samples a closed curve, whose sequence is a sum of lines at
   the rotation number rho and its combinations; ``response_frequency`` is rho, the
   frequency of that dominant component in cycles per sample (per excitation period, in
   [0, 0.5]), so that the DTE has lines at rho and 1 - rho of the excitation frequency
   beside its harmonics: the line is incommensurate (not within RATIONAL_TOL of j / k,
   k <= max_period). A period k > max_period passes this test too (a line at 1/k): the
   classifier cannot tell it from a torus and says quasi-periodic.

``chaotic`` is a claim of this spectral test (no discrete spectrum of LP_ORDER lines),
not of a positive Lyapunov exponent, which is not computed; with fewer than about 200
samples a torus with many combination lines can fail the fit (use ``poincare = 256``
for bifurcation studies).

The ``settled`` column (the extremes of the mesh force of the recording window against
those of the window before, within 1 % of W0) keeps its meaning: it is a claim about
period-one points only. A period-1 point is settled to PERIOD_TOL of its DTE range, a
tighter test, so period-1 points are nearly always ``settled``; for the others the flag
says only that the window's extremes repeat, not that the response is periodic.
"""

from __future__ import annotations

import numpy as np

#: largest distance between Poincaré points k samples apart (relative to the DTE range of
#: the recording window) for a period-k response
PERIOD_TOL = 1e-4
#: largest relative change of the extent of the Poincaré points (each coordinate) from the
#: first to the second half of the samples for a stationary response (else unsettled)
STATIONARY_TOL = 0.1
#: order of the linear prediction (complex exponentials) fitted to a non-periodic sequence
#: of m samples: min(LP_ORDER, (m - 1) // 4) (a torus section with its combination lines
#: needs a few dozen: System B at 7650 rpm, 256 samples: residual 0.029 at order 16,
#: 0.0024 at 48)
LP_ORDER = 48
#: largest relative residual of that prediction for a discrete spectrum (else chaotic)
LP_RESIDUAL = 1e-2
#: a sustained line this close to j / k (k <= max_period, cycles per sample) is commensurate
RATIONAL_TOL = 2e-3
#: largest | |z| - 1 | of the dominant component per sample for a sustained one (else
#: the sequence still decays or grows: unsettled)
DECAY_TOL = 2e-4
#: the values of the ``response`` column besides ``period-k`` (k = 1 .. max_period)
NON_PERIODIC = ("quasi-periodic", "chaotic", "unsettled", "failed")


def period_label(k: int) -> str:
    return f"period-{int(k)}"


def response_values(max_period: int) -> tuple[str, ...]:
    """The allowed values of the ``response`` column for a ``max_period`` setting (also
    the column's categories, in this order)."""
    return tuple(period_label(k) for k in range(1, int(max_period) + 1)) + NON_PERIODIC


#: the values for the default max_period (8); shooting rows use period_label(k) too
RESPONSE_VALUES = response_values(8)


def poincare_samples(red: np.ndarray, settings) -> np.ndarray:
    """(n, settings.poincare, 4) Poincaré samples of reduction rows ``red`` in time order,
    the last ``poincare`` of each point's recording window (NaN where the window had
    fewer, or the row none): DTE (m), DTE rate (m/s), mesh force (N), pinion shaft torque
    (N m; NaN for DYTE)."""
    from .kernel import layout as L

    red = np.atleast_2d(red)
    n, m = red.shape[0], settings.poincare
    out = np.full((n, m, L.PC_VALUES), np.nan)
    block = settings.poincare_block
    if m == 0 or block == 0 or red.shape[1] < settings.reduction_size:
        return out
    start = settings.reduction_size - block
    cap = (block - L.PC_HEAD) // L.PC_VALUES
    ring = red[:, start + L.PC_HEAD:start + L.PC_HEAD + cap * L.PC_VALUES].reshape(
        n, cap, L.PC_VALUES)
    count = np.nan_to_num(red[:, start], nan=0.0).astype(np.int64)
    for i in range(n):
        c = int(count[i])
        take = min(c, m)
        if take == 0:
            continue
        q = np.arange(c - take, c)  # the last samples, oldest first
        out[i, m - take:] = ring[i, q % cap]
    return out


def classify(samples: np.ndarray, dte_range: float, fmesh: float, ok: bool,
             max_period: int = 8) -> tuple[str, float]:
    """(response, response_frequency) of one point from its Poincaré samples ((m, 4),
    :func:`poincare_samples`), its recording window's DTE range (m) and mesh frequency
    (Hz); ``ok``: the kernel run finished. response_frequency is the rotation number of a
    quasi-periodic point (cycles per excitation period), else NaN. Module docstring."""
    x = samples[:, 0]
    v = samples[:, 1]
    if not ok or x.size == 0 or not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        return "failed", np.nan
    s = dte_range if np.isfinite(dte_range) and dte_range > 0 else 0.0
    s = max(s, 1e-12 * max(np.max(np.abs(x)), 1e-300))  # a system at rest: any scale
    u = np.column_stack([x / s, v / (2.0 * np.pi * fmesh * s)])
    m = u.shape[0]
    q = np.arange(m)
    for k in range(1, min(max_period, m // 4) + 1):
        # k clusters: the points of each residue q mod k about their centroid
        centres = np.array([u[j::k].mean(axis=0) for j in range(k)])
        if float(np.hypot(*(u - centres[q % k]).T).max()) <= PERIOD_TOL:
            return period_label(k), np.nan
    half = m // 2
    span1, span2 = np.ptp(u[:half], axis=0), np.ptp(u[m - half:], axis=0)
    if np.any(np.abs(span1 - span2) > STATIONARY_TOL * np.maximum(span1, span2) + PERIOD_TOL):
        return "unsettled", np.nan
    resid, radius, rho = prony(x / s, min(LP_ORDER, (m - 1) // 4))
    if resid > LP_RESIDUAL:
        return "chaotic", np.nan
    if abs(radius - 1.0) > DECAY_TOL or commensurate(rho, max_period):
        return "unsettled", np.nan
    return "quasi-periodic", rho


def commensurate(rho: float, max_period: int) -> bool:
    """Whether rho lies within RATIONAL_TOL of a fraction j / k, k <= max_period (0 and
    1/2 included): a sustained line there is a period-k response not yet within
    PERIOD_TOL (or its slow modulation), not a torus."""
    if not np.isfinite(rho):
        return True
    return any(abs(rho - round(rho * k) / k) < RATIONAL_TOL for k in range(1, max_period + 1))


def prony(x: np.ndarray, order: int) -> tuple[float, float, float]:
    """Linear prediction (Prony's method) of the sequence x: the differences y = x_{q+1} -
    x_q (a constant removed) fitted as a sum of ``order`` complex exponentials c_j z_j^q.
    Returns (relative residual of the least-squares prediction y_q = sum a_i y_{q-i},
    |z| and the frequency arg(z) / 2 pi in [0, 0.5] of the component with the most energy
    over the sequence). Hildebrand, Introduction to Numerical Analysis (1956), 9.4;
    Marple, Digital Spectral Analysis (1987), ch. 11."""
    y = np.diff(x)
    n = y.size
    norm = np.linalg.norm(y[order:])
    if norm == 0.0 or order < 1:
        return 0.0, 1.0, np.nan
    rows = np.column_stack([y[order - i:n - i] for i in range(1, order + 1)])
    b = y[order:]
    a, *_ = np.linalg.lstsq(rows, b, rcond=None)
    resid = float(np.linalg.norm(rows @ a - b) / norm)
    z = np.roots(np.r_[1.0, -a])
    z = z[np.abs(z) > 1e-12]
    if z.size == 0:
        return resid, 0.0, np.nan
    q = np.arange(n)
    powers = z[None, :] ** q[:, None]
    c, *_ = np.linalg.lstsq(powers, y.astype(complex), rcond=None)
    energy = np.abs(c) ** 2 * (np.abs(powers) ** 2).sum(axis=0)
    j = int(np.argmax(energy))
    rho = abs(float(np.angle(z[j]))) / (2.0 * np.pi)
    return resid, float(abs(z[j])), rho


def classify_rows(samples: np.ndarray, dte_range: np.ndarray, fmesh: np.ndarray,
                  ok: np.ndarray, max_period: int) -> tuple[np.ndarray, np.ndarray]:
    """:func:`classify` of every row: (response labels (object array), frequencies)."""
    n = samples.shape[0]
    labels = np.empty(n, dtype=object)
    rho = np.full(n, np.nan)
    for i in range(n):
        labels[i], rho[i] = classify(samples[i], float(dte_range[i]), float(fmesh[i]),
                                     bool(ok[i]), max_period)
    return labels, rho
