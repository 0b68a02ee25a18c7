"""Forward dynamics with brakes, brake impacts and the RK4 step (docs/design.md principle 6).

A locked brake is a constraint on the fixed-size plant: qd_L = 0, qdd_L = 0, and the free
joints obey the free rows of eq (1),

    M_ff qdd_f = tau_f - b_f       (the brake supplies whatever torque holds joint L)

Engaging a brake on a moving joint is an impact: the brake's impulse acts on the locked
joints only, so the free rows of the generalised momentum M qd are conserved,

    M_ff qd_f+ = (M qd-)_f,   qd_L+ = 0.

The planar family runs all of this in compiled kernels (``planar_rk4_step``, in
:mod:`passivearm.kernels.dynamics`); any other arm runs the same equations through its
:meth:`~passivearm.model.Arm.mass_and_bias`.
"""

from __future__ import annotations

import numpy as np

from passivearm.kernels.dynamics import (  # noqa: F401  (the kernels, re-exported)
    constrained_qdd,
    impact_velocity,
    planar_hold_step,
    planar_rk4_step,
    stop_crossings_n,
    stop_hold_n,
)
from passivearm.kernels.scratch import planar_workspace
from passivearm.model.planar import PlanarArm


def forward_dynamics(arm, q, qd, tau_full, locked=None) -> np.ndarray:
    """qdd (n,) rad/s^2 of ``arm`` under joint torques tau_full (n,) N m with brakes ``locked``."""
    M, b = arm.mass_and_bias(q, qd)
    n = arm.n
    lk = np.zeros(n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
    qdd = np.empty(n)
    constrained_qdd(M, b, np.asarray(tau_full, float), lk, qdd, np.empty((n, n)))
    return qdd


def brake_impact(arm, q, qd, locked) -> np.ndarray:
    """qd+ (n,) after the brakes ``locked`` (n,) bool hold their joints (module doc)."""
    M = arm.mass_matrix(q)
    n = arm.n
    out = np.empty(n)
    impact_velocity(M, np.asarray(qd, float), np.asarray(locked, np.bool_), out,
                    np.empty((n, n)))
    return out


def rk4_step(arm, q, qd, tau_full, locked, h: float, nsub: int):
    """(q, qd) after ``nsub`` RK4 steps of h s with tau_full held; any :class:`Arm`."""
    q = np.array(q, dtype=float)
    qd = np.array(qd, dtype=float)
    locked = np.asarray(locked, np.bool_)
    tau_full = np.asarray(tau_full, float)
    if isinstance(arm, PlanarArm):
        planar_rk4_step(arm.params, arm.gravity, q, qd, tau_full, locked, h, nsub,
                        planar_workspace(arm.n))
        return q, qd

    def f(qq, vv):
        return vv * ~locked, forward_dynamics(arm, qq, vv, tau_full, locked)

    for _ in range(nsub):
        k1q, k1v = f(q, qd)
        k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
        k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
        k4q, k4v = f(q + h * k3q, qd + h * k3v)
        q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, qd
