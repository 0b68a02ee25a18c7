"""The RealAIGym double pendulum (pendubot / acrobot), simulation v2, as its protocol states it.

    M(q) qdd = B tau - C(q, qd) qd + G(q) - F(qd)                  q = 0 hanging down

with h = m2 l1 r2, c2 = cos q2, s2 = sin q2 (q2 relative to link 1)::

    M11 = I1 + I2 + m2 l1^2 + 2 h c2 + gr^2 Ir + Ir    M12 = I2 + h c2 - gr Ir    M22 = I2 + gr^2 Ir
    C qd = (-h s2 (2 qd1 qd2 + qd2^2), h s2 qd1^2)
    G    = (-m1 g r1 sin q1 - m2 g (l1 sin q1 + r2 sin(q1 + q2)), -m2 g r2 sin(q1 + q2))
    F_i  = b_i qd_i + cf_i atan(100 qd_i)

B = diag(1, 0) for the pendubot (shoulder driven) and diag(0, 1) for the acrobot. I1, I2 are
inertias about the joint axes (kg m^2). The benchmark integrates with classical RK4 at
dt = 2 ms, 5000 steps, from x0 = (0, 0, 0, 0) (docs/optimal.md).

:func:`plant_arm` is the same arm as a :class:`~passivearm.model.PlanarArm` (inertia about the
centre of mass I - m r^2, gravity (0, -9.81), q_pa1 = q1 - pi/2), so passivearm's own model
and its symbolic model (CasADi) describe exactly this plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from passivearm.errors import ConfigError

#: the benchmark's step (s), horizon (s) and torque limit of the driven joint (N m)
DT = 0.002
T_FINAL = 10.0
TORQUE_LIMIT = 6.0
SYSTEMS = ("pendubot", "acrobot")
GOAL = np.array([math.pi, 0.0, 0.0, 0.0])


@dataclass(frozen=True)
class Parameters:
    """The benchmark's model (design C.1, model 1.0 with Ir, b, cf zeroed): SI units, inertias
    about the joint axes, ``gr`` the gear ratio, ``system`` which joint is driven."""

    system: str = "pendubot"
    m1: float = 0.5234602302310271
    m2: float = 0.6255677234174437
    l1: float = 0.2
    l2: float = 0.3
    r1: float = 0.2
    r2: float = 0.25569305436052964
    I1: float = 0.031887199591513114
    I2: float = 0.05086984812807257
    b1: float = 0.0
    b2: float = 0.0
    cf1: float = 0.0
    cf2: float = 0.0
    Ir: float = 0.0
    gr: float = 6.0
    g: float = 9.81
    torque_limit: float = TORQUE_LIMIT

    def __post_init__(self):
        if self.system not in SYSTEMS:
            raise ConfigError(f"unknown system {self.system!r}; use one of {', '.join(SYSTEMS)}")

    @property
    def actuated(self) -> int:
        """Index of the driven joint: 0 (pendubot) or 1 (acrobot)."""
        return 0 if self.system == "pendubot" else 1

    @property
    def limits(self) -> np.ndarray:
        """(2,) torque limit per joint, N m; 0 on the passive joint."""
        lim = np.zeros(2)
        lim[self.actuated] = self.torque_limit
        return lim

    def with_(self, **changes) -> Parameters:
        """A copy with ``changes`` (names of the fields)."""
        return replace(self, **changes)


def mass_matrix(p: Parameters, q) -> np.ndarray:
    """M(q) (2, 2), kg m^2, of the module doc."""
    h = p.m2 * p.l1 * p.r2
    c2 = math.cos(q[1])
    m11 = p.I1 + p.I2 + p.m2 * p.l1 ** 2 + 2 * h * c2 + p.gr ** 2 * p.Ir + p.Ir
    m12 = p.I2 + h * c2 - p.gr * p.Ir
    return np.array([[m11, m12], [m12, p.I2 + p.gr ** 2 * p.Ir]])


def forward_dynamics(p: Parameters, x, tau) -> np.ndarray:
    """xdot = (qd, M^-1 (B tau - C qd + G - F)) (4,), for x (4,) (rad, rad/s) and tau (2,)
    N m (the passive joint's entry is ignored: B removes it)."""
    q1, q2, v1, v2 = x
    h = p.m2 * p.l1 * p.r2
    s2, c2 = math.sin(q2), math.cos(q2)
    m11 = p.I1 + p.I2 + p.m2 * p.l1 ** 2 + 2 * h * c2 + p.gr ** 2 * p.Ir + p.Ir
    m12 = p.I2 + h * c2 - p.gr * p.Ir
    m22 = p.I2 + p.gr ** 2 * p.Ir
    s1, s12 = math.sin(q1), math.sin(q1 + q2)
    g1 = -p.m1 * p.g * p.r1 * s1 - p.m2 * p.g * (p.l1 * s1 + p.r2 * s12)
    g2 = -p.m2 * p.g * p.r2 * s12
    t1 = tau[0] if p.actuated == 0 else 0.0
    t2 = tau[1] if p.actuated == 1 else 0.0
    f1 = t1 + h * s2 * (2 * v1 * v2 + v2 * v2) + g1 - p.b1 * v1 - p.cf1 * math.atan(100 * v1)
    f2 = t2 - h * s2 * v1 * v1 + g2 - p.b2 * v2 - p.cf2 * math.atan(100 * v2)
    det = m11 * m22 - m12 * m12
    return np.array([v1, v2, (m22 * f1 - m12 * f2) / det, (m11 * f2 - m12 * f1) / det])


def rk4_step(p: Parameters, x, tau, dt: float = DT) -> np.ndarray:
    """One classical RK4 step of :func:`forward_dynamics` with tau held: x (4,) -> (4,)."""
    x = np.asarray(x, dtype=float)
    k1 = forward_dynamics(p, x, tau)
    k2 = forward_dynamics(p, x + 0.5 * dt * k1, tau)
    k3 = forward_dynamics(p, x + 0.5 * dt * k2, tau)
    k4 = forward_dynamics(p, x + dt * k3, tau)
    return x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def end_effector_height(p: Parameters, X) -> np.ndarray:
    """y_ee = -l1 cos q1 - l2 cos(q1 + q2) (m, positive up) of states X (..., >= 2)."""
    X = np.asarray(X, dtype=float)
    return -p.l1 * np.cos(X[..., 0]) - p.l2 * np.cos(X[..., 0] + X[..., 1])


def plant_arm(p: Parameters | None = None):
    """The benchmark's plant as a :class:`~passivearm.model.PlanarArm` (module doc): inertia
    about the centre of mass I - m r^2, gravity (0, -9.81 m/s^2), the driven joint's torque
    limit, passive the other joint; its angle q_pa = (q1 - pi/2, q2). Viscous friction b only
    (Coulomb friction atan(100 qd) and Ir have no PlanarArm counterpart here: ConfigError)."""
    from passivearm.model.planar import PlanarArm

    p = p or Parameters()
    if p.cf1 or p.cf2 or p.Ir or p.b1 < 0 or p.b2 < 0:
        raise ConfigError("plant_arm: the PlanarArm form needs cf1 = cf2 = Ir = 0 and b >= 0; "
                          "use the nominal parameters")
    m = np.array([p.m1, p.m2])
    r = np.array([p.r1, p.r2])
    return PlanarArm(m, [p.l1, p.l2], com=r, inertia=np.array([p.I1, p.I2]) - m * r ** 2,
                     viscous=[p.b1, p.b2], gravity=(0.0, -p.g),
                     passive=(1 - p.actuated,), brakes=(), torque_limit=[p.torque_limit],
                     joint_names=("shoulder", "elbow"), name=f"realaigym-{p.system}")


def to_arm_angles(x) -> np.ndarray:
    """Benchmark state (q1, q2, qd1, qd2) -> PlanarArm q (2,): (q1 - pi/2, q2)."""
    return np.array([x[0] - math.pi / 2, x[1]])
