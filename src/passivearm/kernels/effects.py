"""The plant-side hardware effects, once (docs/method.md section 12; the model and the step
are described in :mod:`passivearm.sim.plant`): kernels on the packed effect tables, independent
of how the arm's M(q) and b(q, qd) are computed, so that the readable plant
(:class:`passivearm.sim.plant.EffectPlant`, any arm) and the compiled rollout
(:mod:`passivearm.kernels.hw`, the planar arm) run the same formulas::

    S_i = F_s,i + H_i [engaged finite brake]                       static_limit
    K_i(|v|) = F_c,i + (F_s,i - F_c,i) exp(-(|v| / v_s,i)^2)
               + H_k,i [engaged finite brake]                      kinetic
    a(s) = u + (a_0 - u) exp(-s / T),  tau_i = a + ripple sin(N c q_i + phase) + tau_ext
                                                                   joint_torque, lag_output
    (M + diag(N^2 J_r)) qdd + b + D qd + s K(|qd|) = tau,  qdd_L = 0,
    tau_c = (M qdd + b - tau)_L                                    add_rotor, effect_accel
    the stick-slip modes of one step (break-away one joint at a time)
                                                                   modes_start, break_away,
                                                                   modes_end, stick_stops

Packed effect tables (one row per joint / motor), built by
:func:`passivearm.sim.plant.effect_tables`:

    EJ (n, 16): D, F_c, F_s, v_s, H (inf: ideal), H_k, -, -, N^2 J_r, res, noise, bias,
                velocity noise, velocity bias, Kalman gain (2)
    EA (r, 7):  torque limit, rate limit * dt, lag T, noise std, ripple, cycles * gear, phase

Every kernel is compiled without the numba runtime (no allocation: the scratch is passed in)
and is callable from Python on numpy arrays (float64, bool, int64).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.dynamics import constrained_qdd_call, impact_velocity
from passivearm.kernels.limits import clip_value

# EJ columns
J_D, J_FC, J_FS, J_VS, J_H, J_HK, J_X, J_RES, J_NQ, J_BQ, J_NV, J_BV, J_K0, J_K1 = (
    0, 1, 2, 3, 4, 5, 8, 9, 10, 11, 12, 13, 14, 15)
N_EJ = 16
# EA columns
A_LIM, A_RATE, A_LAG, A_NS, A_RIP, A_RK, A_RPH = range(7)
N_EA = 7


@njit(cache=True, _nrt=False)
def static_limit(EJ, engaged, i):
    """S_i N m: static friction plus the engaged finite brake's holding torque."""
    s = EJ[i, J_FS]
    if engaged[i] and math.isfinite(EJ[i, J_H]):
        s += EJ[i, J_H]
    return s


@njit(cache=True, _nrt=False)
def stribeck_value(v, fc, fs, vs):
    """K(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2), N m, at the speed v = |qd| rad/s; F_c
    where v_s = 0."""
    if vs > 0.0:
        x = v / vs
        e = 0.0 if x >= 1e150 else math.exp(-(x * x))
        return fc + (fs - fc) * e
    return fc


@njit(cache=True, _nrt=False)
def stribeck_into(v, fc, fs, vs, out):
    """out <- :func:`stribeck_value` elementwise on equal-length 1-D arrays."""
    for i in range(out.shape[0]):
        out[i] = stribeck_value(v[i], fc[i], fs[i], vs[i])


@njit(cache=True, _nrt=False)
def kinetic(EJ, engaged, i, v):
    """K_i(|v|) N m: Stribeck friction (:func:`stribeck_value`) plus the engaged finite
    brake's kinetic torque; v rad/s."""
    k = stribeck_value(abs(v), EJ[i, J_FC], EJ[i, J_FS], EJ[i, J_VS])
    if engaged[i] and math.isfinite(EJ[i, J_H]):
        k = k + EJ[i, J_HK]
    return k


@njit(cache=True, _nrt=False)
def static_limits(EJ, engaged, out):
    """out (n,) <- S (:func:`static_limit` of every joint), N m."""
    for i in range(out.shape[0]):
        out[i] = static_limit(EJ, engaged, i)


@njit(cache=True, _nrt=False)
def kinetics(EJ, engaged, v, out):
    """out (n,) <- K(|v|) (:func:`kinetic` of every joint at v (n,) rad/s), N m."""
    for i in range(out.shape[0]):
        out[i] = kinetic(EJ, engaged, i, v[i])


@njit(cache=True, _nrt=False)
def add_rotor(EJ, M):
    """M (n, n) <- M + diag(N^2 J_r): the motors' reflected rotor inertia, kg m^2."""
    for i in range(M.shape[0]):
        M[i, i] += EJ[i, J_X]


@njit(cache=True, _nrt=False)
def effect_accel(EJ, engaged, qd, tau, L, slip, sdir, qdd, tc, M, b, A):
    """qdd (n,) rad/s^2 and the holding torque tc (n,) N m (zero off L) of the constrained
    plant (M + diag(N^2 J_r)) qdd + b + D qd + s K(|qd|) = tau, qdd_L = 0 (K on the
    ``slip`` joints, s = sdir); M (n, n) the mass matrix with the rotor inertia
    (:func:`add_rotor`), b (n,) the arm's bias at (q, qd), overwritten with the plant's;
    A (n, n) scratch."""
    n = qd.shape[0]
    for i in range(n):
        b[i] = b[i] + EJ[i, J_D] * qd[i]
    for i in range(n):
        if slip[i]:
            b[i] = b[i] + sdir[i] * kinetic(EJ, engaged, i, qd[i])
        else:
            b[i] = b[i] + 0.0
    constrained_qdd_call(n, M, b, tau, L, qdd, A)
    for i in range(n):
        if L[i]:
            s = 0.0
            for j in range(n):
                s += M[i, j] * qdd[j]
            tc[i] = s + b[i] - tau[i]
        else:
            tc[i] = 0.0


@njit(cache=True, _nrt=False)
def lagged(s, a0, u, T):
    """a(s) = u + (a0 - u) exp(-s / T), N m: a first-order lag T s from a0 towards the input
    u, s s into the step (u where T = 0)."""
    return u + (a0 - u) * math.exp(-s / T) if T > 0.0 else u


@njit(cache=True, _nrt=False)
def lag_output(s, a0, u, EA, a):
    """a (r,) <- the actuators' lagged outputs s s into the step (:func:`lagged`), N m."""
    for i in range(a.shape[0]):
        a[i] = lagged(s, a0[i], u[i], EA[i, A_LAG])


@njit(cache=True, _nrt=False)
def joint_torque(s, q, a0, u, EA, active, ext, tau):
    """tau (n,) N m <- the lagged actuator output (:func:`lag_output`) plus ripple
    sin(N c q_i + phase) on the active joints, plus the disturbance ext (n,)."""
    n = q.shape[0]
    for i in range(n):
        tau[i] = 0.0
    for i in range(active.shape[0]):
        a = lagged(s, a0[i], u[i], EA[i, A_LAG])
        if EA[i, A_RIP] != 0.0:
            a = a + EA[i, A_RIP] * math.sin(EA[i, A_RK] * q[active[i]] + EA[i, A_RPH])
        tau[active[i]] = a
    for i in range(n):
        tau[i] = tau[i] + ext[i]


@njit(cache=True, _nrt=False)
def constrained_set(EJ, engaged, stuck, L):
    """L (n,) bool <- the joints held: an engaged ideal brake (H = inf) or sticking."""
    for i in range(L.shape[0]):
        L[i] = (engaged[i] and math.isinf(EJ[i, J_H])) or stuck[i]


@njit(cache=True, _nrt=False)
def modes_start(EJ, engaged, qd, stuck, cap):
    """The start of a step's modes: cap (n,) bool <- S_i > 0 (the joints that can stick);
    stuck (n,) bool <- the capable joints at rest or already sticking, not held by an ideal
    brake. Returns whether any joint sticks (then :func:`break_away`)."""
    anys = False
    for i in range(qd.shape[0]):
        cap[i] = static_limit(EJ, engaged, i) > 0.0
        rigid = engaged[i] and math.isinf(EJ[i, J_H])
        stuck[i] = (stuck[i] or (cap[i] and qd[i] == 0.0)) and cap[i] and not rigid
        anys = anys or stuck[i]
    return anys


@njit(cache=True, _nrt=False)
def break_away(EJ, engaged, M, b, qd, tau, stuck, sdir, cap, L, slip, qdd, tc, bb, A):
    """While some sticking joint's holding torque |tau_c,i| exceeds S_i, the one with the
    largest excess breaks away in the direction sdir_i = -sgn(tau_c,i) and tau_c is
    recomputed (:func:`effect_accel`); M (n, n) with the rotor inertia and b (n,) the arm's
    bias at the step's start (kept), tau (n,) the joint torques there; bb (n,), A (n, n)
    scratch."""
    n = qd.shape[0]
    while True:
        anys = False
        for i in range(n):
            if stuck[i]:
                anys = True
        if not anys:
            break
        constrained_set(EJ, engaged, stuck, L)
        for i in range(n):
            slip[i] = cap[i] and not L[i]
            bb[i] = b[i]
        effect_accel(EJ, engaged, qd, tau, L, slip, sdir, qdd, tc, M, bb, A)
        best = -1
        ex = -math.inf
        for i in range(n):
            if stuck[i]:
                e = abs(tc[i]) - static_limit(EJ, engaged, i)
                if e > ex:
                    ex = e
                    best = i
        if not ex > 0.0:
            break
        stuck[best] = False
        sdir[best] = -math.copysign(1.0, tc[best])


@njit(cache=True, _nrt=False)
def modes_end(EJ, engaged, qd, stuck, cap, sdir, L, slip, sd):
    """The modes fixed for the step: L (n,) the constrained set, slip (n,) the capable free
    joints, sdir (n,) <- sgn(qd) on the moving free joints, sd (n,) <- sdir (the step's slip
    direction)."""
    constrained_set(EJ, engaged, stuck, L)
    for i in range(qd.shape[0]):
        slip[i] = cap[i] and not L[i]
        if not L[i] and qd[i] != 0.0:
            sdir[i] = 1.0 if qd[i] > 0.0 else -1.0
        sd[i] = sdir[i]


@njit(cache=True, _nrt=False)
def stage_slopes(L, vt, qdd, kq, kv):
    """An RK4 stage's slopes: kq (n,) <- vt off L (0 on L), kv (n,) <- qdd."""
    for i in range(vt.shape[0]):
        kq[i] = 0.0 if L[i] else vt[i]
        kv[i] = qdd[i]


@njit(cache=True, _nrt=False)
def stick_stops(EJ, engaged, qd, slip, sd, stuck, L):
    """After a step: a slipping joint whose velocity reached zero (qd_i sd_i <= 0) sticks.
    Returns whether one did; then L (n,) <- the new constrained set (the impact's)."""
    stop = False
    for i in range(qd.shape[0]):
        if slip[i] and qd[i] * sd[i] <= 0.0:
            stuck[i] = True
            stop = True
    if stop:
        constrained_set(EJ, engaged, stuck, L)
    return stop


@njit(cache=True, _nrt=False)
def hold_impact(M, qd, mask, out, A):
    """qd (n,) <- the velocity after the joints ``mask`` (n,) bool are held: M_ff qd_f+ =
    (M qd-)_f, qd_mask+ = 0 (:func:`~passivearm.kernels.dynamics.impact_velocity`); M (n, n)
    with the rotor inertia; out (n,), A (n, n) scratch."""
    impact_velocity(M, qd, mask, out, A)
    for i in range(qd.shape[0]):
        qd[i] = 0.0 if mask[i] else out[i]


# -- the effects outside the plant, once per control period --------------------------------
@njit(cache=True, _nrt=False)
def sense(res, noise, bias, vnoise, vbias, q, qd, zq, zqd, qs, qds):
    """The sensor's reading, per joint (n,): q_s = res round((q + bias + noise zq) / res)
    (q + bias + noise zq where res = 0), rad; qd_s = qd + vbias + vnoise zqd, rad/s;
    zq, zqd standard normal draws."""
    for i in range(q.shape[0]):
        x = q[i] + bias[i]
        x = x + noise[i] * zq[i]
        qs[i] = np.round(x / res[i]) * res[i] if res[i] > 0.0 else x
        qds[i] = qd[i] + vbias[i]
        qds[i] = qds[i] + vnoise[i] * zqd[i]


@njit(cache=True, _nrt=False)
def difference_step(alpha, dt, q_prev, v, q):
    """v <- alpha v + (1 - alpha) (q - q_prev) / dt, then q_prev <- q (n,): the backward
    difference of the measured positions (rad) with a first-order low-pass, rad/s."""
    for i in range(q.shape[0]):
        raw = (q[i] - q_prev[i]) / dt
        v[i] = alpha * v[i] + (1.0 - alpha) * raw
        q_prev[i] = q[i]


@njit(cache=True, _nrt=False)
def kalman_step(K0, K1, dt, kq, kv, acc, q, held):
    """One step of the per-joint filter (n,): predict q_p = kq + dt kv + dt^2/2 acc,
    v_p = kv + dt acc with the model's acceleration acc (rad/s^2), correct with the gain
    (K0, K1) on e = q - q_p; kv = 0 on the ``held`` joints. kq, kv updated in place."""
    for i in range(q.shape[0]):
        qp = kq[i] + dt * kv[i] + 0.5 * dt * dt * acc[i]
        vp = kv[i] + dt * acc[i]
        e = q[i] - qp
        kq[i] = qp + K0[i] * e
        kv[i] = vp + K1[i] * e
        if held[i]:
            kv[i] = 0.0


@njit(cache=True, _nrt=False)
def actuator_clip(EA, tau):
    """tau (r,) <- clip(tau, +-torque limit) in place (:func:`clip_value`); returns whether
    it changed any (the actuator saturated)."""
    sat = False
    for i in range(tau.shape[0]):
        c = clip_value(tau[i], EA[i, A_LIM])
        if c != tau[i]:
            sat = True
        tau[i] = c
    return sat


@njit(cache=True, _nrt=False)
def actuator_input(EA, u_prev, z, u):
    """u (r,) <- clip(u, u_prev -+ rate limit dt), u_prev <- u, then u <- u + noise_std z:
    the rate-limited, noisy actuator input, N m (z standard normal draws)."""
    for i in range(u.shape[0]):
        rate = EA[i, A_RATE]
        lo = u_prev[i] - rate
        hi = u_prev[i] + rate
        if u[i] < lo:
            u[i] = lo
        elif u[i] > hi:
            u[i] = hi
        u_prev[i] = u[i]
        u[i] = u[i] + EA[i, A_NS] * z[i]


__all__ = ["A_LAG", "A_LIM", "A_NS", "A_RATE", "A_RIP", "A_RK", "A_RPH", "J_BQ", "J_BV", "J_D",
           "J_FC", "J_FS", "J_H", "J_HK", "J_K0", "J_K1", "J_NQ", "J_NV", "J_RES", "J_VS", "J_X",
           "N_EA", "N_EJ", "actuator_clip", "actuator_input", "add_rotor", "break_away",
           "constrained_set", "difference_step", "effect_accel", "hold_impact", "joint_torque",
           "kalman_step", "kinetic", "kinetics", "lag_output", "lagged", "modes_end",
           "modes_start", "sense", "stage_slopes", "static_limit", "static_limits", "stick_stops",
           "stribeck_into", "stribeck_value"]
