"""Forward dynamics with brakes, brake impacts and the RK4 step (docs/design.md principle 6).

A locked brake is a constraint on the fixed-size plant: qd_L = 0, qdd_L = 0, and the free
joints obey the free rows of eq (1),

    M_ff qdd_f = tau_f - b_f       (the brake supplies whatever torque holds joint L)

Engaging a brake on a moving joint is an impact: the brake's impulse acts on the locked
joints only, so the free rows of the generalised momentum M qd are conserved,

    M_ff qd_f+ = (M qd-)_f,   qd_L+ = 0.

The planar family runs all of this in compiled kernels (``planar_rk4_step``, in
:mod:`passivearm.kernels.dynamics`); any other arm runs the same equations through its
:meth:`~passivearm.model.Arm.mass_and_bias`, and the same RK4 tableau (:func:`rk4`: the
kernels' ``rk4_stage`` and ``rk4_update`` on numpy arrays).
"""

from __future__ import annotations

import numpy as np

from passivearm.kernels.dynamics import (  # noqa: F401  (the kernels, re-exported)
    constrained_qdd,
    impact_velocity,
    planar_hold_step,
    planar_rk4_step,
    rk4_stage,
    rk4_update,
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


def brake_impact(arm, q, qd, locked, M=None) -> np.ndarray:
    """qd+ (n,) after the brakes ``locked`` (n,) bool hold their joints (module doc):
    M_ff qd_f+ = (M qd-)_f, qd_L+ = 0, M (n, n) the arm's at q unless given."""
    M = np.ascontiguousarray(arm.mass_matrix(q) if M is None else M, dtype=float)
    n = M.shape[0]
    out = np.empty(n)
    impact_velocity(M, np.asarray(qd, float), np.asarray(locked, np.bool_), out,
                    np.empty((n, n)))
    return out


def rk4(f, q, qd, h: float):
    """(q+, qd+) after one RK4 step of h s of (q, qd)' = f(q, qd, s), s the time into the
    step (s); f returns the slopes (kq, kv), each (n,)::

        k1 = f(x, 0),  k2 = f(x + h/2 k1, h/2),  k3 = f(x + h/2 k2, h/2),  k4 = f(x + h k3, h)
        x+ = x + h/6 (k1 + 2 k2 + 2 k3 + k4)

    The tableau is the kernels' (:func:`~passivearm.kernels.dynamics.rk4_stage`,
    :func:`~passivearm.kernels.dynamics.rk4_update`, the one copy) applied to numpy float
    arrays; q, qd are not modified, new arrays are returned."""
    k1q, k1v = f(q, qd, 0.0)
    k2q, k2v = f(*_stage(0.5 * h, q, qd, k1q, k1v))
    k3q, k3v = f(*_stage(0.5 * h, q, qd, k2q, k2v))
    k4q, k4v = f(*_stage(h, q, qd, k3q, k3v))
    q1, qd1 = np.array(q, float), np.array(qd, float)
    rk4_update(h, q1, k1q, k2q, k3q, k4q)
    rk4_update(h, qd1, k1v, k2v, k3v, k4v)
    return q1, qd1


def _stage(c: float, q, qd, kq, kv):
    """(q + c kq, qd + c kv, c): one RK4 stage's state and time offset, new arrays."""
    qt, vt = np.empty(q.shape), np.empty(qd.shape)
    return qt, vt, rk4_stage(c, q, qd, kq, kv, qt, vt)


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

    def f(qq, vv, s):
        return vv * ~locked, forward_dynamics(arm, qq, vv, tau_full, locked)

    for _ in range(nsub):
        q, qd = rk4(f, q, qd, h)
    return q, qd
