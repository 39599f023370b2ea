"""The mutants of tests/mutation/run.py: plausible one-line bugs, each a (file, exact
original snippet, replacement, description) and the checks that should kill it.

The original snippet must occur exactly once in its file; when the code moves on and a
snippet no longer matches, the runner stops with an error naming the mutant (update the
snippet, never drop the mutant silently). Mutants are kept in stable code (the model's
derived values, modes, kernel boundary, reductions, settle window, enclosure, step
control, content hash, config guards); kernel mutants are few, since each recompiles the
whole kernel module (about 20-40 s).

``checks``: pytest arguments (files or node ids, run from the repository root), or a
command (``cmd``) for what only a benchmark measures; ``env``: extra environment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

ASYM = "tests/test_asymmetric.py"
BOOK = "tests/test_bookkeeping.py"
ENC = "tests/test_enclosure.py"
HASH = "tests/test_content_hash.py"
GUARD = "tests/test_guards.py"
PHYS = "tests/test_physics.py"
SYSTEM = "tests/test_system.py"
SCIPY = "tests/test_scipy_agreement.py"
COST = ["python", "benchmarks/run.py", "--quick", "--only", "cost"]


@dataclass(frozen=True)
class Mutant:
    id: str
    file: str
    original: str
    replacement: str
    description: str
    checks: tuple = ()
    cmd: tuple = ()
    env: dict = field(default_factory=dict)


MUTANTS = [
    # ------------------------------------------------------------ system.py: derived values
    Mutant("me-radii-swapped", "dytem_fast/system.py",
           "return i1 * i2 / (i1 * r2 * r2 + i2 * r1 * r1)",
           "return i1 * i2 / (i1 * r1 * r1 + i2 * r2 * r2)",
           "equivalent mesh mass m_e with R1 and R2 exchanged", (ASYM,)),
    Mutant("tl-ratio-inverted", "dytem_fast/system.py",
           "return self.drive_torque * self.base_radius_gear / self.base_radius_pinion",
           "return self.drive_torque * self.base_radius_pinion / self.base_radius_gear",
           "load torque TL = TD R1/R2 instead of TD R2/R1", (ASYM,)),
    Mutant("w0-gear-radius", "dytem_fast/system.py",
           "return self.drive_torque / self.base_radius_pinion",
           "return self.drive_torque / self.base_radius_gear",
           "static mesh load W0 = TD/R2", (ASYM,)),
    Mutant("ie2-drive-inertia", "dytem_fast/system.py",
           "ie2 = self.inertia_load * self.inertia_gear / (self.inertia_load + self.inertia_gear)",
           "ie2 = self.inertia_drive * self.inertia_gear / (self.inertia_drive + self.inertia_gear)",
           "gear shaft damping from the drive inertia instead of the load inertia", (ASYM,)),
    Mutant("default-mesh-damping", "dytem_fast/system.py",
           "mesh_damping_ratio: float = 0.1  # zeta (-)",
           "mesh_damping_ratio: float = 0.05  # zeta (-)",
           "default mesh damping ratio 0.05 instead of the paper's 0.10", (ASYM, GUARD)),
    Mutant("default-shaft-damping", "dytem_fast/system.py",
           "shaft_damping_ratio: float = 0.005  # zeta_t (-)",
           "shaft_damping_ratio: float = 0.05  # zeta_t (-)",
           "default shaft damping ratio 0.05 instead of 0.005", (GUARD,)),
    Mutant("fmesh-gear-teeth", "dytem_fast/system.py",
           "return self.teeth_pinion * rpm / 60.0",
           "return self.teeth_gear * rpm / 60.0",
           "mesh frequency from the gear's teeth (simulate path)", (ASYM,)),
    Mutant("tl-check-loose", "dytem_fast/system.py",
           "if abs(lhs - rhs) > 1e-9 * max(abs(lhs), abs(rhs)):",
           "if abs(lhs - rhs) > 1e-3 * max(abs(lhs), abs(rhs)):",
           "torque-balance guard on a given TL loosened to 1e-3", (HASH, SYSTEM)),
    # ------------------------------------------------------------------------ modes.py
    Mutant("modes-g-r1-for-r2", "dytem_fast/modes.py",
           "g = np.array([0, s.base_radius_pinion, -s.base_radius_gear, 0, -1.0, 1.0])",
           "g = np.array([0, s.base_radius_pinion, -s.base_radius_pinion, 0, -1.0, 1.0])",
           "mode matrices with R1 where R2 belongs", (ASYM,)),
    Mutant("modes-k2-for-k1", "dytem_fast/modes.py",
           "+ s.bearing_stiffness_pinion * np.outer(e5, e5) + s.bearing_stiffness_gear * np.outer(e6, e6)\n         + km",
           "+ s.bearing_stiffness_pinion * np.outer(e5, e5) + s.bearing_stiffness_pinion * np.outer(e6, e6)\n         + km",
           "stiffness matrix with the pinion bearing on both sides", (ASYM,)),
    Mutant("modes-cm-factor", "dytem_fast/modes.py",
           "cm = s.mesh_damping if s.mesh_damping is not None else 2 * s.mesh_damping_ratio",
           "cm = s.mesh_damping if s.mesh_damping is not None else 1 * s.mesh_damping_ratio",
           "damping matrix: mesh damping without the factor 2 of 2 zeta sqrt(k m_e)", (ASYM, PHYS)),
    # ------------------------------------------------------------- kernel/pack.py: boundary
    Mutant("pack-tl-equals-td", "dytem_fast/kernel/pack.py",
           "p[L.P_TD], p[L.P_TL] = s.drive_torque, s.load_torque_value",
           "p[L.P_TD], p[L.P_TL] = s.drive_torque, s.drive_torque",
           "kernel load torque TL = TD (true only for a 1:1 pair)", (ASYM,)),
    Mutant("pack-cm-coef", "dytem_fast/kernel/pack.py",
           "p[L.P_CM_COEF] = 2.0 * s.mesh_damping_ratio * math.sqrt(me)",
           "p[L.P_CM_COEF] = 2.0 * s.mesh_damping_ratio * math.sqrt(me) * 1.01",
           "mesh damping coefficient 1 % high", (ASYM,)),
    Mutant("pack-cbar-mean-k", "dytem_fast/kernel/pack.py",
           "2.0 * s.mesh_damping_ratio * math.sqrt(me * kbar)",
           "2.0 * s.mesh_damping_ratio * math.sqrt(me * s.mesh.mean_stiffness)",
           "approximate method's damping from the mean stiffness, not 1/mean(1/k)", (ASYM,)),
    Mutant("pack-y2-pinion-bearing", "dytem_fast/kernel/pack.py",
           "y2 = -w0 / s.bearing_stiffness_gear",
           "y2 = -w0 / s.bearing_stiffness_pinion",
           "initial gear bearing deflection from the pinion bearing", (ASYM,)),
    Mutant("pack-load-shaft", "dytem_fast/kernel/pack.py",
           "y[6] = th2 - s.load_torque_value / s.shaft_stiffness_gear",
           "y[6] = th2 - s.load_torque_value / s.shaft_stiffness_pinion",
           "initial load-shaft twist from the pinion shaft", (ASYM,)),
    Mutant("pack-th1-over-r2", "dytem_fast/kernel/pack.py",
           "th1 = (xs0 + y1 - y2 + s.base_radius_gear * th2) / s.base_radius_pinion",
           "th1 = (xs0 + y1 - y2 + s.base_radius_gear * th2) / s.base_radius_gear",
           "initial pinion angle divided by R2", (ASYM,)),
    Mutant("settled-tolerance", "dytem_fast/options.py",
           "SETTLED_TOLERANCE = 0.01  # of W0",
           "SETTLED_TOLERANCE = 0.03  # of W0",
           "settled threshold 3 % of W0 instead of 1 %", (BOOK,)),
    Mutant("settle-change-max-only", "dytem_fast/kernel/pack.py",
           "change = np.maximum(np.abs(red[:, L.R_MAX_W] - red[:, L.R_PRE_MAX_W]),\n"
           "                            np.abs(red[:, L.R_MIN_W] - red[:, L.R_PRE_MIN_W])) / w0",
           "change = np.maximum(np.abs(red[:, L.R_MAX_W] - red[:, L.R_PRE_MAX_W]),\n"
           "                            0.0 * np.abs(red[:, L.R_MIN_W] - red[:, L.R_PRE_MIN_W])) / w0",
           "settle_change from the maxima only (the minimum of a separating run ignored)", (BOOK,)),
    Mutant("separation-counts-backside", "dytem_fast/kernel/pack.py",
           '"separation_fraction": red[:, L.R_N_SEP] / n,',
           '"separation_fraction": (red[:, L.R_N_SEP] + red[:, L.R_N_BACK]) / n,',
           "separation fraction counting back-side contact too", (BOOK,)),
    Mutant("dte-rms-no-mean", "dytem_fast/kernel/pack.py",
           "var = np.maximum(red[:, L.R_SUM_X2] / n - mean_x ** 2, 0.0)",
           "var = np.maximum(red[:, L.R_SUM_X2] / n, 0.0)",
           "DTE RMS about the first sample instead of the mean", (BOOK,)),
    Mutant("settled-failed-point", "dytem_fast/kernel/pack.py",
           "settled = (red[:, L.R_PRE_N] > 0) & (change <= SETTLED_TOLERANCE) & ok",
           "settled = (red[:, L.R_PRE_N] > 0) & (change <= SETTLED_TOLERANCE)",
           "a failed point can be flagged settled", (BOOK, "tests/test_sweep.py")),
    Mutant("static-maxima-last-pair", "dytem_fast/kernel/pack.py",
           "for q in range(int(math.ceil(mesh.contact_ratio)) + 1):",
           "for q in range(int(math.ceil(mesh.contact_ratio))):",
           "static maxima miss the last pair in contact (dynamic factors of a system at rest != 1)",
           (ASYM, PHYS)),
    # ------------------------------------------------------------ kernel/ (few)
    Mutant("controller-exponent", "dytem_fast/kernel/step.py",
           "EXPO1 = 0.2 - 0.75 * BETA",
           "EXPO1 = 0.25 - 0.75 * BETA",
           "step-controller exponent 0.25 - 0.75 beta (metrics within 2e-6, work up)", cmd=tuple(COST)),
    Mutant("comparison-window-start", "dytem_fast/kernel/driver.py",
           "n_pre0 = max(0, n_settle - n_record) * ppc",
           "n_pre0 = 0",
           "settle comparison window from the first output point instead of its own start", (BOOK,)),
    Mutant("enclosure-damping-ends", "dytem_fast/kernel/events.py",
           "c_lo = p[P_CM_COEF] * math.sqrt(k_lo)\n        c_hi = p[P_CM_COEF] * math.sqrt(k_hi)",
           "c_lo = p[P_CM_COEF] * math.sqrt(k_hi)\n        c_hi = p[P_CM_COEF] * math.sqrt(k_lo)",
           "free-flight enclosure: damping range from the wrong ends of the stiffness range", (ENC,)),
    Mutant("enclosure-stiffness-ends", "dytem_fast/kernel/events.py",
           "wd_hi = w0 + g_hi * (k_hi if g_hi > 0.0 else k_lo)",
           "wd_hi = w0 + g_hi * (k_lo if g_hi > 0.0 else k_hi)",
           "free-flight enclosure: W_drive bound from the wrong end of the stiffness range", (ENC,)),
    Mutant("record-window-bound", "dytem_fast/kernel/output.py",
           "if r < hist.shape[0]:",
           "if r <= hist.shape[0]:",
           "history row written one past the end (without a history: into a 0-row array)",
           (BOOK, ASYM), env={"DYTEM_BOUNDSCHECK": "1"}),
    Mutant("switch-count-first-point", "dytem_fast/kernel/output.py",
           "if red[R_N] > 0.0 and reg != prev_reg:",
           "if reg != prev_reg:",
           "regime switches counted against the point before the window", (BOOK,)),
    # ---------------------------------------------------------------------- sweeper.py
    Mutant("sweep-fmesh-gear-teeth", "dytem_fast/sweeper.py",
           "f = sys_.teeth_pinion * rpm_arr / 60.0",
           "f = sys_.teeth_gear * rpm_arr / 60.0",
           "sweep mesh frequency from the gear's teeth", (ASYM,)),
    # --------------------------------------------------------------- storage/parts.py
    Mutant("hash-without-settings", "dytem_fast/storage/parts.py",
           "h.update(json.dumps(hashed_settings(grid.settings), sort_keys=True, default=str).encode())",
           "pass",
           "run settings left out of the content hash (a code-built sweep resumes on stale parts)",
           (HASH,)),
    Mutant("hash-without-tables", "dytem_fast/storage/parts.py",
           "grid.vstatic, grid.vomega, *grid.tables):",
           "grid.vstatic, grid.vomega):",
           "mesh tables left out of the content hash", (HASH,)),
    Mutant("hash-without-labels", "dytem_fast/storage/parts.py",
           "h.update(pd.util.hash_pandas_object(grid.labels, index=False).to_numpy().tobytes())",
           "pass",
           "row labels (system names, varied values) left out of the content hash", (HASH,)),
    # ----------------------------------------------------------------------- config.py
    Mutant("linear-spacing-from-zero", "dytem_fast/config.py",
           "return list(np.linspace(start, stop, num))",
           "return list(start + np.arange(num) * (stop / max(num - 1, 1)))",
           "linear spacing with the step from stop instead of stop - start (right from 0 only)",
           (GUARD,)),
    Mutant("step-range-drops-stop", "dytem_fast/config.py",
           "count = math.floor((stop - start) / step + 1e-9) + 1",
           "count = math.floor((stop - start) / step - 1e-9) + 1",
           "step ranges lose the stop value to round-off", (GUARD,)),
    Mutant("log-spacing-linear", "dytem_fast/config.py",
           "return list(np.geomspace(start, stop, num))",
           "return list(np.linspace(start, stop, num))",
           "log spacing computed linearly", (GUARD,)),
]
