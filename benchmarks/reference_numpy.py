"""The reference: a straightforward numpy implementation of the paper's law (docs/method.md).

Written from docs/method.md section 6 (M, b, tip kinematics of the 2-DOF arm), section 3 (the
stacked law) and section 4 (eq 9), the way one would write it without passivearm: numpy
arrays per call, ``np.linalg.solve`` and ``np.linalg.det``. The benchmark checks that it
gives passivearm's numbers before timing it.
"""

from __future__ import annotations

import numpy as np


class NumpyPaperArm:
    """The paper's arm: M, b (section 6), tip x, y, J and Jdot qd."""

    def __init__(self, m1=2.0, m2=1.0, L=0.3, D1=2.2, JM=0.24):
        self.m1, self.m2, self.L, self.D1, self.JM = m1, m2, L, D1, JM

    def mass_bias(self, q, qd):
        m1, m2, L, D1, JM = self.m1, self.m2, self.L, self.D1, self.JM
        phid, psid = qd
        c2, s2 = np.cos(q[1]), np.sin(q[1])
        M11 = m1 * L**2 / 3 + 4 / 3 * m2 * L**2 + m2 * L**2 * c2 + JM
        M12 = m2 * L**2 / 3 + 0.5 * m2 * L**2 * c2
        M22 = m2 * L**2 / 3
        b1 = -m2 * L**2 * s2 * phid * psid - 0.5 * m2 * L**2 * s2 * psid**2 + D1 * phid
        b2 = 0.5 * m2 * L**2 * s2 * phid**2
        return np.array([[M11, M12], [M12, M22]]), np.array([b1, b2])

    def tip(self, q, qd):
        L = self.L
        phi, psi = q
        s1, c1 = np.sin(phi), np.cos(phi)
        s12, c12 = np.sin(phi + psi), np.cos(phi + psi)
        p = np.array([L * c1 + L * c12, L * s1 + L * s12])
        J = L * np.array([[-s1 - s12, -s12], [c1 + c12, c12]])
        w1, w12 = qd[0], qd[0] + qd[1]
        jdqd = -L * np.array([c1 * w1**2 + c12 * w12**2, s1 * w1**2 + s12 * w12**2])
        return p, J, jdqd


#: c / L of the tip's y row (docs/method.md section 3, "Its definition": 0.1 of the row's
#: largest norm over passivearm's fixed sample of postures): |J_y|^2 = L^2 ((c1 + c12)^2 +
#: c12^2) is at most 5 L^2, reached at q = 0, which the sample holds. (For x the maximum,
#: at phi = pi/2, psi = 0, is not in the sample: passivearm's c is 0.0621 m there against
#: 0.0671 m; the benchmarks use y. The law's torque does not depend on the row scales.)
ROW_SCALE = 0.1 * np.sqrt(5.0)


def row_scale(arm: NumpyPaperArm, Jrow):
    """s = max(|J_row|, c) of the tip's y row (docs/method.md section 3), vectorised over
    the trailing axes."""
    return np.maximum(np.linalg.norm(Jrow, axis=0), ROW_SCALE * arm.L)


class NumpyController:
    """eq (9) + the stacked law for the paper's arm, controlling tip ``"x"`` or ``"y"``."""

    def __init__(self, arm: NumpyPaperArm, controlled="y", *, target=0.05, omega=10.0):
        self.arm = arm
        self.row = {"x": 0, "y": 1}[controlled]
        self.kp, self.kv, self.ki = 3 * omega**2, 3 * omega, omega**3
        self.target = target
        self.z = 0.0
        self.t_prev = None

    def reset(self):
        self.z, self.t_prev = 0.0, None

    def terms(self, q, qd):
        """(M, b, tip position, J, Jdot qd) of the arm at (q, qd)."""
        M, b = self.arm.mass_bias(q, qd)
        return (M, b, *self.arm.tip(q, qd))

    def step(self, t, q, qd):
        """(tau (1,), mu): reference Step(target), PID, law and measure for one state."""
        M, b, p, J, a = self.terms(q, qd)
        k = self.row
        y, yd = p[k], J[k] @ qd
        e = self.target - y
        if self.t_prev is not None and t > self.t_prev:
            self.z += e * (t - self.t_prev)
        self.t_prev = t
        ydd = self.kv * (0.0 - yd) + self.kp * e + self.ki * self.z
        nm, nj = np.linalg.norm(M[1]), row_scale(self.arm, J[k])
        A = np.array([M[1] / nm, J[k] / nj])
        rhs = np.array([-b[1] / nm, (ydd - a[k]) / nj])
        qdd = np.linalg.solve(A, rhs)
        mu = np.linalg.det(A)
        return np.array([M[0] @ qdd + b[0]]), mu


def measure_grid(arm: NumpyPaperArm, controlled, q1, q2):
    """The measure over a joint grid, vectorised numpy (rows: q2, columns: q1)."""
    PHI, PSI = np.meshgrid(q1, q2)
    L, m2 = arm.L, arm.m2
    Mp = np.stack([m2 * L**2 / 3 + 0.5 * m2 * L**2 * np.cos(PSI),
                   np.full_like(PSI, m2 * L**2 / 3)])
    if controlled == "y":
        Jy = L * np.stack([np.cos(PHI) + np.cos(PHI + PSI), np.cos(PHI + PSI)])
    else:
        Jy = -L * np.stack([np.sin(PHI) + np.sin(PHI + PSI), np.sin(PHI + PSI)])
    det = Mp[0] * Jy[1] - Mp[1] * Jy[0]
    return det / (np.linalg.norm(Mp, axis=0) * row_scale(arm, Jy))


def rk4_rollout(arm: NumpyPaperArm, ctrl: NumpyController, q0, *, duration=3.0, dt=1e-3):
    """Sample-and-hold rollout, numpy RK4 (qdd = M^-1 (tau_full - b)); returns final q."""
    q, qd = np.array(q0, float), np.zeros(2)

    def f(q, qd, tf):
        M, b = arm.mass_bias(q, qd)
        return qd, np.linalg.solve(M, tf - b)

    ctrl.reset()
    for k in range(int(round(duration / dt)) + 1):
        tau, _ = ctrl.step(k * dt, q, qd)
        tf = np.array([tau[0], 0.0])
        k1q, k1v = f(q, qd, tf)
        k2q, k2v = f(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tf)
        k3q, k3v = f(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tf)
        k4q, k4v = f(q + dt * k3q, qd + dt * k3v, tf)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd
