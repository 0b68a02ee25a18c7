"""Model-file arms (URDF through Pinocchio, MJCF through MuJoCo): the compiled glue between an
engine's raw arrays and the law's inputs.

    model_terms_kernel   M = sym(Mraw) + diag(armature), b = nle + damping qd + friction
                         tanh(qd / v) (kernels/friction.py), and y, J_y, Jdot_y qd of frame
                         coordinates
    pin_configuration    Pinocchio's configuration vector from joint angles
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.friction import coulomb_friction_scalar

#: row kinds of a compiled frame-coordinate plan (passivearm.coords.frames)
ROW_JOINT, ROW_POS, ROW_ANGLE = 0, 1, 2


@njit(cache=True, _nrt=False)
def model_terms_kernel(Mraw, nle, jp, rows, S, q, qd, pos, jac, acc, M, b, y, Jy, ay, yd):
    """M, b of a model-file arm and its frame coordinates, from the engine's raw arrays::

        M = sym(Mraw) + diag(armature)      (upper triangle of Mraw mirrored)
        b = nle + damping qd + friction tanh(qd / v)   (v = 0: sgn(qd))
        y, J_y, Jdot_y qd per component (module doc), yd = J_y qd

    Parameters
    ----------
    Mraw : (n, n) the engine's joint-space inertia (upper triangle used), kg m^2.
    nle : (n,) the engine's bias forces at (q, qd) (Coriolis, centrifugal, gravity), N m.
    jp : (4, n) armature (kg m^2), damping (N m s/rad), friction (N m) and its velocity
        threshold v (rad/s) per joint.
    rows, S : the plan of :meth:`FrameCoordinates.compiled_plan`, (k, 3) and (k, n + 1).
    q, qd : (n,) joint state, rad and rad/s.
    pos : (F, 3) frame origins (m); jac : (F, 6, n) world-aligned frame Jacobians (linear
        rows first); acc : (F, 3) origin accelerations at qdd = 0 (m/s^2).

    Outputs M (n, n), b (n,), y (k,), Jy (k, n), ay (k,), yd (k,), all written in place.
    """
    n = q.shape[0]
    for i in range(n):
        for j in range(n):
            M[i, j] = Mraw[i, j] if i <= j else Mraw[j, i]
        M[i, i] += jp[0, i]
        v = qd[i]
        b[i] = nle[i] + jp[1, i] * v + coulomb_friction_scalar(v, jp[2, i], jp[3, i])
    k = rows.shape[0]
    for r in range(k):
        kind = rows[r, 0]
        idx = rows[r, 1]
        if kind == ROW_JOINT:
            y[r] = q[idx]
            for j in range(n):
                Jy[r, j] = 0.0
            Jy[r, idx] = 1.0
            ay[r] = 0.0
        elif kind == ROW_POS:
            ax = rows[r, 2]
            y[r] = pos[idx, ax]
            for j in range(n):
                Jy[r, j] = jac[idx, ax, j]
            ay[r] = acc[idx, ax]
        else:
            s = 0.0
            for j in range(n):
                s += S[r, j] * q[j]
                Jy[r, j] = S[r, j]
            y[r] = S[r, n] + s
            ay[r] = 0.0
        v = 0.0
        for j in range(n):
            v += Jy[r, j] * qd[j]
        yd[r] = v


@njit(cache=True, _nrt=False)
def pin_configuration(q, qd, unbounded, idx_q, pq):
    """Pinocchio's configuration pq from joint angles q (n,): pq[idx_q[i]] = q_i, or
    (cos q_i, sin q_i) at pq[idx_q[i]], pq[idx_q[i] + 1] for a continuous (unbounded) joint.
    Returns whether q and qd are finite (pq is then filled)."""
    n = q.shape[0]
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return False
    for i in range(n):
        j = idx_q[i]
        if unbounded[i]:
            pq[j] = math.cos(q[i])
            pq[j + 1] = math.sin(q[i])
        else:
            pq[j] = q[i]
    return True
