"""Forward dynamics with brakes, brake impacts and RK4 (docs/design.md principle 6; readable
API and derivation in passivearm.sim.dynamics).

    locked brake:  M_ff qdd_f = tau_f - b_f,  qdd_L = 0        (constrained_qdd)
    impact:        M_ff qd_f+ = (M qd-)_f,    qd_L+ = 0        (impact_velocity)
    RK4 of the planar arm with tau held over h                 (planar_rk4_*)
    RK4's stages and weighted sum, once                        (rk4_stage, rk4_update)
    joint stops (inelastic, MuJoCo's limit in the hard limit)  (stop_hold_n, stop_crossings_n)

A joint stop at the range [lower_i, upper_i] is a one-sided brake: a joint that crosses it
during an integrator step is put back on it and its velocity into the stop removed by the
impact of the joints held (impact_velocity: M_ff qd_f+ = (M qd-)_f, qd_H+ = 0); while at the
stop it is held (qdd_i = 0, a row of constrained_qdd) as long as the stop pushes, i.e. its
reaction lambda_i = (M qdd + b - tau)_i points into the range (lambda_i >= 0 at lower_i,
<= 0 at upper_i), and released otherwise.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.limits import clip_torque
from passivearm.kernels.linalg import solve_inplace, solve_inplace_call, solve_inplace_n
from passivearm.kernels.planar import planar_mass_bias_n


@njit(cache=True, _nrt=False, inline="always")
def constrained_qdd(M, b, tau_full, locked, qdd, A):
    """qdd (n,) of the free joints from M_ff qdd_f = tau_f - b_f; qdd_L = 0. A: (n, n) scratch.

    Locked rows are replaced by the identity, so one n x n solve serves every brake state.
    """
    constrained_qdd_n(M.shape[0], M, b, tau_full, locked, qdd, A)


@njit(cache=True, _nrt=False, inline="always")
def constrained_qdd_n(n, M, b, tau_full, locked, qdd, A):
    """:func:`constrained_qdd` with n given (a compile-time constant in the specialised
    rollout kernels, see passivearm.model.planar)."""
    locked_system_n(n, M, locked, A)
    for i in range(n):
        qdd[i] = 0.0 if locked[i] else tau_full[i] - b[i]
    solve_inplace_n(n, A, qdd)


@njit(cache=True, _nrt=False, inline="always")
def locked_system_n(n, M, locked, A):
    """A (n, n) = M with the locked rows and columns replaced by the identity's: the matrix of
    every brake-constrained system (free rows of M on the free joints, qdd_L or qd_L = 0)."""
    for i in range(n):
        for j in range(n):
            A[i, j] = 0.0 if (locked[i] or locked[j]) else M[i, j]
        if locked[i]:
            A[i, i] = 1.0


@njit(cache=True, _nrt=False, inline="always")
def impact_velocity(M, qd, locked, out, A):
    """Velocity after locking the joints ``locked`` (n,) bool: M_ff qd_f+ = (M qd-)_f."""
    n = M.shape[0]
    locked_system_n(n, M, locked, A)
    for i in range(n):
        s = 0.0
        if not locked[i]:
            for j in range(n):
                s += M[i, j] * qd[j]
        out[i] = s
    solve_inplace(A, out)


@njit(cache=True, _nrt=False, inline="always")
def rk4_stage(c, q, qd, kq, kv, qt, vt):
    """The state of an RK4 stage, (qt, vt) = (q, qd) + c (kq, kv), with c = h/2 or h and
    (kq, kv) the previous stage's slopes; returns c (the stage's time offset, s). The one
    copy of the tableau's stages (the planar RK4 here and the effects plant of kernels.hw)."""
    for i in range(q.shape[0]):
        qt[i] = q[i] + c * kq[i]
        vt[i] = qd[i] + c * kv[i]
    return c


@njit(cache=True, _nrt=False, inline="always")
def rk4_update(h, x, k1, k2, k3, k4):
    """x <- x + h/6 (k1 + 2 k2 + 2 k3 + k4) in place: the RK4 step's weighted sum."""
    for i in range(x.shape[0]):
        x[i] = x[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])


@njit(cache=True, _nrt=False, inline="always")
def _planar_deriv_n(n, P, g, q, qd, tau_full, locked, qdd, M, b, A, work):
    planar_mass_bias_n(n, P, g, q, qd, M, b, work)
    constrained_qdd_n(n, M, b, tau_full, locked, qdd, A)


@njit(cache=True)
def planar_rk4_step(P, g, q, qd, tau_full, locked, h, nsub, ws):
    """Advance (q, qd) in place by ``nsub`` RK4 steps of h seconds with tau_full held.

    ws : (2 n + 14, n) workspace (see :func:`planar_workspace`); an older (9 + n, n) one
    still works (the rest is then allocated per call).
    """
    n = q.shape[0]
    if ws.shape[0] >= 2 * n + 14:
        planar_rk4_core(P, g, q, qd, tau_full, locked, h, nsub, ws)
    else:
        big = np.empty((2 * n + 14, n))
        planar_rk4_core(P, g, q, qd, tau_full, locked, h, nsub, big)


@njit(cache=True, _nrt=False, inline="always")
def _rk4_body_n(n, P, g, q, qd, tau_full, locked, h, nsub, ws, M0, b0, have0):
    """The RK4 steps (the one copy), n given: :func:`planar_rk4_core` and
    :func:`planar_rk4_first` pass q.shape[0] (to its called copy, ``_rk4_body_call``), the
    specialised rollout kernels a compile-time constant."""
    M = ws[0:n]
    k1q = ws[n]
    k1v = ws[n + 1]
    k2q = ws[n + 2]
    k2v = ws[n + 3]
    k3q = ws[n + 4]
    k3v = ws[n + 5]
    k4v = ws[n + 6]
    qt = ws[n + 7]
    vt = ws[n + 8]
    A = ws[n + 9:2 * n + 9]
    b = ws[2 * n + 9]
    work = ws[2 * n + 10:2 * n + 14]
    for step in range(nsub):
        if have0 and step == 0:
            constrained_qdd_n(n, M0, b0, tau_full, locked, k1v, A)
        else:
            _planar_deriv_n(n, P, g, q, qd, tau_full, locked, k1v, M, b, A, work)
        for i in range(n):
            k1q[i] = qd[i]
        rk4_stage(0.5 * h, q, qd, k1q, k1v, qt, vt)
        _planar_deriv_n(n, P, g, qt, vt, tau_full, locked, k2v, M, b, A, work)
        for i in range(n):
            k2q[i] = vt[i]
        rk4_stage(0.5 * h, q, qd, k2q, k2v, qt, vt)
        _planar_deriv_n(n, P, g, qt, vt, tau_full, locked, k3v, M, b, A, work)
        for i in range(n):
            k3q[i] = vt[i]
        rk4_stage(h, q, qd, k3q, k3v, qt, vt)
        _planar_deriv_n(n, P, g, qt, vt, tau_full, locked, k4v, M, b, A, work)
        rk4_update(h, q, k1q, k2q, k3q, vt)
        rk4_update(h, qd, k1v, k2v, k3v, k4v)


@njit(cache=True, _nrt=False, inline="always")
def planar_rk4_core(P, g, q, qd, tau_full, locked, h, nsub, ws):
    """:func:`planar_rk4_step` without allocation; ws (2 n + 14, n) workspace."""
    n = q.shape[0]
    _rk4_body_call(n, P, g, q, qd, tau_full, locked, h, nsub, ws, ws[0:n], ws[2 * n + 9],
                   False)


@njit(cache=True, _nrt=False, inline="always")
def planar_rk4_first(P, g, q, qd, tau_full, locked, h, nsub, ws, M0, b0):
    """:func:`planar_rk4_core` given M0 = M(q), b0 = b(q, qd) at the start (the controller
    computed them at this state): the first stage does not recompute them."""
    _rk4_body_call(q.shape[0], P, g, q, qd, tau_full, locked, h, nsub, ws, M0, b0, True)


@njit(cache=True, _nrt=False)
def planar_hold_step(P, g, q, qd, tau, active, tau_max, tau_full, locked, h, nsub, ws):
    """One sample-and-hold period without allocation: tau (r,) clipped to +-tau_max into
    tau_full (n,) (zero on passive joints; :func:`~passivearm.kernels.limits.clip_torque`),
    then :func:`planar_rk4_core`.

    Returns 0, or 1 if tau is not finite (nothing done), or 2 if the state is not finite
    after the step.
    """
    n = q.shape[0]
    for i in range(tau.shape[0]):
        if not math.isfinite(tau[i]):
            return 1
    clip_torque(tau, tau_max, active, tau_full)
    planar_rk4_core(P, g, q, qd, tau_full, locked, h, nsub, ws)
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return 2
    return 0


#: the generic RK4 (n at run time, ``_rk4_body_call``): :func:`_rk4_body_n` whose
#: derivative and constrained solve are calls (kernels.cache.called), compiled once, rather
#: than five inlined copies of M, b and the elimination (most of its compile time)
constrained_qdd_call = called(constrained_qdd_n, "constrained_qdd_call",
                               readonly=("M", "b", "tau_full", "locked"),
                               solve_inplace_n=solve_inplace_call)
planar_deriv_call = called(_planar_deriv_n, "planar_deriv_call",
                            readonly=("P", "g", "q", "qd", "tau_full", "locked"),
                            constrained_qdd_n=constrained_qdd_call)
_rk4_body_call = called(_rk4_body_n, "rk4_body_call",
                        readonly=("P", "g", "tau_full", "locked", "M0", "b0"),
                        _planar_deriv_n=planar_deriv_call,
                        constrained_qdd_n=constrained_qdd_call)


@njit(cache=True, _nrt=False, inline="always")
def stop_hold_n(n, M, b, tau_full, brakes, lower, upper, q, qd, held, qdd, A):
    """held (n,) bool <- the brakes ``brakes`` and the joints resting on a stop that pushes
    (module doc): q_i <= lower_i with qd_i <= 0 (or q_i >= upper_i, qd_i >= 0) and the
    reaction lambda_i = (M qdd + b - tau_full)_i of the held system >= 0 at lower_i (<= 0 at
    upper_i); the joint with the most wrong-signed reaction is released first, one at a
    time. qdd (n,) rad/s^2 is left the acceleration of the held system; M (n, n), b, tau_full
    (n,) N m at (q, qd); A (n, n) scratch. Returns the number of stops held."""
    for i in range(n):
        held[i] = brakes[i] or (q[i] <= lower[i] and qd[i] <= 0.0) or (
            q[i] >= upper[i] and qd[i] >= 0.0)
    for _ in range(n + 1):
        constrained_qdd_n(n, M, b, tau_full, held, qdd, A)
        worst = -1
        wv = 0.0
        for i in range(n):
            if held[i] and not brakes[i]:
                lam = b[i] - tau_full[i]
                for j in range(n):
                    lam += M[i, j] * qdd[j]
                s = lam if q[i] <= lower[i] else -lam
                if s < wv:
                    wv = s
                    worst = i
        if worst < 0:
            break
        held[worst] = False
    count = 0
    for i in range(n):
        if held[i] and not brakes[i]:
            count += 1
    return count


@njit(cache=True, _nrt=False, inline="always")
def stop_crossings_n(n, lower, upper, q_old, q, qd, held, t, stops):
    """Put the joints that crossed a stop during a step (from q_old inside the range to q
    beyond it) back on the stop, q_i <- lower_i or upper_i, and mark them ``held``; stops
    (4, n) records per joint the first time t (s) of a hit (row 0, NaN until then), |qd_i|
    at it (row 1, rad/s), the largest |qd_i| at any hit (row 2) and the side of the first
    hit (row 3: -1 lower, +1 upper). Returns the number of joints hit (their velocity is
    still the one before the impact)."""
    count = 0
    for i in range(n):
        if held[i]:
            continue
        side = 0.0
        if q[i] < lower[i] and q_old[i] >= lower[i]:
            q[i] = lower[i]
            side = -1.0
        elif q[i] > upper[i] and q_old[i] <= upper[i]:
            q[i] = upper[i]
            side = 1.0
        if side != 0.0:
            held[i] = True
            count += 1
            v = abs(qd[i])
            if math.isnan(stops[0, i]):
                stops[0, i] = t
                stops[1, i] = v
                stops[3, i] = side
            if v > stops[2, i]:
                stops[2, i] = v
    return count
