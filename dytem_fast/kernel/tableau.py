"""The Dormand-Prince RK5(4)7M tableau, its error weights and its dense output.

Sources:
* J. R. Dormand and P. J. Prince, "A family of embedded Runge-Kutta formulae",
  J. Comput. Appl. Math. 6 (1980) 19-26 (coefficients A, B, C; the 5th-order solution is
  propagated, local extrapolation, FSAL: the 7th stage is f at the new point).
* L. F. Shampine, "Some practical Runge-Kutta formulas", Math. Comp. 46 (1986) 135-150
  (the free 4th-order continuous extension, written as the polynomial matrix P below,
  the same numbers as scipy.integrate's RK45.P and Hairer's DOPRI5 CONTD5).

The error weights E are b(5th order) - b(4th order) (Hairer's sign; scipy stores -E).
Constants are plain Python floats so that Numba freezes them into the kernel.
"""

from __future__ import annotations

import numpy as np

C = (0.0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1.0, 1.0)

A = (
    (),
    (1 / 5,),
    (3 / 40, 9 / 40),
    (44 / 45, -56 / 15, 32 / 9),
    (19372 / 6561, -25360 / 2187, 64448 / 6561, -212 / 729),
    (9017 / 3168, -355 / 33, 46732 / 5247, 49 / 176, -5103 / 18656),
    (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84),
)

B = (35 / 384, 0.0, 500 / 1113, 125 / 192, -2187 / 6784, 11 / 84, 0.0)

#: b - b_hat (5th minus 4th order): 71/57600, 0, -71/16695, 71/1920, -17253/339200, 22/525, -1/40
E = (71 / 57600, 0.0, -71 / 16695, 71 / 1920, -17253 / 339200, 22 / 525, -1 / 40)

#: Dense output: y(t + theta h) = y + h * sum_s K_s * sum_q P[s][q] theta^(q+1)
P = (
    (1.0, -8048581381 / 2820520608, 8663915743 / 2820520608, -12715105075 / 11282082432),
    (0.0, 0.0, 0.0, 0.0),
    (0.0, 131558114200 / 32700410799, -68118460800 / 10900136933, 87487479700 / 32700410799),
    (0.0, -1754552775 / 470086768, 14199869525 / 1410260304, -10690763975 / 1880347072),
    (0.0, 127303824393 / 49829197408, -318862633887 / 49829197408, 701980252875 / 199316789632),
    (0.0, -282668133 / 205662961, 2019193451 / 616988883, -1453857185 / 822651844),
    (0.0, 40617522 / 29380423, -110615467 / 29380423, 69997945 / 29380423),
)

ORDER = 5
ERROR_ORDER = 4


def as_arrays() -> dict[str, np.ndarray]:
    """The tableau as numpy arrays (A padded to 7 x 7), for tests and documentation."""
    a = np.zeros((7, 7))
    for i, row in enumerate(A):
        a[i, : len(row)] = row
    return {"A": a, "B": np.array(B), "C": np.array(C), "E": np.array(E), "P": np.array(P)}


def check() -> None:
    """Consistency: rows of A sum to C, B sums to 1, E sums to 0, FSAL (A[6] = B), the
    dense output reproduces the step's end (sum_q P[s][q] = B[s]) and is 0 at theta = 0."""
    t = as_arrays()
    assert np.allclose(t["A"].sum(axis=1), t["C"], atol=1e-15)
    assert abs(t["B"].sum() - 1.0) < 1e-15
    assert abs(t["E"].sum()) < 1e-15
    assert np.allclose(t["A"][6, :6], t["B"][:6], atol=0)
    assert np.allclose(t["P"].sum(axis=1), t["B"], atol=1e-14)
