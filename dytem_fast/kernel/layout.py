"""The kernel's inputs and outputs by name, defined once: status codes, the parameter
vector, the reduction vector, the Poincare block and the history columns.

Plain Python and numpy (no Numba): the layer above the kernel (packing, metrics,
shooting, sweeps) reads the kernel's arrays through these names, and importing them
compiles nothing. The jitted modules freeze the integer constants at compile time.

* Parameters (``params``, float64[N_PARAMS]): :data:`PARAMS` names each slot.
* Reductions (``red``, float64[N_RED + order sums + Poincare block]): the first N_RED
  slots are the named fixed reductions of :data:`REDUCTIONS`; :func:`reductions` views
  them as a record array (``reductions(red)["max_w"]``); the optional order sums and
  Poincare block follow (``R_ORD0``, ``PC_*``).
* History (``hist``, float64[rows, N_HIST]): :data:`HISTORY` names each column.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

# ---------------------------------------------------------------------- status codes
OK = 0
MAX_STEPS = 1
STEP_UNDERFLOW = 2
NON_FINITE = 3
INTERRUPTED = 4  # the caller set stop[0] (Ctrl-C): the point is unfinished, never a result
#: the ``stop`` argument of callers that never interrupt (nothing ever writes it)
NO_STOP = np.zeros(1, np.int64)
#: attempted steps between two looks at ``stop`` (about 0.1-1 ms of kernel time)
STOP_POLL = 256

# ------------------------------------------------------------ parameter vector layout
P_ID, P_I1, P_I2, P_IL, P_M1, P_M2, P_R1, P_R2 = 0, 1, 2, 3, 4, 5, 6, 7
P_KT1, P_KT2, P_CT1, P_CT2, P_K1, P_K2, P_C1, P_C2 = 8, 9, 10, 11, 12, 13, 14, 15
P_TD, P_TL, P_W0, P_B = 16, 17, 18, 19
P_CM_COEF = 20  # c_m = coef * sqrt(k_m): 2 zeta sqrt(m_e)
P_CM_CONST = 21  # constant c_m (N s/m) when >= 0
P_KBAR, P_CBAR = 22, 23  # approximate method: constant stiffness and damping
P_FMESH = 24  # mesh frequency (Hz): phi = f t
P_METHOD = 25  # 0 STE method, 1 approximate method
P_MODEL = 26  # 0 DYTEM (6 DOF), 1 DYTE (gear pair only), 2 DYTEM, quasi-static bearings
#: reciprocals 1/ID, 1/I1, 1/I2, 1/IL, 1/m1, 1/m2 (the rhs multiplies: no divisions)
P_JD, P_J1, P_J2, P_JL, P_N1, P_N2 = 27, 28, 29, 30, 31, 32
P_QB = 33  # quasi-static bearings: the bearings' compliance in series, 1/k1 + 1/k2 (m/N)
N_PARAMS = 34

METHOD_STE, METHOD_APPROX = 0, 1
MODEL_DYTEM, MODEL_DYTE, MODEL_QSB = 0, 1, 2

# --------------------------------------------------------------- reductions layout
R_MAX_W, R_MIN_W, R_SUM_W = 0, 1, 2
R_SUM_X, R_SUM_X2, R_MAX_X, R_MIN_X, R_X_REF = 3, 4, 5, 6, 7
R_MAX_FB1, R_MAX_FB2, R_MAX_T1, R_MAX_T2 = 8, 9, 10, 11
R_N_SEP, R_N_BACK, R_N = 12, 13, 14
R_MAX_PAIR, R_MAX_S1, R_MAX_S2 = 15, 16, 17
R_PRE_MAX_W, R_PRE_MIN_W, R_PRE_N = 18, 19, 20
R_STEPS, R_REJECTED, R_NFEV, R_MAX_ERR, R_EVENTS, R_SWITCHES = 21, 22, 23, 24, 25, 26
R_T_END = 27
R_Y_END = 28  # 12 entries: the state at the end of the run (shooting, continuation)
N_RED = 40
#: Optional order sums after the fixed reductions (issue 11): a reduction array longer than
#: N_RED holds, for half orders h/2, h = 1 .. (size - N_RED) // 4, the four running sums
#: sum(x cos), sum(x sin), sum(w cos), sum(w sin) over the recording window
#: (output.accumulate_orders); the length of the array is the only switch.
R_ORD0 = N_RED
#: Optional Poincare samples after the order sums (issue 12): a block whose length is a
#: multiple of PC_UNIT, which is larger than the order sums of MAX_ORDERS (8 x 20 = 160), so
#: the length of the array still says everything: order sums (size - R_ORD0) % PC_UNIT,
#: Poincare block the rest (output.sample_poincare). Block layout: [count, 3 spare,
#: PC_VALUES values of sample 0, of sample 1, ...], a ring of (length - PC_HEAD) //
#: PC_VALUES samples.
PC_UNIT = 256
PC_HEAD = 4
PC_VALUES = 4  # DTE (m), its rate (m/s), mesh force (N), pinion shaft torque (N m)

# ------------------------------------------------------------------ history layout
H_TIME, H_POS, H_W, H_TOOTH, H_S1, H_S2, H_DTE = 0, 1, 2, 3, 4, 5, 6
H_Y1, H_Y2, H_FB1, H_FB2, H_T1, H_T2, H_REGIME, H_KM, H_XS = 7, 8, 9, 10, 11, 12, 13, 14, 15
N_HIST = 16


def _named(prefix: str, count: int) -> tuple[str, ...]:
    """The names of slots 0 .. count - 1 of a layout, from this module's constants
    ``<prefix><NAME> = slot`` (lower case, prefix dropped); every slot has exactly one."""
    names = [""] * count
    for key, val in globals().items():
        if key.startswith(prefix) and isinstance(val, int) and 0 <= val < count:
            if names[val]:
                raise AssertionError(f"slot {val} of {prefix}* named twice")
            names[val] = key[len(prefix):].lower()
    return tuple(names)


#: the parameter vector's slots by name (``PARAMS[P_W0] == "w0"``)
PARAMS = _named("P_", N_PARAMS)
#: the history's columns by name (``HISTORY[H_W] == "w"``)
HISTORY = _named("H_", N_HIST)
#: the fixed reductions by name: R_Y_END is the first of 12 slots (the state at the end)
REDUCTIONS = tuple(f"y_end_{i - R_Y_END}" if i >= R_Y_END else n
                   for i, n in enumerate(_named("R_", N_RED)))
#: the record dtype of the fixed reductions: the state at the end is one field of 12
REDUCTION_DTYPE = np.dtype([(n, np.float64) for n in REDUCTIONS[:R_Y_END]]
                           + [("y_end", np.float64, (12,))])


def reductions(red: np.ndarray) -> np.ndarray:
    """The fixed reductions of ``red`` (one point, or rows of points) as a record array
    (a view where ``red`` holds just them, else of a copy of its first N_RED slots):
    ``reductions(red)["steps"]``, ``reductions(red)["y_end"]`` (12 values)."""
    red = np.asarray(red, dtype=np.float64)
    fixed = np.ascontiguousarray(red[..., :N_RED])
    return fixed.view(REDUCTION_DTYPE)[..., 0]


# ------------------------------------------------------------- the block driver's inputs
class GridTables(NamedTuple):
    """The kernel inputs of a grid's points, as the block driver (blocks.py) reads them:
    point i is system variant ``variant[i]`` at mesh frequency ``fmesh[i]``; a variant
    has a parameter row, an initial state and a mesh table; the mesh tables are
    concatenated (``*_all``), table t's samples at ``[tab_off[t], tab_off[t] + tab_n[t])``,
    its breakpoints and engagement curves likewise. Passed to the jitted drivers as one
    tuple (Numba types a NamedTuple by its fields)."""

    variant: np.ndarray  #: (n,) int64: the point's variant
    fmesh: np.ndarray  #: (n,) mesh frequency of the point (Hz)
    vparams: np.ndarray  #: (nv, N_PARAMS) parameter rows (P_FMESH replaced per point)
    vy0s: np.ndarray  #: (nv, 12) initial states
    vtable_id: np.ndarray  #: (nv,) int64: the variant's mesh table
    km_all: np.ndarray  #: mesh stiffness samples of every table (N/m)
    xs_all: np.ndarray  #: loaded static transmission error samples of every table (m)
    tab_off: np.ndarray  #: (nt,) int64: first sample of each table
    tab_n: np.ndarray  #: (nt,) int64: samples of each table
    periods: np.ndarray  #: (nt,) table period (mesh cycles)
    interps: np.ndarray  #: (nt,) int64: 0 linear, 1 previous-sample
    bp_all: np.ndarray  #: breakpoints of every table (mesh cycles)
    bp_off: np.ndarray  #: (nt,) int64: first breakpoint of each table
    bp_n: np.ndarray  #: (nt,) int64: breakpoints of each table
    eng_all: np.ndarray  #: (3, m) load share, pinion and gear root stress per unit load
    eng_off: np.ndarray  #: (nt,) int64: first engagement sample of each table
    eng_n: np.ndarray  #: (nt,) int64: engagement samples of each table
    eps_all: np.ndarray  #: (nt,) contact ratio of each table


class RunControls(NamedTuple):
    """The run settings every point of a block shares (``pack.run_controls`` builds them
    from a Settings): windows, output density, solver and its tolerances, the step cap
    in mesh cycles, the step budget and the discontinuity handling."""

    n_settle: int  #: settling cycles
    n_record: int  #: recording cycles
    ppc: int  #: output points per mesh cycle
    fixed: int  #: 1 fixed-step solver, 0 adaptive
    substeps: int  #: fixed steps per output interval
    rtol: float
    atol: float
    hmax_cycles: float  #: largest step (mesh cycles)
    max_steps: int  #: attempted-step budget of a point
    locate: int  #: 1 locate contact switches inside a step
    use_bp: int  #: 1 end steps on the mesh table's breakpoints
