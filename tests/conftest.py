"""Shared fixtures and an *independent* reference implementation of the model.

Everything in :class:`Reference` is written from MODEL.md sections 2-5 and 10 directly,
in plain Python/numpy, without importing the kernel, ``modes.matrices`` or
``pack.params_vector``/``initial_state``: the tests compare the package against it (and
against scipy, analytic results and the paper), never against golden numbers produced by
the package itself. Only the mesh table is shared (``MeshTable.evaluate``), because it
*defines* the excitation both sides integrate.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dytem_fast.mesh.table import MeshTable
from dytem_fast.presets import ozguven1991


# --------------------------------------------------------------------- reference model
class Reference:
    """The 6-DOF (DYTEM) and 1-DOF (DYTE) models of MODEL.md, written out by hand."""

    def __init__(self, system, rpm: float, method: str = "ste", model: str = "dytem"):
        s = system
        self.s = s
        self.table = s.mesh
        self.model = model
        self.method = method
        self.ID, self.I1, self.I2, self.IL = (s.inertia_drive, s.inertia_pinion,
                                              s.inertia_gear, s.inertia_load)
        self.m1, self.m2 = s.mass_pinion, s.mass_gear
        self.R1, self.R2 = s.base_radius_pinion, s.base_radius_gear
        self.kt1, self.kt2 = s.shaft_stiffness_pinion, s.shaft_stiffness_gear
        self.k1, self.k2 = s.bearing_stiffness_pinion, s.bearing_stiffness_gear
        self.c1, self.c2 = s.bearing_damping_pinion, s.bearing_damping_gear
        self.TD = s.drive_torque
        self.W0 = self.TD / self.R1  # MODEL.md section 3
        self.TL = self.TD * self.R2 / self.R1  # equilibrium TD R2 = TL R1
        self.b = s.backlash
        self.zeta = s.mesh_damping_ratio
        # eq. 16
        self.me = self.I1 * self.I2 / (self.I1 * self.R2 ** 2 + self.I2 * self.R1 ** 2)
        # eq. 17-20 (section 4)
        zt = s.shaft_damping_ratio
        ie1 = self.ID * self.I1 / (self.ID + self.I1)
        ie2 = self.IL * self.I2 / (self.IL + self.I2)
        self.ct1 = (2 * zt * math.sqrt(self.kt1 * ie1) if s.shaft_damping_pinion is None
                    else s.shaft_damping_pinion)
        self.ct2 = (2 * zt * math.sqrt(self.kt2 * ie2) if s.shaft_damping_gear is None
                    else s.shaft_damping_gear)
        self.fm = s.teeth_pinion * rpm / 60.0  # mesh frequency (Hz): phi = fm t
        if method == "approximate":
            fine = np.asarray(self.table.evaluate(
                np.linspace(0, self.table.period, 20000, endpoint=False))[0])
            self.kbar = 1.0 / np.mean(1.0 / fine)  # eq. 22: 1 / mean compliance

    #: (phi_lo, phi_hi) or None: clamp the mesh position to one piece of a step table, so
    #: that a solver's stages at the very end of a segment read the segment's own piece
    phi_window = None

    # ---- the mesh (section 3)
    def km_xs(self, t):
        phi = self.fm * t
        if self.phi_window is not None:
            phi = min(max(phi, self.phi_window[0]), self.phi_window[1])
        k, x = self.table.evaluate(phi)
        return float(k), float(x)

    def mesh_forces(self, t, delta, ddelta):
        """(W_drive, W_back) before the switch."""
        k, x = self.km_xs(t)
        if self.method == "approximate":
            k = self.kbar
        c = 2 * self.zeta * math.sqrt(k * self.me)  # eq. 15 / 23
        wd = self.W0 + k * (delta - x) + c * ddelta
        wb = self.W0 + k * (delta - x + self.b) + c * ddelta
        return wd, wb

    @staticmethod
    def switch(wd, wb):
        if wd >= 0:
            return wd, 1
        if wb < 0:
            return wb, 3
        return 0.0, 2

    def delta(self, y):
        if self.model == "dyte":
            return y[0], y[1]
        return (self.R1 * y[2] - self.R2 * y[4] + y[10] - y[8],
                self.R1 * y[3] - self.R2 * y[5] + y[11] - y[9])

    def force(self, t, y):
        """(W, regime, W_drive, W_back) at (t, y)."""
        wd, wb = self.mesh_forces(t, *self.delta(y))
        w, reg = self.switch(wd, wb)
        return w, reg, wd, wb

    def rhs(self, t, y):
        w = self.force(t, y)[0]
        if self.model == "dyte":
            # section 10: m_e x'' + W = W0, state (x, x')
            return np.array([y[1], (self.W0 - w) / self.me])
        thD, dthD, th1, dth1, th2, dth2, thL, dthL, y1, dy1, y2, dy2 = y
        tw1 = self.kt1 * (thD - th1) + self.ct1 * (dthD - dth1)
        tw2 = self.kt2 * (th2 - thL) + self.ct2 * (dth2 - dthL)
        return np.array([
            dthD, (self.TD - tw1) / self.ID,  # eq. 1
            dth1, (tw1 - w * self.R1) / self.I1,  # eq. 2
            dth2, (w * self.R2 - tw2) / self.I2,  # eq. 3
            dthL, (tw2 - self.TL) / self.IL,  # eq. 4
            dy1, (w - self.c1 * dy1 - self.k1 * y1) / self.m1,  # eq. 5
            dy2, (-w - self.c2 * dy2 - self.k2 * y2) / self.m2,  # eq. 6
        ])

    def initial_state(self):
        """MODEL.md section 5, 'steady': static deflections, zero velocities, theta2 = 0,
        delta = x_s(0)."""
        xs0 = self.km_xs(0.0)[1]
        if self.model == "dyte":
            return np.array([xs0, 0.0])
        y = np.zeros(12)
        y1 = self.W0 / self.k1
        y2 = -self.W0 / self.k2
        th2 = 0.0
        # delta = R1 th1 - R2 th2 + y2 - y1 = xs0
        th1 = (xs0 + self.R2 * th2 + y1 - y2) / self.R1
        y[0] = th1 + self.TD / self.kt1
        y[2] = th1
        y[4] = th2
        y[6] = th2 - self.TL / self.kt2
        y[8] = y1
        y[10] = y2
        return y

    def outputs(self, t, y):
        """(mesh force, DTE, pinion bearing force, regime) as in MODEL.md section 7."""
        w, reg, _, _ = self.force(t, y)
        if self.model == "dyte":
            return w, y[0], w, reg
        return w, self.R1 * y[2] - self.R2 * y[4], self.k1 * y[8] + self.c1 * y[9], reg

    # ---- linearised matrices, written row by row from eq. 1-6 (q = thD, th1, th2, thL, y1, y2)
    def matrices(self, k):
        """(M, K, C) of the linear contact regime with constant mesh stiffness k, and the
        gradient g of delta (W enters the equations as -W g)."""
        R1, R2 = self.R1, self.R2
        c = 2 * self.zeta * math.sqrt(k * self.me)
        M = np.diag([self.ID, self.I1, self.I2, self.IL, self.m1, self.m2])
        g = np.array([0.0, R1, -R2, 0.0, -1.0, 1.0])
        K = np.zeros((6, 6))
        C = np.zeros((6, 6))
        for mat, s1, s2, b1, b2, cm in ((K, self.kt1, self.kt2, self.k1, self.k2, k),
                                        (C, self.ct1, self.ct2, self.c1, self.c2, c)):
            mat[0, 0] += s1; mat[0, 1] -= s1  # eq. 1
            mat[1, 1] += s1; mat[1, 0] -= s1  # eq. 2 (shaft)
            mat[2, 2] += s2; mat[2, 3] -= s2  # eq. 3 (shaft)
            mat[3, 3] += s2; mat[3, 2] -= s2  # eq. 4
            mat[4, 4] += b1  # eq. 5 (bearing)
            mat[5, 5] += b2  # eq. 6 (bearing)
            # mesh: eq. 2 has +R1 W, eq. 3 -R2 W, eq. 5 -W, eq. 6 +W on the left side
            mat[1, :] += R1 * cm * g
            mat[2, :] -= R2 * cm * g
            mat[4, :] -= cm * g
            mat[5, :] += cm * g
        return M, K, C, g


@pytest.fixture(scope="session")
def Ref():
    return Reference


# ------------------------------------------------------------------------ systems
@pytest.fixture(scope="session")
def presets():
    """The paper's systems A-E (Table 2)."""
    return {k: ozguven1991(k) for k in "ABCDE"}


@pytest.fixture(scope="session")
def linear_c(presets):
    """System C with constant mesh stiffness (the paper's mean) and a small harmonic STE
    of amplitude 0.02 W0/k: the response stays in contact (linear) at every speed tested.

    The shaft damping ratio is raised from 0.005 to 0.2 so that the free vibration of the
    shaft modes (907 and 2179 rad/s) excited by the start decays in tens of mesh cycles
    instead of thousands; the analytic response uses the same damping, so the comparison
    is as strict as with the paper's value.
    """
    s = presets["C"]
    k = s.mesh.mean_stiffness
    w0 = s.static_load
    mesh = MeshTable.sinusoid(k, w0, stiffness_amplitude=0.0, te_amplitude=0.02 * w0 / k,
                              samples=512)
    return s.replace(mesh=mesh, shaft_damping_ratio=0.2)


# ------------------------------------------------------------ an asymmetric drive
def asymmetric_drive(**changes):
    """A reduction drive in which every pinion/gear pair of quantities differs (issue 16):
    z 25/38 (module 4 mm, face 15 mm, 20 deg: base radii R2 = 1.52 R1), distinct
    inertias (ID, I1, I2, IL), masses, bearing stiffnesses and dampings, shaft
    stiffnesses; the load torque TL = TD R2/R1 derived (so TL != TD), the mesh damping
    ratio left at its default, the mesh from the pair's geometry (pinion and gear root
    stresses differ). The presets are all symmetric (R1 = R2, I1 = I2 = IL, m1 = m2,
    k1 = k2, TL = TD), where a pinion/gear swap is invisible."""
    from dytem_fast.mesh.geometry import GearPair
    from dytem_fast.system import GearSystem

    pair = GearPair(z1=25, z2=38, module=4e-3, face_width=15e-3)
    r1 = 0.5 * 25 * 4e-3 * math.cos(math.radians(20.0))
    r2 = 0.5 * 38 * 4e-3 * math.cos(math.radians(20.0))
    td = 107.9
    fields = dict(inertia_drive=0.0058, inertia_pinion=0.00115, inertia_gear=0.0061,
                  inertia_load=0.021, mass_pinion=0.94, mass_gear=2.1,
                  base_radius_pinion=r1, base_radius_gear=r2, teeth_pinion=25, teeth_gear=38,
                  shaft_stiffness_pinion=1900.0, shaft_stiffness_gear=5200.0,
                  bearing_stiffness_pinion=2.6e9, bearing_stiffness_gear=1.5e9,
                  bearing_damping_pinion=8800.0, bearing_damping_gear=4700.0,
                  drive_torque=td, mesh=MeshTable.from_geometry(pair, td / r1),
                  backlash=1e-4, name="asymmetric")
    fields.update(changes)
    return GearSystem(**fields)


@pytest.fixture(scope="session")
def asymmetric():
    return asymmetric_drive()
