"""Energy-pumping swing-up through the coupling law, with the top LQR (controller
``coupling_energy``).

Pumping: the driven joint's angle q_a is the controlled coordinate (y = q_a, J_y = e_a, the
coupling law's stacked form on passivearm's own M, b of :func:`plant_arm`)::

    acrobot  (q_a = q2):  q2_d  = alpha atan(qd1)                       (Spong's reference)
                          yddot = kp (q2_d - q2) - kd qd2
    pendubot (q_a = q1):  yddot = ke (E_top - E) qd1 - kp w(q1 - pi) ... (energy error term)

with E = T + V of :class:`~passivearm.model.PlanarArm` (J), E_top its value at the top at rest,
and the torque tau = M_a qdd + b_a of :func:`passivearm.control.law.coupling_law` (policy
``"saturate"``), clipped to +-6 N m.

Switching: the top LQR (:class:`~passivearm.realaigym.lqr.LQRController`) takes over where its
cost-to-go e^T P e (e the wrapped error to (pi, 0, 0, 0)) is below ``enter`` and hands back
to pumping where it exceeds ``leave`` (> enter: hysteresis).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.realaigym.lqr import LQRController, wrap_error
from passivearm.realaigym.plant import GOAL, Parameters, plant_arm, to_arm_angles


class EnergyPumpingController:
    """Swing-up by energy pumping through the coupling law, balance by the top LQR (module
    doc). ``__call__(x (4,) rad, rad/s, t s) -> u (2,) N m``."""

    def __init__(self, params: Parameters | None = None, *, alpha: float | None = None,
                 kp: float | None = None, kd: float | None = None, ke: float | None = None,
                 kick: float = 0.3, enter: float = 30.0, leave: float = 60.0):
        from passivearm.control.law import SingularityPolicy

        p = self.params = params or Parameters()
        self.arm = plant_arm(p)
        self.lqr = LQRController(p)
        acro = p.system == "acrobot"
        self.alpha = (1.2 if acro else 0.0) if alpha is None else alpha
        self.kp = (60.0 if acro else 30.0) if kp is None else kp
        self.kd = (8.0 if acro else 8.0) if kd is None else kd
        self.ke = (0.1 if acro else 60.0) if ke is None else ke
        self.kick, self.enter, self.leave = kick, enter, leave
        self.e_top = self._energy(GOAL)
        self._policy = SingularityPolicy("saturate")
        self.balancing = False

    def _energy(self, x) -> float:
        q, qd = to_arm_angles(x), np.asarray(x[2:4], float)
        return float(self.arm.kinetic_energy(q, qd) + self.arm.potential_energy(q))

    def reset(self) -> None:
        """Start in the pumping mode."""
        self.balancing = False

    def cost_to_go(self, x) -> float:
        """e^T P e of the top LQR, e = wrap(x - (pi, 0, 0, 0))."""
        e = wrap_error(x, GOAL)
        return float(e @ self.lqr.P @ e)

    def pump_acceleration(self, x) -> float:
        """ydd (rad/s^2) of the driven joint (module doc)."""
        q1, q2, v1, v2 = x
        if self.params.system == "acrobot":
            gap = math.tanh(self.ke * (self.e_top - self._energy(x)))
            q2d = gap * (self.alpha * math.atan(v1) + self.kick)
            return self.kp * (q2d - q2) - self.kd * v2
        gap = math.tanh(self.ke * (self.e_top - self._energy(x)))
        q1d = math.pi + self.alpha * gap * math.atan(v1 + v2)
        w = (q1 - q1d + math.pi) % (2 * math.pi) - math.pi
        return -self.kp * w - self.kd * v1

    def __call__(self, x, t) -> np.ndarray:
        from passivearm.control.law import coupling_law

        x = np.asarray(x, float)
        J = self.cost_to_go(x)
        if self.balancing and J > self.leave:
            self.balancing = False
        elif not self.balancing and J < self.enter:
            self.balancing = True
        if self.balancing:
            return self.lqr(x, t)
        p = self.params
        a = p.actuated
        M, b = self.arm.mass_and_bias(to_arm_angles(x), x[2:4])
        Jy = np.zeros((1, 2))
        Jy[0, a] = 1.0
        out = coupling_law(M, b, Jy, [0.0], [self.pump_acceleration(x)], passive=[1 - a],
                           policy=self._policy, torque_limit=[p.torque_limit])
        u = np.zeros(2)
        u[a] = np.clip(out.tau[0], -p.torque_limit, p.torque_limit)
        return u
