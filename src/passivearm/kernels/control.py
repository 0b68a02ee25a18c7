"""One control period, compiled: reference, eq (9), the stacked law (eq 8). Compositions of
the formula kernels only, never a second copy of a formula:

    M, b            planar_mass_bias         (kernels.planar)
    y, J_y, Jdot_y  planar_coords_sc         (kernels.planar; shares the sines)
    ydd* (eq 9)     pid_kernel               (kernels.pid)
    tau, qdd, mu    coupling_law_kernel      (kernels.law)
    y_d(t)          reference_kernel         (kernels.reference)
    model-file arms model_terms_kernel      (kernels.frames; terms_law_kernel)

All scratch lives in one workspace (kernels.scratch); the kernels are compiled without the
numba runtime (no allocation, no reference counting).
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.frames import model_terms_kernel
from passivearm.kernels.law import (
    NONFINITE,
    coupling_law_call,
    coupling_law_kernel,
    coupling_law_kernel_n,
)
from passivearm.kernels.pid import pid_kernel
from passivearm.kernels.planar import planar_kinematics_call, planar_kinematics_n
from passivearm.kernels.record import F_MU, F_SAT, F_TPREV, I_STATUS, control_views, fstart
from passivearm.kernels.reference import reference_kernel
from passivearm.kernels.scratch import _A, _B, _P, _QDD, _RHS, _TAU, _YD, _YDD


@njit(cache=True, _nrt=False)
def planar_control_step(C, t, q, qd, locked, Y, z, t_prev, saturated, ws):
    """One step of :class:`~passivearm.control.coupling.CouplingController` (eq 9 + eq 8)
    of the controller whose parameter record's fields are C (kernels.record.control_views
    of its F, I: a loop unpacks its record once and hands C on), at time t (s) and the
    state q, qd (n,), the brakes locked (n,) bool, the PID memory: Y (3, r) y_d, yd_d,
    ydd_d (the caller evaluates the reference into it), the integral z (r,), t_prev, and
    the anti-windup flag ``saturated``.

    M, b, y, J_y, Jdot_y qd at (q, qd); yd = J_y qd; ydd* from :func:`pid_kernel` (z
    updated in place); tau, qdd from the stacked law. tau is left in the
    workspace's tau row, y in its p row, ydd* in its ydd row. Returns (mu, status); status
    NONFINITE (2) if the state is not finite (nothing computed).
    """
    (P, g, kinds, idx, active, passive, jscale, policy, threshold, damping, tau_max, kp, kv,
     ki, zlim, _, _, _, _, _) = C
    return _control_step_call(q.shape[0], P, g, kinds, idx, active, passive, locked, jscale,
                              policy, threshold, damping, tau_max, kp, kv, ki, zlim, t, q, qd,
                              Y[0], Y[1], Y[2], z, t_prev, saturated, ws)


@njit(cache=True, _nrt=False, inline="always")
def planar_control_step_n(n, P, g, kinds, idx, active, passive, locked, jscale, policy, threshold,
                          damping, tau_max, kp, kv, ki, zlim, t, q, qd, y_d, yd_d, ydd_d, z,
                          t_prev, saturated, ws):
    """:func:`planar_control_step` with n given and the record's fields as arguments (the one
    copy of the fused step)."""
    r = kinds.shape[0]
    base = 3 * n + r + 2
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return math.nan, NONFINITE
    planar_kinematics_n(n, P, g, kinds, idx, q, qd, ws)
    Jy = ws[3 * n:3 * n + r]
    yd = ws[base + _YD]
    for i in range(r):
        s = 0.0
        for j in range(n):
            s += Jy[i, j] * qd[j]
        yd[i] = s
    ydd = ws[base + _YDD]
    pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, ws[base + _P], yd, z, t_prev, saturated,
               ydd)
    return coupling_law_kernel_n(n, ws[0:n], ws[base + _B], Jy, ws[base + _A], ydd, active,
                                 passive, locked, jscale, policy, threshold, damping, tau_max,
                                 ws[base + _TAU], ws[base + _QDD], ws[n:2 * n],
                                 ws[2 * n:3 * n], ws[base + _RHS])


#: the generic step (n at run time, :func:`planar_control_step`): the fused step with the
#: law a call (kernels.cache.called), which the law kernels and the hardware rollout share
_control_step_call = called(planar_control_step_n, "planar_control_step_call",
                            readonly=("P", "g", "kinds", "idx", "active", "passive", "locked",
                                      "jscale", "tau_max", "kp", "kv", "ki", "zlim", "q", "qd",
                                      "y_d", "yd_d", "ydd_d"),
                            coupling_law_kernel_n=coupling_law_call,
                            planar_kinematics_n=planar_kinematics_call)


#: fast_step_kernel's status for a law whose torque is not finite (a finite state whose
#: terms overflow): FastPlanarStep raises NonFiniteError
TAU_NONFINITE = 9


@njit(cache=True, _nrt=False)
def fast_step_kernel(t, q, qd, F, I, locked, ws, saturated):
    """One control step of the controller in the parameter record F, I (kernels.record; see
    :class:`FastPlanarStep`): reference, eq (9), law, with the anti-windup flag
    ``saturated`` (bool). Updates the integral, t_prev, mu and the flag in F, leaves tau in
    ws; returns the status, also stored in I: 0 ok, 1 singular, 2 non-finite state, 3 torque
    beyond the bound, TAU_NONFINITE a torque that is not finite (no step hands one out)."""
    n = I[0]
    r = I[1]
    C = control_views(F, I)
    feedforward, ref_kind, R, yref, z = C[15], C[16], C[17], C[18], C[19]
    y_d = yref[0]
    yd_d = yref[1]
    ydd_d = yref[2]
    reference_kernel(ref_kind, R, t, y_d, yd_d, ydd_d)
    if not feedforward:
        for i in range(r):
            ydd_d[i] = 0.0
    F[fstart(I, F_SAT)] = 1.0 if saturated else 0.0
    mu, status = planar_control_step(C, t, q, qd, locked, yref, z, F[fstart(I, F_TPREV)],
                                     saturated, ws)
    F[fstart(I, F_TPREV)] = t
    F[fstart(I, F_MU)] = mu
    if status == 0:
        tau = ws[3 * n + r + 2 + _TAU]
        for i in range(r):
            if not math.isfinite(tau[i]):
                status = TAU_NONFINITE
    I[I_STATUS] = status
    return status


@njit(cache=True, _nrt=False)
def pid_law_kernel(M, b, Jy, ay, y, yd, ref_kind, R, Y, feedforward, G, t, t_prev, saturated,
                   z, active, passive, locked, jscale, policy, threshold, damping, W):
    """Reference, eq (9), then the stacked law (eq 8) on given M, b, y, J_y, Jdot_y qd: the
    composition of :func:`~passivearm.kernels.reference.reference_kernel`,
    :func:`~passivearm.kernels.pid.pid_kernel` and
    :func:`~passivearm.kernels.law.coupling_law_kernel` (no formula of its own).

    ref_kind, R : a packed reference (:mod:`passivearm.kernels.reference`);
    Y : (3, r) y_d, yd_d, ydd_d, filled here unless ref_kind is REF_EXTERNAL (then given);
    ydd_d is zeroed unless ``feedforward``. G : (5, r) kp, kv, ki, zlim (|z| bound), tau_max.
    z (r,) is updated in place. W : (2 n + 4, n) scratch; on return row 2 n + 3 holds tau
    (first r entries), row 2 n + 2 qdd, row 2 n + 1 ydd*. Returns (mu, status) of the law.
    """
    n = M.shape[0]
    r = y.shape[0]
    reference_kernel(ref_kind, R, t, Y[0], Y[1], Y[2])
    if not feedforward:
        for i in range(r):
            Y[2, i] = 0.0
    ydd = W[2 * n + 1, :r]
    pid_kernel(G[0], G[1], G[2], G[3], t, Y[0], Y[1], Y[2], y, yd, z, t_prev, saturated, ydd)
    return coupling_law_kernel(M, b, Jy, ay, ydd, active, passive, locked, jscale, policy,
                               threshold,
                               damping, G[4], W[2 * n + 3, :r], W[2 * n + 2], W[0:n],
                               W[n:2 * n], W[2 * n])


#: the head of terms_law_kernel's integer pack KI: n, k, r, reference kind, feedforward,
#: policy code, len(R)
TK_HEAD = 7


def terms_law_size(n: int, k: int, r: int) -> int:
    """Floats of terms_law_kernel's scratch W for n joints, k coordinates, r motors."""
    return n * n + n + 3 * k + k * n + 3 * r + (2 * n + 4) * n


def terms_law_views(W, n: int, k: int, r: int):
    """(M (n, n), Y (3, r), tau (r,)): views of terms_law_kernel's scratch W (its layout,
    below) that the caller reads or fills (Y: an external reference's y_d, yd_d, ydd_d)."""
    w = n * n + n + 3 * k + k * n  # M, b, y, J_y, Jdot_y qd, yd
    return (W[:n * n].reshape(n, n), W[w:w + 3 * r].reshape(3, r),
            W[w + 3 * r + (2 * n + 3) * n:][:r])


@njit(cache=True, _nrt=False, inline="always")
def terms_law_unpack(K, KI, W):
    """The packs K, KI and the scratch W of :func:`terms_law_kernel` (their layout there) as
    views: (jp (4, n), S (k, n + 1), rows (k, 3), R, G (5, r), jscale (r,), threshold,
    damping, active (r,), passive (n - r,), M (n, n), b (n,), y (k,), J_y (k, n),
    Jdot_y qd (k,), yd (k,), Y (3, r), the law's scratch (2 n + 4, n)). The one reader of
    that layout (terms_law_kernel, kernels.chain.chain_step_kernel)."""
    n = KI[0]
    k = KI[1]
    r = KI[2]
    nr = KI[6]
    o = 0
    jp = K[o:o + 4 * n].reshape((4, n))
    o += 4 * n
    S = K[o:o + k * (n + 1)].reshape((k, n + 1))
    o += k * (n + 1)
    R = K[o:o + nr]
    o += nr
    G = K[o:o + 5 * r].reshape((5, r))
    o += 5 * r
    jscale = K[o:o + r]
    o += r
    i = TK_HEAD
    rows = KI[i:i + 3 * k].reshape((k, 3))
    i += 3 * k
    active = KI[i:i + r]
    i += r
    passive = KI[i:i + n - r]
    w = 0
    M = W[w:w + n * n].reshape((n, n))
    w += n * n
    b = W[w:w + n]
    w += n
    y = W[w:w + k]
    w += k
    Jy = W[w:w + k * n].reshape((k, n))
    w += k * n
    ay = W[w:w + k]
    w += k
    yd = W[w:w + k]
    w += k
    Y = W[w:w + 3 * r].reshape((3, r))
    w += 3 * r
    WL = W[w:w + (2 * n + 4) * n].reshape((2 * n + 4, n))
    return (jp, S, rows, R, G, jscale, K[o], K[o + 1], active, passive, M, b, y, Jy, ay, yd,
            Y, WL)


@njit(cache=True, _nrt=False)
def terms_law_kernel(Mraw, nle, q, qd, pos, jac, acc, K, KI, W, t, t_prev, saturated, z,
                     locked):
    """One control step of a model-file arm (URDF, MJCF) from its engine's raw arrays:
    :func:`~passivearm.kernels.frames.model_terms_kernel` (M, b, y, J_y, Jdot_y qd, yd),
    then :func:`pid_law_kernel` (reference, eq 9, the stacked law), in one call from Python
    (its 12 arrays instead of the two kernels' 31: numba's dispatch costs about 0.1 us an
    array). No formula of its own; the packs (kernels' arguments, flattened):

    K (float): jp (4, n) | S (k, n + 1) | R (len R) | G (5, r) | jscale (r) | threshold,
    damping.  KI (int): n, k, r, reference kind, feedforward, policy code, len R (TK_HEAD)
    | rows (k, 3) | active (r) | passive (n - r).  W (float, :func:`terms_law_size`): M
    (n, n) | b (n) | y (k) | J_y (k, n) | Jdot_y qd (k) | yd (k) | Y (3, r) | the law's
    scratch (2 n + 4, n), whose row 2 n + 3 holds tau (first r entries) on return.
    Mraw, nle, pos, jac, acc as model_terms_kernel takes them; z (r,) updated in place.
    Returns (mu, status) of the law.
    """
    (jp, S, rows, R, G, jscale, threshold, damping, active, passive, M, b, y, Jy, ay, yd, Y,
     WL) = terms_law_unpack(K, KI, W)
    model_terms_kernel(Mraw, nle, jp, rows, S, q, qd, pos, jac, acc, M, b, y, Jy, ay, yd)
    return pid_law_kernel(M, b, Jy, ay, y, yd, KI[3], R, Y, KI[4] != 0, G, t, t_prev,
                          saturated, z, active, passive, locked, jscale, KI[5], threshold,
                          damping, WL)
