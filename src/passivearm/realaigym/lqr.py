"""LQR for the benchmark's arm from passivearm's symbolic model (CasADi).

    x_{k+1} = Phi(x_k, u_k)     Phi: one (or ``steps``) classical RK4 step(s) of dt = 2 ms of
                                 qdd = M(q_pa)^-1 (S^T u - b(q_pa, qd)),  q_pa = (q1 - pi/2, q2)

with M, b of :func:`passivearm.model.symbolic.symbolic_arm` on :func:`plant_arm` (the same
plant as :mod:`passivearm.realaigym.plant`) and u (scalar, N m) the driven joint's torque.
Linearised at (x*, u*): A = dPhi/dx (4, 4), B = dPhi/du (4, 1); the discrete LQR gain

    P = A^T P A - A^T P B (R + B^T P B)^-1 B^T P A + Q,   K = (R + B^T P B)^-1 B^T P A  (1, 4)

and the controller u = clip(u* - K (x - x*), +-limit) with the angles of x - x* wrapped to
[-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.realaigym.plant import DT, GOAL, Parameters, plant_arm


def discrete_map(params: Parameters | None = None, *, dt: float = DT, steps: int = 1):
    """casadi.Function (x (4,), u (1,)) -> x_next (4,): ``steps`` RK4 steps of ``dt`` with u
    held, built from the symbolic model (module doc), SX throughout."""
    import casadi as ca

    from passivearm.model.symbolic import symbolic_arm

    p = params or Parameters()
    sa = symbolic_arm(plant_arm(p))
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    q_pa = ca.vertcat(x[0] - math.pi / 2, x[1])
    M = ca.substitute(sa.M, ca.vertcat(sa.q, sa.qd), ca.vertcat(q_pa, x[2:4]))
    b = ca.substitute(sa.b, ca.vertcat(sa.q, sa.qd), ca.vertcat(q_pa, x[2:4]))
    tau = ca.vertcat(u, 0) if p.actuated == 0 else ca.vertcat(0, u)
    det = M[0, 0] * M[1, 1] - M[0, 1] * M[1, 0]
    r = tau - b
    qdd = ca.vertcat(M[1, 1] * r[0] - M[0, 1] * r[1], M[0, 0] * r[1] - M[1, 0] * r[0]) / det
    f = ca.Function("f", [x, u], [ca.vertcat(x[2:4], qdd)])
    xn = x
    for _ in range(steps):
        k1 = f(xn, u)
        k2 = f(xn + 0.5 * dt * k1, u)
        k3 = f(xn + 0.5 * dt * k2, u)
        k4 = f(xn + dt * k3, u)
        xn = xn + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("rk4_map", [x, u], [xn], ["x", "u"], ["x_next"])


def linearisation(params: Parameters | None = None, *, dt: float = DT):
    """casadi.Function (x, u) -> (A (4, 4), B (4, 1)) of one RK4 step (module doc)."""
    import casadi as ca

    F = discrete_map(params, dt=dt)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    xn = F(x, u)
    return ca.Function("AB", [x, u], [ca.jacobian(xn, x), ca.jacobian(xn, u)])


def dlqr(A, B, Q, R):
    """(K (m, n), P (n, n)) of the discrete LQR (module doc)."""
    from scipy.linalg import solve_discrete_are

    P = solve_discrete_are(A, B, Q, R)
    K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
    return K, P


def wrap_error(x, x_ref) -> np.ndarray:
    """x - x_ref (4,) with both angle differences wrapped to [-pi, pi)."""
    e = np.asarray(x, dtype=float) - x_ref
    e[:2] = (e[:2] + math.pi) % (2 * math.pi) - math.pi
    return e


#: default weights of the balancing LQR (state rad, rad/s; torque N m)
Q_TOP = np.diag([10.0, 10.0, 0.4, 0.4])
R_TOP = np.array([[2.0]])


class LQRController:
    """Balance at the top (pi, 0, 0, 0) with the discrete LQR of the 2 ms RK4 map
    (module doc): u = clip(-K wrap(x - x_goal), +-limit) on the driven joint, N m."""

    def __init__(self, params: Parameters | None = None, *, Q=Q_TOP, R=R_TOP):
        self.params = params or Parameters()
        A, B = (np.array(m) for m in linearisation(self.params)(GOAL, 0.0))
        self.A, self.B = A, B
        self.K, self.P = dlqr(A, B, np.asarray(Q, float), np.asarray(R, float))

    def reset(self) -> None:
        """No memory: nothing to reset."""

    def __call__(self, x, t) -> np.ndarray:
        p = self.params
        u = np.zeros(2)
        u[p.actuated] = np.clip(-(self.K @ wrap_error(x, GOAL))[0], -p.torque_limit,
                                p.torque_limit)
        return u
