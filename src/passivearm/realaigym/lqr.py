"""LQR for the benchmark's arm from passivearm's symbolic model (CasADi).

    x_{k+1} = Phi(x_k, u_k)     Phi: one (or ``steps``) classical RK4 step(s) of dt = 2 ms of
                                 qdd = M(q_pa)^-1 (S^T u - b(q_pa, qd)),  q_pa = (q1 - pi/2, q2)

with M, b of :func:`passivearm.model.symbolic.symbolic_arm` on :func:`plant_arm` (the same
plant as :mod:`passivearm.realaigym.plant`) and u (scalar, N m) the driven joint's torque:
the generic map and AD Jacobians of :mod:`passivearm.model.symbolic.linearise` (any arm),
shifted to the benchmark's angles, and the discrete LQR of :mod:`passivearm.control.lqr`.
Linearised at (x*, u*): A = dPhi/dx (4, 4), B = dPhi/du (4, 1); the discrete LQR gain

    P = A^T P A - A^T P B (R + B^T P B)^-1 B^T P A + Q,   K = (R + B^T P B)^-1 B^T P A  (1, 4)

and the controller u = clip(u* - K (x - x*), +-limit) with the angles of x - x* wrapped to
[-pi, pi).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.realaigym.plant import DT, GOAL, Parameters, plant_arm


def _shift() -> np.ndarray:
    """x_bench - x_pa (4,): the shoulder's zero hangs down in the benchmark, lies along +x in
    passivearm's planar model (q_pa1 = q1 - pi/2)."""
    return np.array([math.pi / 2, 0.0, 0.0, 0.0])


def discrete_map(params: Parameters | None = None, *, dt: float = DT, steps: int = 1):
    """casadi.Function (x (4,), u (1,)) -> x_next (4,): ``steps`` RK4 steps of ``dt`` with u
    held (module doc): the generic map of
    :meth:`passivearm.model.symbolic.linearise.ArmDynamics.discrete` on :func:`plant_arm`
    (driven joint the one motor, the other passive), in the benchmark's angles, SX."""
    import casadi as ca

    from passivearm.model.symbolic.linearise import arm_dynamics

    p = params or Parameters()
    phi = arm_dynamics(plant_arm(p)).discrete(steps * dt, steps)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    off = ca.DM(_shift())
    xn = phi(x - off, u) + off
    return ca.Function("rk4_map", [x, u], [xn], ["x", "u"], ["x_next"])


def linearisation(params: Parameters | None = None, *, dt: float = DT):
    """casadi.Function (x, u) -> (A (4, 4), B (4, 1)) of one RK4 step (module doc), by AD."""
    import casadi as ca

    F = discrete_map(params, dt=dt)
    x = ca.SX.sym("x", 4)
    u = ca.SX.sym("u", 1)
    xn = F(x, u)
    return ca.Function("AB", [x, u], [ca.jacobian(xn, x), ca.jacobian(xn, u)])


def dlqr(A, B, Q, R):
    """(K (m, n), P (n, n)) of the discrete LQR (module doc):
    :func:`passivearm.control.lqr.dlqr`."""
    from passivearm.control.lqr import dlqr as _dlqr

    return _dlqr(A, B, Q, R)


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
