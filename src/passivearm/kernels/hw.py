"""Compiled closed-loop rollouts with hardware effects (kernels; the Python entry points are
in :mod:`passivearm.sim.hw_rollout`) and model error (docs/method.md
section 12): the steps of :func:`passivearm.sim.simulate.run_loop` with
:class:`~passivearm.sim.effects.Effects` and of :class:`passivearm.sim.plant.EffectPlant`,
sample by sample, in one numba kernel, so that robustness sweeps run at compiled speed.

The controller runs on its model (packed table P), the plant on its own table PP (model
error); per sample k:

    q_meas = res round((q + bias + noise zq_k) / res),  qd_meas (tachometer, or the
        backward difference with a first-order low-pass, or the model-based Kalman filter)
    tau_k = control step (eq 9 + eq 8) on (q_meas, qd_meas)     (planar_control_step)
    clipped (arm, actuator limits) -> delay line -> rate limit -> + noise ztau_k -> arm clip
    the plant integrates with stick-slip friction, finite brakes, actuator lag and ripple,
    reflected rotor inertia and the disturbance (tip force via J^T, joint torques), the new
    input taking effect jitter u_k after t_k

with every random number taken from the arrays :meth:`Effects.draws` returns, so that on the
same seed this equals ``simulate`` (tested to 1e-12 on scenarios without ties in the stick-slip
decisions). Brakes: locked from t = 0 throughout (schedules run in ``simulate``).

Packed effect tables (one row per joint / motor):

    EJ (n, 16): D, F_c, F_s, v_s, H (inf: ideal), H_k, -, -, N^2 J_r, res, noise, bias,
                velocity noise, velocity bias, Kalman gain (2)
    EA (r, 7):  torque limit, rate limit * dt, lag T, noise std, ripple, cycles * gear, phase
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.control import planar_control_step
from passivearm.kernels.dynamics import planar_deriv_call, rk4_stage, rk4_update
from passivearm.kernels.effects import (
    A_LIM,
    J_BQ,
    J_BV,
    J_H,
    J_K0,
    J_K1,
    J_NQ,
    J_NV,
    J_RES,
    actuator_input,
    add_rotor,
    break_away,
    difference_step,
    effect_accel,
    hold_impact,
    joint_torque,
    kalman_step,
    lag_output,
    modes_end,
    modes_start,
    sense,
    stage_slopes,
    static_limit,
    stick_stops,
)
from passivearm.kernels.law import OK
from passivearm.kernels.limits import clip_value
from passivearm.kernels.metrics import default_band, store_metrics, track_sample
from passivearm.kernels.planar import (
    BEARING,
    JOINT,
    LINK,
    RADIUS,
    TIP_X,
    TIP_Y,
    planar_mass_bias,
    planar_tip,
)
from passivearm.kernels.record import control_views, effect_views
from passivearm.kernels.reference import reference_kernel
from passivearm.kernels.scratch import (
    _P,
    _TAU,
    _TP,
    disturbance_views,
    draws_views,
    trace_effect_views,
    trace_views,
)
from passivearm.kernels.threads import run_chunks

#: plain (called, not IR-inlined) copies of the inlined pieces this module calls at several
#: sites: each compiles once here instead of once per call site (kernels.cache.called)
_reference = called(reference_kernel, "hw_reference_call", readonly=("R",))
_tip = called(planar_tip, "hw_tip_call", readonly=("P", "q", "qd"))

#: velocity modes
V_MEASURED, V_DIFFERENCE, V_KALMAN = 0, 1, 2


@njit(cache=True, _nrt=False)
def _mass_bias(PP, gp, EJ, q, qd, M, b, work):
    """M + diag(N^2 J_r) and b of the planar plant table PP."""
    planar_mass_bias(PP, gp, q, qd, M, b, work)
    add_rotor(EJ, M)


@njit(cache=True, _nrt=False)
def _accel(PP, gp, EJ, engaged, q, qd, tau, L, slip, sdir, qdd, tc, M, b, A, work):
    """qdd and the holding torque tc (zero off L) of the constrained plant."""
    _mass_bias(PP, gp, EJ, q, qd, M, b, work)
    effect_accel(EJ, engaged, qd, tau, L, slip, sdir, qdd, tc, M, b, A)


@njit(cache=True, _nrt=False)
def _ext(PP, q, dtq, df, has_force, out, pos, J, acc, qd0):
    """Disturbance joint torques at q: dtq (n,) + J^T df (tip force)."""
    n = q.shape[0]
    if has_force:
        _tip(PP, q, qd0, pos, J, acc)
        for i in range(n):
            out[i] = dtq[i] + (J[0, i] * df[0] + J[1, i] * df[1])
    else:
        for i in range(n):
            out[i] = dtq[i] + 0.0


@njit(cache=True, _nrt=False)
def _impact(PP, gp, EJ, q, qd, mask, M, b, A, work, out, zero):
    _mass_bias(PP, gp, EJ, q, zero, M, b, work)
    hold_impact(M, qd, mask, out, A)


@njit(cache=True, _nrt=False)
def _plant_steps(PP, gp, EJ, EA, active, engaged, q, qd, a, stuck, sdir, u, h, nsub, dtq, df,
                 has_force, S, SB):
    """EffectPlant.integrate (passivearm.sim.plant) for nsub RK4 steps of h s. S: scratch
    (rows: see hw scratch layout), SB (3, n) bool scratch (the modes). Returns False if the
    state is not finite. No allocation (compiled without the numba runtime)."""
    n = q.shape[0]
    r = active.shape[0]
    M = S[0:n]
    A = S[n:2 * n]
    b = S[2 * n]
    work = S[2 * n + 1:2 * n + 5]
    r0 = 2 * n + 5
    tau0 = S[r0]
    qdd = S[r0 + 1]
    tc = S[r0 + 2]
    k1q, k1v, k2q, k2v, k3q, k3v, k4q, k4v = (S[r0 + 3], S[r0 + 4], S[r0 + 5], S[r0 + 6],
                                              S[r0 + 7], S[r0 + 8], S[r0 + 9], S[r0 + 10])
    qt = S[r0 + 11]
    vt = S[r0 + 12]
    ext = S[r0 + 13]
    out = S[r0 + 14]
    zero = S[r0 + 15]
    pos = S[r0 + 16]
    acc = S[r0 + 17]
    Jt = S[r0 + 18:r0 + 20]
    a0 = S[r0 + 20]
    L = SB[0]
    slip = SB[1]
    cap = SB[2]
    sd = S[r0 + 21]
    bb = S[r0 + 22]
    for i in range(n):
        zero[i] = 0.0
    for _ in range(nsub):
        for i in range(r):
            a0[i] = a[i]
        _ext(PP, q, dtq, df, has_force, ext, pos, Jt, acc, zero)
        joint_torque(0.0, q, a0, u, EA, active, ext, tau0)
        # modes (M, b at the step's start, with the rotor inertia)
        if modes_start(EJ, engaged, qd, stuck, cap):
            _mass_bias(PP, gp, EJ, q, qd, M, b, work)
            break_away(EJ, engaged, M, b, qd, tau0, stuck, sdir, cap, L, slip, qdd, tc, bb, A)
        modes_end(EJ, engaged, qd, stuck, cap, sdir, L, slip, sd)
        # RK4 with the modes fixed
        for stage in range(4):
            if stage == 0:
                for i in range(n):
                    qt[i] = q[i]
                    vt[i] = qd[i]
                s = 0.0
            elif stage == 1:
                s = rk4_stage(0.5 * h, q, qd, k1q, k1v, qt, vt)
            elif stage == 2:
                s = rk4_stage(0.5 * h, q, qd, k2q, k2v, qt, vt)
            else:
                s = rk4_stage(h, q, qd, k3q, k3v, qt, vt)
            _ext(PP, qt, dtq, df, has_force, ext, pos, Jt, acc, zero)
            joint_torque(s, qt, a0, u, EA, active, ext, tau0)
            _accel(PP, gp, EJ, engaged, qt, vt, tau0, L, slip, sd, qdd, tc, M, b, A, work)
            kq = k1q if stage == 0 else (k2q if stage == 1 else (k3q if stage == 2 else k4q))
            kv = k1v if stage == 0 else (k2v if stage == 1 else (k3v if stage == 2 else k4v))
            stage_slopes(L, vt, qdd, kq, kv)
        rk4_update(h, q, k1q, k2q, k3q, k4q)
        rk4_update(h, qd, k1v, k2v, k3v, k4v)
        lag_output(h, a0, u, EA, a)
        if stick_stops(EJ, engaged, qd, slip, sd, stuck, L):
            _impact(PP, gp, EJ, q, qd, L, M, b, A, work, out, zero)
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                return False
    return True


def plant_scratch(n: int, r: int) -> np.ndarray:
    """Scratch of :func:`_plant_steps` and the rollout kernel, shape (2 n + 32, max(n, r, 2))."""
    return np.zeros((2 * n + 32, max(n, r, 2)))


@njit(cache=True)
def hw_rollout_kernel(F, I, engaged, q, qd, X, Z, ws, S, dt, nsub, N, band, keep, T, metrics):
    """One closed-loop run with effects (module doc) of the controller and the plant in the
    parameter record F, I (kernels.record, made with effects: the plant's table PP, EJ, EA,
    the estimator, delay, jitter); the state: q, qd (n,) advanced in place, engaged (n,) bool
    the brakes; X the disturbance block, Z the draws block (kernels.scratch DISTURBANCE,
    DRAWS: N samples); ws the control step's workspace (kernels.scratch.workspace), S the
    plant's scratch (:func:`plant_scratch`). If ``keep``, row k of each signal of the trace
    block T (kernels.scratch.TRACE, all of it) is sample k. metrics (10,) as
    :data:`passivearm.sim.rollout.METRICS`. The law's stated torque bound acts on tau_max
    (:func:`passivearm.kernels.law.torque_bound_n`). Returns the status (OK, SINGULAR,
    NONFINITE or TORQUE of kernels.law)."""
    n = q.shape[0]
    C = control_views(F, I)  # the record's fields, unpacked once for the control step
    (P, g, kinds, idx, active, _, _, _, _, _, tau_max, _, _, _, _, feedforward, ref_kind, R,
     _, _) = C
    PP, gp, EJ, EA, vmode, valpha, delay, jitter, has_force = effect_views(F, I)
    r = kinds.shape[0]
    Nt = N if keep else 0
    T_q, T_qd, T_tau, T_mu, T_y, T_ref, T_tip = trace_views(T, Nt, n, r)
    T_qm, T_qdm, T_ta = trace_effect_views(T, Nt, n, r)
    DTQ, DF = disturbance_views(X, N, n)
    ZQ, ZQD, ZT, UJ = draws_views(Z, N, n, r)
    base = 3 * n + r + 2
    tau = ws[base + _TAU]
    y = ws[base + _P]
    z = np.zeros(r)  # the PID memory (the record is read only)
    yref = np.zeros((3, r))
    y_d = yref[0]
    yd_d = yref[1]
    ydd_d = yref[2]
    qs = np.zeros(n)
    qds = np.zeros(n)
    qprev = np.zeros(n)
    vest = np.zeros(n)
    kq = np.zeros(n)
    kvv = np.zeros(n)
    tau_known = np.zeros(r)
    u = np.zeros(r)
    u_prev = np.zeros(r)
    u_plant_prev = np.zeros(r)
    a = np.zeros(r)
    pipe = np.zeros((max(delay, 1), r))
    stuck = np.zeros(n, np.bool_)
    SB = np.zeros((3, n), np.bool_)  # the plant's mode flags (_plant_steps)
    sdir = np.zeros(n)
    tf = np.zeros(n)
    Mk = np.zeros((n, n))
    bk = np.zeros(n)
    Ak = np.zeros((n, n))
    wk = np.zeros((4, n))
    acc = np.zeros(n)
    # initial modes as EffectPlant.reset_state
    for i in range(n):
        sdir[i] = 0.0 if qd[i] == 0.0 else (1.0 if qd[i] > 0.0 else -1.0)
        rigid = engaged[i] and math.isinf(EJ[i, J_H])
        stuck[i] = static_limit(EJ, engaged, i) > 0.0 and qd[i] == 0.0 and not rigid
    t_prev = math.nan
    saturated: np.bool_ | bool = np.bool_(False)  # a plain bool: a literal False would compile a
    # second copy of planar_control_step for the first sample
    peak = 0.0
    min_mu = math.inf
    mu0 = math.nan
    max_err = 0.0
    err = math.nan
    last_bad = -1
    status = OK
    done = 0
    last_mu = math.nan
    if band < 0.0:
        _reference(ref_kind, R, (N - 1) * dt, y_d, yd_d, ydd_d)
        for i in range(r):
            tf[i] = y_d[i]
    for k in range(N):
        t = k * dt
        # sensor
        sense(EJ[:, J_RES], EJ[:, J_NQ], EJ[:, J_BQ], EJ[:, J_NV], EJ[:, J_BV], q, qd, ZQ[k],
              ZQD[k], qs, qds)
        if vmode == V_DIFFERENCE:
            if k == 0:
                for i in range(n):
                    qprev[i] = qs[i]
                    vest[i] = 0.0
                    qds[i] = 0.0
            else:
                difference_step(valpha, dt, qprev, vest, qs)
                for i in range(n):
                    qds[i] = vest[i]
        elif vmode == V_KALMAN:
            if k == 0:
                for i in range(n):
                    kq[i] = qs[i]
                    kvv[i] = 0.0
                    qds[i] = 0.0
            else:
                for i in range(n):
                    tf[i] = 0.0
                for i in range(r):
                    tf[active[i]] = tau_known[i]
                # M, b and the constrained qdd of the model: one call (kernels.cache.called)
                planar_deriv_call(n, P, g, kq, kvv, tf, engaged, acc, Mk, bk, Ak, wk)
                kalman_step(EJ[:, J_K0], EJ[:, J_K1], dt, kq, kvv, acc, qs, engaged)
                for i in range(n):
                    qds[i] = kvv[i]
        _reference(ref_kind, R, t, y_d, yd_d, ydd_d)
        if not feedforward:
            for i in range(r):
                ydd_d[i] = 0.0
        mu, status = planar_control_step(C, t, qs, qds, engaged, yref, z, t_prev, saturated,
                                         ws)
        t_prev = t
        last_mu = mu
        if status != OK:
            break
        if k == 0 and band < 0.0:
            band = default_band(tf, y, r)
        sat = False
        err = 0.0
        for i in range(r):  # the arm's clip, then the actuator's (both saturate)
            t0 = tau[i]
            c = clip_value(clip_value(t0, tau_max[i]), EA[i, A_LIM])
            if c != t0:
                sat = True
            tau[i] = c
            if abs(c) > peak:
                peak = abs(c)
        saturated = sat
        # the error of the true plant's coordinate (y of ws is the measured one)
        _tip(PP, q, qd, ws[base + _TP], ws[0:2], ws[2])
        # plant's controlled coordinates for the metrics: recompute with the plant table
        for i in range(r):
            e = abs(y_d[i] - _plant_coord(PP, kinds[i], idx[i], q, ws[base + _TP]))
            if e > err:
                err = e
        max_err, last_bad, mu0, min_mu = track_sample(k, mu, err, band, max_err, last_bad,
                                                      mu0, min_mu)
        # computation delay, rate limit, noise
        for i in range(r):
            tau_known[i] = tau[i]
        if delay > 0:
            for i in range(r):
                u[i] = pipe[0, i]
            for j in range(delay - 1):
                for i in range(r):
                    pipe[j, i] = pipe[j + 1, i]
            for i in range(r):
                pipe[delay - 1, i] = tau[i]
        else:
            for i in range(r):
                u[i] = tau[i]
        actuator_input(EA, u_prev, ZT[k], u)
        if keep:
            for i in range(n):
                T_q[k, i] = q[i]
                T_qd[k, i] = qd[i]
                T_qm[k, i] = qs[i]
                T_qdm[k, i] = qds[i]
            for i in range(r):
                T_tau[k, i] = tau[i]
                T_ta[k, i] = u[i]
                T_ref[k, i] = y_d[i]
                T_y[k, i] = _plant_coord(PP, kinds[i], idx[i], q, ws[base + _TP])
            T_mu[k] = mu
            T_tip[k, 0] = ws[base + _TP, 0]
            T_tip[k, 1] = ws[base + _TP, 1]
        done = k + 1
        if k < N - 1:
            for i in range(r):  # the engine clips to the arm's limits again
                u[i] = clip_value(u[i], tau_max[i])
            delta = jitter * UJ[k]
            ok = True
            if delta > 0.0:
                # one step: nsub // nsub, an int64 like nsub (a literal 1 would compile a
                # second copy of _plant_steps)
                ok = _plant_steps(PP, gp, EJ, EA, active, engaged, q, qd, a, stuck, sdir,
                                  u_plant_prev, delta, nsub // nsub, DTQ[k], DF[k], has_force,
                                  S, SB)
            if ok:
                ok = _plant_steps(PP, gp, EJ, EA, active, engaged, q, qd, a, stuck, sdir, u,
                                  (dt - delta) / nsub, nsub, DTQ[k], DF[k], has_force, S, SB)
            for i in range(r):
                u_plant_prev[i] = u[i]
            if not ok:
                status = 2
                done = k
                break
    store_metrics(metrics, err, status, last_bad, done, dt, peak, min_mu, mu0, max_err,
                  last_mu, band)
    return status


@njit(cache=True, _nrt=False)
def _plant_coord(PP, kind, i, q, tip):
    """The plant's value of a planar coordinate (kinds of passivearm.model.planar_coords: tip x,
    tip y, joint angle, ...); tip holds the plant's tip position."""
    if kind == TIP_X:
        return tip[0]
    if kind == TIP_Y:
        return tip[1]
    return _other_coord(PP, kind, i, q, tip)


@njit(cache=True, _nrt=False)
def _other_coord(PP, kind, i, q, tip):
    if kind == JOINT:
        return q[i]
    if kind == RADIUS:
        return math.sqrt(tip[0] * tip[0] + tip[1] * tip[1])
    if kind == BEARING:
        return math.atan2(tip[1], tip[0])
    if kind == LINK:
        s = 0.0
        for j in range(i + 1):
            s += q[j]
        return s
    return math.nan


@njit(cache=True, nogil=True)
def hw_range_kernel(FS, I, engaged, Q0, QD0, X, ZS, ws, S, dt, nsub, N, BAND, MET, lo, hi):
    """Rollouts lo..hi - 1 of :func:`hw_batch_kernel` on one chunk's scratch ws, S."""
    # keep = False as a run-time bool, not the literal False: numba would compile a second
    # copy of hw_rollout_kernel for Literal[bool](False) instead of calling the one
    # rollout_effects compiles (the same code, one compilation)
    keep = lo > hi
    T = np.zeros(0)
    for m in range(lo, hi):
        q = Q0[m].copy()
        qd = QD0[m].copy()
        hw_rollout_kernel(FS[m], I, engaged, q, qd, X, ZS[m], ws, S, dt, nsub, N, BAND[m], keep,
                          T, MET[m])


def hw_batch_kernel(FS, I, engaged, Q0, QD0, X, ZS, dt, nsub, N, BAND, WS, SS, MET):
    """Rollout m of len(Q0) with its own record FS[m] (the controller's gains and reference,
    the plant's table and effect tables; the records share I: one layout), draws ZS[m] and
    band; metrics only (MET (M, 10)); in len(WS) chunks over the cores
    (:func:`hw_range_kernel` on threads, kernels.threads)."""
    run_chunks(lambda c, lo, hi: hw_range_kernel(
        FS, I, engaged, Q0, QD0, X, ZS, WS[c], SS[c], dt, nsub, N, BAND, MET, lo, hi),
        Q0.shape[0], WS.shape[0])


__all__ = ["V_DIFFERENCE", "V_KALMAN", "V_MEASURED", "hw_batch_kernel", "hw_range_kernel",
           "hw_rollout_kernel", "plant_scratch"]
