"""Energy-pumping swing-up through the coupling law, with the top LQR (controller
``coupling_energy``).

Pumping: the driven joint's angle q_a is the controlled coordinate (y = q_a, J_y = e_a: the
coupling law's stacked form, :func:`passivearm.control.law.coupling_law`, on passivearm's own
M, b of :func:`plant_arm`), with the energy gap g = tanh(ke (E_top - E)) (E = T + V of the
:class:`~passivearm.model.PlanarArm`, J; E_top its value at the top at rest)::

    acrobot  (q_a = q2, shoulder passive):  q2_d = g (alpha atan(qd1) + kick)
                                            ydd  = kp (q2_d - q2) - kd qd2
    pendubot (q_a = q1, elbow passive):     q1_d = pi + alpha g atan(qd1 + qd2)
                                            ydd  = -kp w(q1 - q1_d) - kd qd1

(w wraps to [-pi, pi); alpha rad / (rad/s) through atan, kick rad, kp 1/s^2, kd 1/s, ke 1/J).
The acrobot's reference is Spong's alpha atan(qd1) scaled by the gap (it removes energy above
the top's, and the kick leaves the hanging rest); the pendubot's holds the shoulder up and
swings it in step with the absolute velocity of link 2 while energy is missing. The torque is
the law's tau = M_a qdd + b_a (policy ``"saturate"``) clipped to +-6 N m.

Switching: the top LQR (:class:`~passivearm.realaigym.lqr.LQRController`) takes over where its
cost-to-go e^T P e (e the wrapped error to (pi, 0, 0, 0); P of the discrete Riccati equation)
is below ``enter`` and hands back to pumping where it exceeds ``leave`` (> enter:
hysteresis).
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.errors import ConfigError
from passivearm.realaigym.lqr import LQRController, wrap_error
from passivearm.realaigym.plant import GOAL, Parameters, plant_arm, to_arm_angles

#: default gains per system (module doc), chosen by a small grid: nominal swing-up, five perturbed
#: plants (m2, I2 +-10 %, b2 = 0.02) and the reduced robustness board
DEFAULTS = {
    "acrobot": {"alpha": -6.0, "kp": 80.0, "kd": 10.0, "ke": 0.5, "kick": 0.5,
                "enter": 1e4, "leave": 3e4},
    "pendubot": {"alpha": -1.5, "kp": 30.0, "kd": 8.0, "ke": 0.5, "kick": 0.0,
                 "enter": 1e4, "leave": 3e4},
}


class EnergyPumpingController:
    """Swing-up by energy pumping through the coupling law, balance by the top LQR (module
    doc). ``__call__(x (4,) rad, rad/s, t s) -> u (2,) N m``; ``gains`` override
    :data:`DEFAULTS` of the system (names alpha, kp, kd, ke, kick, enter, leave)."""

    def __init__(self, params: Parameters | None = None, **gains):
        from passivearm.control.law import SingularityPolicy

        p = self.params = params or Parameters()
        g = dict(DEFAULTS[p.system])
        unknown = set(gains) - set(g)
        if unknown:
            raise ConfigError(f"unknown gain(s) {', '.join(sorted(unknown))}; use "
                              f"{', '.join(g)}")
        g.update(gains)
        if not g["leave"] > g["enter"] > 0:
            raise ConfigError(f"need leave > enter > 0, got enter {g['enter']}, leave "
                              f"{g['leave']}")
        self.gains = g
        self.arm = plant_arm(p)
        self.lqr = LQRController(p)
        self.e_top = self.energy(GOAL)
        self._policy = SingularityPolicy("saturate")
        self.balancing = False

    def energy(self, x) -> float:
        """E = T + V (J) of the state x (4,) on passivearm's model."""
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
        g = self.gains
        q1, q2, v1, v2 = x
        gap = math.tanh(g["ke"] * (self.e_top - self.energy(x)))
        if self.params.system == "acrobot":
            q2d = gap * (g["alpha"] * math.atan(v1) + g["kick"])
            return g["kp"] * (q2d - q2) - g["kd"] * v2
        q1d = math.pi + g["alpha"] * gap * math.atan(v1 + v2)
        w = (q1 - q1d + math.pi) % (2 * math.pi) - math.pi
        return -g["kp"] * w - g["kd"] * v1

    def __call__(self, x, t) -> np.ndarray:
        from passivearm.control.law import coupling_law

        x = np.asarray(x, float)
        J = self.cost_to_go(x)
        if self.balancing and J > self.gains["leave"]:
            self.balancing = False
        elif not self.balancing and J < self.gains["enter"]:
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
