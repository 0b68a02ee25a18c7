"""Compiled closed-loop rollouts of the coupling controller on a planar arm, one and many
(the loop, its metrics and the specialisation on n; the readable API and the metrics' doc in
passivearm.sim.rollout and passivearm.analysis.batch).

    t_k = k dt_control,  k = 0 .. N - 1
    (y_d, yd_d, ydd_d) = reference(t_k)                    (reference_kernel)
    ydd* = eq (9),  tau = eq (8) stacked                   (planar_control_step)
    tau clipped to the torque limits; saturated -> integral frozen next period
                                                           (clip_torque)
    (q, qd) <- RK4 over dt_control with tau held          (planar_rk4_first)
"""

from __future__ import annotations

import math

from numba import njit, prange

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import copy_with_globals
from passivearm.kernels.control import planar_control_step
from passivearm.kernels.dynamics import planar_rk4_first
from passivearm.kernels.law import NONFINITE, OK
from passivearm.kernels.limits import clip_torque
from passivearm.kernels.metrics import default_band, store_metrics, track_sample
from passivearm.kernels.record import I_R, control_views
from passivearm.kernels.reference import reference_kernel
from passivearm.kernels.scratch import _B, _P, _TAU, _TP, rollout_ws, trace_views

METRICS = ("final_error", "settling_time", "peak_torque", "min_measure", "measure0", "steps",
           "status", "max_error", "last_measure", "band")


N_METRICS = len(METRICS)
#: length of the loop's own state at the head of the state vector S a chunked rollout
#: carries between calls (then the PID memory: :func:`state_size`, :func:`loop_memory`)
N_STATE = 12


def state_size(r: int) -> int:
    """Length of a rollout's state vector S: the loop's N_STATE, then the PID memory y_d,
    yd_d, ydd_d and z (r each)."""
    return N_STATE + 4 * r


@njit(cache=True, inline="always")
def loop_memory(S, r):
    """(Y (3, r): y_d, yd_d, ydd_d; z (r,)): the PID memory in the state vector S. The
    memory is state, beside the loop's: the parameter record is only read (stores into it
    would make the compiled loop load its parameters again after each one) and the
    workspace is the control step's (stores there would make it reload the memory)."""
    return (S[N_STATE:N_STATE + 3 * r].reshape((3, r)),
            S[N_STATE + 3 * r:N_STATE + 4 * r])


@njit(cache=True, _nrt=False, inline="always")
def loop_state_in(S, z, k0, band):
    """The loop's state at sample k0 from S (N_STATE,): fresh at k0 = 0 (z zeroed, the band
    given), else what the previous call left. Returns (t_prev, saturated, peak, min |mu|,
    |mu| at t = 0, max error, last error, last sample outside the band, status, samples
    done, last mu, band)."""
    if k0 == 0:
        for i in range(z.shape[0]):
            z[i] = 0.0
        S[0] = math.nan   # t_prev
        S[1] = 0.0        # saturated
        S[2] = 0.0        # peak
        S[3] = math.inf   # min |mu|
        S[4] = math.nan   # |mu| at t = 0
        S[5] = 0.0        # max error
        S[6] = math.nan   # error of the last sample
        S[7] = -1.0       # last sample outside the band
        S[8] = OK         # status
        S[9] = 0.0        # samples done
        S[10] = math.nan  # last mu
        S[11] = band
    return (S[0], S[1] != 0.0, S[2], S[3], S[4], S[5], S[6], int(S[7]), int(S[8]), int(S[9]),
            S[10], S[11])


@njit(cache=True, _nrt=False, inline="always")
def loop_state_out(S, metrics, dt, t_prev, saturated, peak, min_mu, mu0, max_err, err,
                   last_bad, status, done, last_mu, band):
    """Store the loop's state in S (:func:`loop_state_in`'s order) and the run's metrics
    so far in metrics (METRICS)."""
    S[0] = t_prev
    S[1] = 1.0 if saturated else 0.0
    S[2] = peak
    S[3] = min_mu
    S[4] = mu0
    S[5] = max_err
    S[6] = err
    S[7] = last_bad
    S[8] = status
    S[9] = done
    S[10] = last_mu
    S[11] = band
    store_metrics(metrics, err, status, last_bad, done, dt, peak, min_mu, mu0, max_err,
                  last_mu, band)


def _planar_rollout_kernel(F, I, locked, q, qd, S, W, dt, nsub, N, band, keep, T, metrics,
                           k0, k1):
    """Samples k0 <= k < min(k1, N) of one closed-loop run (module doc) of the controller in
    the parameter record F, I (kernels.record, read only); the state: q, qd (n,), advanced in
    place, locked (n,) bool the brakes, S (:func:`state_size`) the loop's state and the PID
    memory, carried between calls; W the workspace
    (:func:`~passivearm.kernels.scratch.rollout_workspace`). A run is one call with k0 = 0,
    k1 = N, or consecutive calls (k0 = 0, then k0 = the previous k1) that return to Python in
    between, so Ctrl-C acts between them. If ``keep``, row k of each signal of the trace block
    T (kernels.scratch.TRACE, the first TRACE_PLANAR: N samples) is sample k. metrics (10,)
    out (METRICS, of the run so far). Returns the status (OK while the run may go on).

    The record, the workspace and the trace block are unpacked here, once, and the loop
    (:func:`_planar_rollout_loop`, its global _ROLLOUT_LOOP) is a function of their views:
    compiled in one function with the unpacking, the same loop ran 12-15 % slower (the
    generated one, bit for bit the same instructions in the loop's LLVM IR; measured in one
    process, docs/performance.md "The parameter record").
    """
    n = q.shape[0]
    C = control_views(F, I)
    r = C[2].shape[0]
    ws, rk, tau_full, _, _ = rollout_ws(W, n, r)
    yref, z = loop_memory(S, r)
    return _ROLLOUT_LOOP(C, locked, q, qd, S, ws, rk, tau_full, yref, z,
                         trace_views(T, N if keep else 0, n, r), dt, nsub, N, band, keep,
                         metrics, k0, k1)


def _planar_rollout_loop(C, locked, q, qd, S, ws, rk, tau_full, yref, z, TV, dt, nsub, N,
                         band, keep, metrics, k0, k1):
    """The loop of :func:`_planar_rollout_kernel` on the record's fields C
    (kernels.record.control_views), the control step's workspace ws, the RK4's rk, tau_full
    (n,), the PID memory yref (3, r), z (r,) (views of S) and the trace's views TV
    (kernels.scratch.trace_views)."""
    # The one copy of the run. Its globals _CONTROL_STEP and _RK4_FIRST are the generic
    # control step and RK4 here; a copy may bind them to other pieces (numba freezes globals
    # as constants; tests/kernels/test_generated.py runs the loop on the generated pieces).
    n = q.shape[0]
    (P, g, kinds, _, active, _, _, _, _, _, tau_max, _, _, _, _, feedforward, ref_kind, R,
     _, _) = C
    r = kinds.shape[0]
    T_q, T_qd, T_tau, T_mu, T_y, T_ref, T_tip = TV
    base = 3 * n + r + 2
    h = dt / nsub
    y_d = yref[0]
    yd_d = yref[1]
    ydd_d = yref[2]
    (t_prev, saturated, peak, min_mu, mu0, max_err, err, last_bad, status, done, last_mu,
     band) = loop_state_in(S, z, k0, band)
    tau = ws[base + _TAU]
    y = ws[base + _P]
    if k0 == 0 and band < 0.0:  # default band: 2 % of max |y_d(t_end) - y(0)| (floor 1e-9)
        reference_kernel(ref_kind, R, (N - 1) * dt, y_d, yd_d, ydd_d)
        for i in range(r):
            tau_full[i] = y_d[i]
    kend = k1 if k1 < N else N
    if status != OK:
        kend = k0
    for k in range(k0, kend):
        t = k * dt
        reference_kernel(ref_kind, R, t, y_d, yd_d, ydd_d)
        if not feedforward:
            for i in range(r):
                ydd_d[i] = 0.0
        mu, status = _CONTROL_STEP(C, t, q, qd, locked, yref, z, t_prev, saturated, ws)
        t_prev = t
        last_mu = mu
        if status != OK:
            break
        if k == 0 and band < 0.0:
            band = default_band(tau_full, y, r)
        saturated = clip_torque(tau, tau_max, active, tau_full)  # the engines' clip
        err = 0.0
        for i in range(r):
            c = tau_full[active[i]]
            tau[i] = c
            if abs(c) > peak:
                peak = abs(c)
            e = abs(y_d[i] - y[i])
            if e > err:
                err = e
        max_err, last_bad, mu0, min_mu = track_sample(k, mu, err, band, max_err, last_bad,
                                                      mu0, min_mu)
        if keep:
            for i in range(n):
                T_q[k, i] = q[i]
                T_qd[k, i] = qd[i]
            for i in range(r):
                T_tau[k, i] = tau[i]
                T_y[k, i] = y[i]
                T_ref[k, i] = y_d[i]
            T_mu[k] = mu
            T_tip[k, 0] = ws[base + _TP, 0]
            T_tip[k, 1] = ws[base + _TP, 1]
        done = k + 1
        if k < N - 1:
            _RK4_FIRST(P, g, q, qd, tau_full, locked, h, nsub, rk, ws[0:n], ws[base + _B])
            for i in range(n):
                if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                    status = NONFINITE
            if status != OK:
                done = k  # as simulate(): the run so far excludes the diverging sample
                break
    loop_state_out(S, metrics, dt, t_prev, saturated, peak, min_mu, mu0, max_err, err,
                   last_bad, status, done, last_mu, band)
    return status


_CONTROL_STEP = planar_control_step


_RK4_FIRST = planar_rk4_first


#: the loop on the generic control step and RK4 (the generated loops:
#: kernels.straight.fast_rollout_kernel_for binds _ROLLOUT_LOOP to theirs)
planar_rollout_loop = njit(cache=True, _nrt=False)(copy_with_globals(
    _planar_rollout_loop, "planar_rollout_loop"))


_ROLLOUT_LOOP = planar_rollout_loop


planar_rollout_kernel = njit(cache=True, _nrt=False)(copy_with_globals(
    _planar_rollout_kernel, "planar_rollout_kernel"))

#: the rollout kernel that _rollout_range calls (the generated kernels' copies call theirs,
#: kernels.straight.fast_range_kernel_for)
_ROLLOUT_KERNEL = planar_rollout_kernel


def _rollout_range_py(FS, I, locked, Q0, QD0, S, W, dt, nsub, N, BAND, keep, TS, MET, lo,
                      hi):
    """Rollouts lo..hi - 1 of a batch on one chunk's state S and workspace W: rollout k from
    Q0[k], QD0[k] with its own record FS[k] (gains, reference, ...) and band BAND[k], its
    trace in TS[k] if ``keep``, its metrics in MET[k]."""
    n = Q0.shape[1]
    _, _, _, q, qd = rollout_ws(W, n, I[I_R])
    # k0 = 0 as a run-time int64, not the literal 0: numba would type a literal argument as
    # Literal[int](0) and compile a second copy of the whole rollout kernel for it; this way
    # the batch calls the copy that rollout() compiles (the same code, one compilation)
    k0 = lo - lo
    for k in range(lo, hi):
        for i in range(n):
            q[i] = Q0[k, i]
            qd[i] = QD0[k, i]
        j = k if keep else 0
        _ROLLOUT_KERNEL(FS[k], I, locked, q, qd, S, W, dt, nsub, N, BAND[k], keep, TS[j],
                        MET[k], k0, N)


_rollout_range = njit(cache=True, _nrt=False)(_rollout_range_py)


def rollout_batch_kernel_py(FS, I, locked, Q0, QD0, SS, WS, dt, nsub, N, BAND, keep, TS, MET):
    """Rollout k of len(Q0) with its own initial state and record FS[k] (the records share
    I: one layout), in len(WS) chunks over the cores (each chunk its own state SS[c] and
    workspace WS[c])."""
    nch = WS.shape[0]
    M = Q0.shape[0]
    for c in prange(nch):
        _rollout_range(FS, I, locked, Q0, QD0, SS[c], WS[c], dt, nsub, N, BAND, keep, TS, MET,
                       c * M // nch, (c + 1) * M // nch)


rollout_batch_kernel = njit(cache=True, parallel=True)(rollout_batch_kernel_py)
