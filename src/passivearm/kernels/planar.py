"""Planar serial arms: kinematics and dynamics kernels (the formulas of passivearm.model.planar
and passivearm.model.planar_coords).

With absolute link angles theta_k = q_1 + ... + q_k and the packed parameter table P (n, 8)
(columns MASS .. COULOMB_VEL below):

    planar_trig          s, c = sin, cos(theta_k)
    planar_mass_bias     M (n, n), b (n,) of docs/method.md eq 1 (derivation in
                         passivearm.model.planar)
    planar_tip           tip position, Jacobian, Jdot qd
    planar_coords        y, J_y, Jdot_y qd of coordinates given as (kind, index) codes
                         (TIP_X .. LINK, see passivearm.model.planar_coords)
    planar_kinematics    M, b and y, J_y, Jdot_y qd into a workspace (kernels.scratch),
                         sharing the sines and cosines
    planar_ik2           closed-form inverse kinematics of a 2-link arm
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.scratch import _A, _B, _P, _TA, _TP, _WORK

# Columns of the packed parameter table P, shape (n, N_PARAM).
MASS, LENGTH, COM, INERTIA, ROTOR, VISCOUS, COULOMB, COULOMB_VEL = range(8)
N_PARAM = 8

# Coordinate kinds of planar_coords (names in passivearm.model.planar_coords).
TIP_X, TIP_Y, RADIUS, BEARING, JOINT, LINK = range(6)


# The kernels are compiled without the numba runtime (``_nrt=False``): they never allocate,
# and without it no reference counting is done on the array arguments, which at n = 2 would
# cost more than the arithmetic.
#
# Each formula is written once, in a ``*_n`` kernel that takes the number of joints n as its
# first argument; the public kernel passes n = q.shape[0]. A caller compiled for one n (the
# specialised rollout kernels, passivearm.kernels.rollout) passes a compile-time constant, so
# LLVM unrolls the loops and keeps the small arrays' values in registers: the same
# operations in the same order, hence the same numbers.

@njit(cache=True, _nrt=False, inline="always")
def planar_trig(q, s, c):
    """s (n,) = sin(theta_k), c (n,) = cos(theta_k), theta_k = q_1 + ... + q_k (absolute angles)."""
    planar_trig_n(q.shape[0], q, s, c)


#: |d| up to which :func:`trig_shift` takes sin d, cos d from their series (beyond: libm)
SHIFT_SERIES = 0.0625
# sin d = d + d^3 sum_k S_k d^(2k), cos d = 1 + d^2 sum_k C_k d^(2k) (Taylor, to d^9 and
# d^10: the next terms, d^11/11! and d^12/12!, are below 3e-20 of sin d, cos d at |d| = 1/16)
_S3, _S5, _S7, _S9 = -1.0 / 6.0, 1.0 / 120.0, -1.0 / 5040.0, 1.0 / 362880.0
_C2, _C4, _C6, _C8, _C10 = -0.5, 1.0 / 24.0, -1.0 / 720.0, 1.0 / 40320.0, -1.0 / 3628800.0


@njit(cache=True, _nrt=False, inline="always")
def trig_shift(s, c, d):
    """(sin(x + d), cos(x + d)) = (s cos d + c sin d, c cos d - s sin d) from s, c = sin x,
    cos x (angle addition; d rad). For |d| <= SHIFT_SERIES, sin d and cos d are their Taylor
    series (Horner, multiplications only: one rounding per term, within 2 ulp of libm),
    otherwise libm's. The RK4 stages' sines (kernels/generated): a stage's angle is the step's
    plus a small d, and the series costs less than libm's sin and cos on the period's
    critical path. d = 0 gives (s, c) exactly."""
    if abs(d) <= SHIFT_SERIES:
        d2 = d * d
        sd = d + d * d2 * (_S3 + d2 * (_S5 + d2 * (_S7 + d2 * _S9)))
        cd = 1.0 + d2 * (_C2 + d2 * (_C4 + d2 * (_C6 + d2 * (_C8 + d2 * _C10))))
    else:
        sd = math.sin(d)
        cd = math.cos(d)
    return s * cd + c * sd, c * cd - s * sd


@njit(cache=True, _nrt=False, inline="always")
def planar_trig_n(n, q, s, c):
    """:func:`planar_trig` for the first n joints (n a compile-time constant in specialised
    callers)."""
    th = 0.0
    for k in range(n):
        th += q[k]
        s[k] = math.sin(th)
        c[k] = math.cos(th)


@njit(cache=True, _nrt=False, inline="always")
def planar_mass_bias(P, g, q, qd, M, b, work):
    """Fill M (n, n) and b (n,) in place for the packed planar arm ``P`` (see module doc).

    Parameters
    ----------
    P : (n, 8) float array, the parameter table (kg, m, m, kg m^2, kg m^2, N m s, N m, rad/s).
    g : (2,) gravity acceleration in the arm's plane, m/s^2 (zeros for a horizontal arm).
    q, qd : (n,) joint positions (rad) and velocities (rad/s).
    M : (n, n) output, kg m^2.  b : (n,) output, N m.
    work : (4, n) scratch; on return work[0], work[1] hold sin, cos of the absolute angles.
    """
    planar_mass_bias_n(q.shape[0], P, g, q, qd, M, b, work)


@njit(cache=True, _nrt=False, inline="always")
def planar_mass_bias_n(n, P, g, q, qd, M, b, work):
    """:func:`planar_mass_bias` with n given (module comment above the kernels)."""
    planar_trig_n(n, q, work[0], work[1])
    planar_mass_bias_sc_n(n, P, g, qd, M, b, work)


@njit(cache=True, _nrt=False, inline="always")
def planar_mass_bias_sc_n(n, P, g, qd, M, b, work):
    """:func:`planar_mass_bias` of the first n joints given work[0] = sin, work[1] = cos of
    the absolute angles (:func:`planar_trig`); work[2:4] is scratch (the formula of M and
    b)."""
    s = work[0]
    c = work[1]
    jx = work[2]
    jy = work[3]
    w = 0.0
    for i in range(n):
        for j in range(n):
            M[i, j] = 0.0
        b[i] = 0.0
    for k in range(n):
        m = P[k, MASS]
        ck = P[k, COM]
        # CoM acceleration at qdd = 0, accumulated from the base
        ax = 0.0
        ay = 0.0
        w = 0.0
        for a in range(k):
            w += qd[a]
            la = P[a, LENGTH]
            ax -= la * w * w * c[a]
            ay -= la * w * w * s[a]
        w += qd[k]
        ax -= ck * w * w * c[k]
        ay -= ck * w * w * s[k]
        fx = m * (ax - g[0])
        fy = m * (ay - g[1])
        # CoM Jacobian columns i = k..0, accumulated from the link back to the base
        accx = -ck * s[k]
        accy = ck * c[k]
        for i in range(k, -1, -1):
            jx[i] = accx
            jy[i] = accy
            if i > 0:
                li = P[i - 1, LENGTH]
                accx -= li * s[i - 1]
                accy += li * c[i - 1]
        I = P[k, INERTIA]
        for i in range(k + 1):
            xi = jx[i]  # locals: the outputs may share memory with the scratch rows
            yi = jy[i]
            b[i] += xi * fx + yi * fy
            for j in range(i, k + 1):
                M[i, j] += m * (xi * jx[j] + yi * jy[j]) + I
    for i in range(n):
        M[i, i] += P[i, ROTOR]
        for j in range(i + 1, n):
            M[j, i] = M[i, j]
        b[i] += P[i, VISCOUS] * qd[i]
        F = P[i, COULOMB]
        if F != 0.0:
            v = P[i, COULOMB_VEL]
            if v > 0.0:
                b[i] += F * math.tanh(qd[i] / v)
            elif qd[i] > 0.0:
                b[i] += F
            elif qd[i] < 0.0:
                b[i] -= F


@njit(cache=True, _nrt=False, inline="always")
def planar_tip(P, q, qd, pos, J, acc):
    """Tip position, Jacobian and Jdot qd of the planar arm.

    pos (2,) = sum_a l_a (cos, sin)(theta_a), m;
    J (2, n), J[:, i] = sum_{a >= i} l_a (-sin, cos)(theta_a), m/rad;
    acc (2,) = Jdot qd = -sum_a l_a w_a^2 (cos, sin)(theta_a), m/s^2.
    J[0] and J[1] are used as scratch for the sines and cosines.
    """
    planar_trig(q, J[0], J[1])
    planar_tip_sc(P, J[0], J[1], qd, pos, J, acc)


@njit(cache=True, _nrt=False, inline="always")
def planar_tip_sc(P, s, c, qd, pos, J, acc):
    """:func:`planar_tip` given s, c (n,) = sin, cos of the absolute angles; s and c may be
    the rows of J (they are read before being overwritten)."""
    planar_tip_sc_n(qd.shape[0], P, s, c, qd, pos, J, acc)


@njit(cache=True, _nrt=False, inline="always")
def planar_tip_sc_n(n, P, s, c, qd, pos, J, acc):
    """:func:`planar_tip_sc` with n given (the formula of the tip kinematics)."""
    w = 0.0
    pos[0] = 0.0
    pos[1] = 0.0
    acc[0] = 0.0
    acc[1] = 0.0
    for a in range(n):
        w += qd[a]
        la = P[a, LENGTH]
        ca = c[a]
        sa = s[a]
        pos[0] += la * ca
        pos[1] += la * sa
        acc[0] -= la * w * w * ca
        acc[1] -= la * w * w * sa
        J[0, a] = -la * sa
        J[1, a] = la * ca
    for i in range(n - 2, -1, -1):
        J[0, i] += J[0, i + 1]
        J[1, i] += J[1, i + 1]


@njit(cache=True, _nrt=False, inline="always")
def planar_ik2(l1, l2, x, y, branch, out):
    """Closed-form inverse kinematics of a 2-link arm: out (2,) = (q1, q2), rad.

    cos q2 = (x^2 + y^2 - l1^2 - l2^2) / (2 l1 l2),  q2 = branch acos(cos q2),
    q1 = atan2(y, x) - atan2(l2 sin q2, l1 + l2 cos q2).
    Returns False (out untouched) if |cos q2| > 1 + 1e-12 (outside the workspace).
    """
    d2 = x * x + y * y
    cq2 = (d2 - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    if cq2 > 1 + 1e-12 or cq2 < -1 - 1e-12:
        return False
    q2 = branch * math.acos(min(1.0, max(-1.0, cq2)))
    out[0] = math.atan2(y, x) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
    out[1] = q2
    return True


@njit(cache=True, _nrt=False, inline="always")
def planar_coords(P, kinds, idx, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """Fill p (k,), J (k, n) and a = Jdot qd (k,) for the coordinates (kinds, idx) (k,).

    tip_p (2,), tip_J (2, n), tip_a (2,) are scratch for the tip kinematics.
    """
    planar_trig(q, tip_J[0], tip_J[1])
    planar_coords_sc(P, kinds, idx, tip_J[0], tip_J[1], q, qd, p, J, a, tip_p, tip_J, tip_a)


@njit(cache=True, _nrt=False, inline="always")
def planar_coords_sc(P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """:func:`planar_coords` given s, c (n,) = sin, cos of the absolute link angles
    (:func:`planar_trig`); they may be the rows of tip_J."""
    planar_coords_sc_n(q.shape[0], P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a)


@njit(cache=True, _nrt=False, inline="always")
def planar_coords_sc_n(n, P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """:func:`planar_coords_sc` with n given (a compile-time constant in the specialised
    callers, see passivearm.model.planar)."""
    planar_tip_sc_n(n, P, s, c, qd, tip_p, tip_J, tip_a)
    px = tip_p[0]
    py = tip_p[1]
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += tip_J[0, i] * qd[i]
        vy += tip_J[1, i] * qd[i]
    for r in range(kinds.shape[0]):
        kind = kinds[r]
        if kind == 0 or kind == 1:
            p[r] = tip_p[kind]
            a[r] = tip_a[kind]
            for i in range(n):
                J[r, i] = tip_J[kind, i]
        elif kind == 2:
            rr = math.sqrt(px * px + py * py)
            pv = px * vx + py * vy
            p[r] = rr
            a[r] = (vx * vx + vy * vy + px * tip_a[0] + py * tip_a[1]) / rr - pv * pv / rr**3
            for i in range(n):
                J[r, i] = (px * tip_J[0, i] + py * tip_J[1, i]) / rr
        elif kind == 3:
            r2 = px * px + py * py
            pv = px * vx + py * vy
            cr = px * vy - py * vx
            p[r] = math.atan2(py, px)
            a[r] = (px * tip_a[1] - py * tip_a[0]) / r2 - 2.0 * cr * pv / (r2 * r2)
            for i in range(n):
                J[r, i] = (px * tip_J[1, i] - py * tip_J[0, i]) / r2
        elif kind == 4:
            j = idx[r]
            p[r] = q[j]
            a[r] = 0.0
            for i in range(n):
                J[r, i] = 0.0
            J[r, j] = 1.0
        else:
            k = idx[r]
            th = 0.0
            for i in range(n):
                if i <= k:
                    th += q[i]
                    J[r, i] = 1.0
                else:
                    J[r, i] = 0.0
            p[r] = th
            a[r] = 0.0


@njit(cache=True, _nrt=False, inline="always")
def planar_kinematics(P, g, kinds, idx, q, qd, ws):
    """M, b (planar_mass_bias) and y, J_y, Jdot_y qd (planar_coords_sc) into ``ws``, sharing
    the sines and cosines of the absolute link angles."""
    planar_kinematics_n(q.shape[0], P, g, kinds, idx, q, qd, ws)


@njit(cache=True, _nrt=False, inline="always")
def planar_kinematics_n(n, P, g, kinds, idx, q, qd, ws):
    """:func:`planar_kinematics` with n given (a compile-time constant in the specialised
    rollout kernels, see passivearm.model.planar)."""
    r = kinds.shape[0]
    base = 3 * n + r + 2
    M = ws[0:n]
    Jy = ws[3 * n:3 * n + r]
    tipJ = ws[3 * n + r:3 * n + r + 2]
    work = ws[base + _WORK:base + _WORK + 4]
    planar_mass_bias_n(n, P, g, q, qd, M, ws[base + _B], work)
    planar_coords_sc_n(n, P, kinds, idx, work[0], work[1], q, qd, ws[base + _P], Jy,
                       ws[base + _A], ws[base + _TP], tipJ, ws[base + _TA])


#: :func:`planar_kinematics_n` as a call (kernels.cache.called): M, b, y, J_y, Jdot_y qd
#: compiled once for the generic kernels (the control step, the measure) rather than in each
planar_kinematics_call = called(planar_kinematics_n, "planar_kinematics_call",
                                readonly=("P", "g", "kinds", "idx", "q", "qd"))
