"""Compiled closed-loop rollouts of the coupling controller on URDF and MJCF arms, on terms
generated from the symbolic model at load time (passivearm.model.symbolic.chain; the
readable API in passivearm.sim.chain_rollout).

    t_k = k dt_control,  k = 0 .. N - 1
    (y_d, yd_d, ydd_d) = reference(t_k)               (reference_kernel)
    M, b, y, J_y, Jdot_y qd = terms(q, qd)            (generated for the arm and coordinates)
    ydd* = eq (9) (pid_kernel), tau = eq (8) stacked  (coupling_law_call)
    tau clipped to the torque limits; saturated -> integral frozen next period
    (q, qd) <- RK4 over dt_control with tau held (_substeps: the tableau of
    kernels.dynamics, rk4_stage and rk4_update), each stage's slope qdd (_slope):
      every joint free: qdd = acc(q, qd, tau) = M^-1 (tau - b) (generated: M, b and the
        unrolled LDL^T of M; the first stage of a period solve(M, tau - b) on the terms' M, b)
      a brake held or a joint on a stop: M, b = dyn(q, qd), constrained_qdd_n (the locked
        joints held) and, with joint stops (``use_stops``), each RK4 step holds the stops that
        push and puts the joints that crossed one back on it with the impact
        (kernels.dynamics.stop_hold_n, stop_crossings_n, impact_velocity: the built-in
        Simulator's stops, step for step)

The generated functions (terms, dyn, acc, solve) are numba ``cfunc`` of one arm, taking
float64 pointers (:func:`ptr`); the kernels take their addresses (``fa`` (4,) int64, in the
order :data:`TERMS`, :data:`DYN`, :data:`ACC`, :data:`SOLVE`) and call them there
(:func:`call_at`: an indirect call, never inlined), so :func:`chain_rollout_kernel` and
:func:`chain_step_kernel` are compiled once per machine for every arm, and a new arm
compiles only its own straight-line code. The law is called, not inlined
(kernels.law.coupling_law_call).

    chain_step_kernel: one control period from Python (``controller.fast()`` of a URDF or
    MJCF arm): terms, yd = J_y qd, then kernels.control.pid_law_kernel (reference, eq 9,
    the stacked law) on the packs of kernels.control.terms_law_kernel
"""

from __future__ import annotations

import math

from llvmlite import ir
from numba import njit, types
from numba.core import cgutils
from numba.core.errors import TypingError
from numba.extending import intrinsic

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.control import pid_law_kernel, terms_law_unpack
from passivearm.kernels.dynamics import (
    constrained_qdd_n,
    impact_velocity,
    rk4_stage,
    rk4_update,
    stop_crossings_n,
    stop_hold_n,
)
from passivearm.kernels.law import NONFINITE, OK, coupling_law_call
from passivearm.kernels.limits import clip_torque
from passivearm.kernels.pid import pid_kernel
from passivearm.kernels.reference import reference_kernel


@intrinsic
def ptr(typingctx, arr):
    """The address of a contiguous float64 array's first element, as ``float64*`` (the
    argument of the generated cfuncs). The arrays passed are whole rows or leading slices of
    C-contiguous scratch, so that the pointed-to elements are the array's."""
    if not isinstance(arr, types.Array) or arr.dtype != types.float64:
        raise TypingError("ptr takes a float64 array")

    def codegen(context, builder, signature, args):
        return context.make_array(arr)(context, builder, args[0]).data

    return types.CPointer(types.float64)(arr), codegen


#: the generated functions' places in the address array ``fa`` of the kernels
TERMS, DYN, ACC, SOLVE = 0, 1, 2, 3


@intrinsic
def call_at(typingctx, addr, args):
    """Call the C function ``void f(double *, ...)`` at address ``addr`` (int64) with the
    tuple of pointers ``args`` (:func:`ptr`): a generated cfunc of the arm, its address a
    run-time argument, so that the calling kernel is compiled (and cached) once for every
    arm."""
    if not (isinstance(addr, types.Integer) and isinstance(args, types.BaseTuple)
            and all(a == types.CPointer(types.float64) for a in args)):
        raise TypingError("call_at takes an int64 address and a tuple of float64 pointers")
    k = len(args)

    def codegen(context, builder, signature, llargs):
        fnty = ir.FunctionType(ir.VoidType(), [ir.DoubleType().as_pointer()] * k)
        fp = builder.inttoptr(llargs[0], fnty.as_pointer())
        builder.call(fp, cgutils.unpack_tuple(builder, llargs[1], k))
        return context.get_dummy_value()

    return types.void(addr, args), codegen


#: rows of the RK4 scratch RK of :func:`chain_rollout_kernel` (width n): :func:`_substeps`
RK_ROWS = 10

#: rows of the chain rollout's scratch W (width n): M, A, A2 (n rows each), J_y (r rows),
#: then vectors: b, ay, y, yd, ydd, tau, qdd, rhs, y_d, yd_d, ydd_d, z, tau_full (13 rows)
N_VEC = 13


def chain_scratch_rows(n: int, r: int) -> int:
    """Rows of the scratch W of :func:`chain_rollout_kernel` (width n)."""
    return 3 * n + r + N_VEC


@njit(cache=True, _nrt=False)
def _held_slope(fa, n, q, qd, tau_full, lk, kv, M, b, A):
    """kv (n,) <- qdd at (q, qd) with tau_full held and the joints ``lk`` held:
    constrained_qdd_n on dyn's M, b (a call: the loop's common path, every joint free, stays
    small)."""
    call_at(fa[DYN], (ptr(q), ptr(qd), ptr(M), ptr(b)))
    constrained_qdd_n(n, M, b, tau_full, lk, kv, A)


@njit(cache=True, _nrt=False, inline="always")
def _slope(fast, fa, n, q, qd, tau_full, lk, kv, M, b, A):
    """kv (n,) <- qdd at (q, qd) with tau_full held: acc's M^-1 (tau - b) when every joint is
    free (``fast``), else :func:`_held_slope` with the joints ``lk`` held."""
    if fast:
        call_at(fa[ACC], (ptr(q), ptr(qd), ptr(tau_full), ptr(kv)))
    else:
        _held_slope(fa, n, q, qd, tau_full, lk, kv, M, b, A)


@njit(cache=True, _nrt=False, inline="always")
def _substeps(fa, n, q, qd, tau_full, locked, h, nsub, have, use_stops, lower,
              upper, held, q_old, stops, t, M, b, A, rhs, RK):
    """The plant over one control period: ``nsub`` RK4 steps of h with tau_full held (the
    tableau of kernels.dynamics, rk4_stage and rk4_update; the slopes of :func:`_slope`).
    A step on which no brake is held and no joint rests on a stop runs on acc (every joint
    free); any other on dyn's M, b with the held joints. ``have``: M, b already hold M(q),
    b(q, qd) (the control step's terms at this state: the same generated expressions), so
    the first stage solves on them (solve, or constrained_qdd_n) instead of evaluating them
    again. With ``use_stops``, each step first holds the stops that push (stop_hold_n, whose
    held acceleration is the step's first slope) and puts the joints that crossed one back
    on it with the impact (kernels.dynamics: the built-in Simulator's stops, step for
    step). RK (RK_ROWS, n): the slopes k1v .. k4v and the stages' states (q2, v2), (q3, v3),
    (q4, v4), each in its own row, so that a stage's velocity is the next stage's slope of q
    where it lies (k1q = qd, k2q = v2, ...: no copies). Inlined into the rollout (its one
    caller): as a call of its own the Panda's period took 0.4 us (10 %) longer."""
    k1v, k2v, k3v, k4v = RK[0], RK[1], RK[2], RK[3]
    q2, v2, q3, v3, q4, v4 = RK[4], RK[5], RK[6], RK[7], RK[8], RK[9]
    braked = False
    for i in range(n):
        if locked[i]:
            braked = True
    for s in range(nsub):
        fast = not braked
        if use_stops:
            for i in range(n):
                if (q[i] <= lower[i] and qd[i] <= 0.0) or (q[i] >= upper[i] and qd[i] >= 0.0):
                    fast = False
                held[i] = False  # stop_hold_n sets them where a stop holds
                q_old[i] = q[i]  # an impact below changes qd only
        lk = held if use_stops else locked
        if fast:
            if have:
                for i in range(n):
                    rhs[i] = tau_full[i] - b[i]
                call_at(fa[SOLVE], (ptr(M), ptr(rhs), ptr(k1v)))
            else:
                call_at(fa[ACC], (ptr(q), ptr(qd), ptr(tau_full), ptr(k1v)))
        else:
            if not have:
                call_at(fa[DYN], (ptr(q), ptr(qd), ptr(M), ptr(b)))
            if use_stops:
                if stop_hold_n(n, M, b, tau_full, locked, lower, upper, q, qd, held, k1v,
                               A) > 0:
                    into = False
                    for i in range(n):
                        if held[i] and not locked[i] and qd[i] != 0.0:
                            into = True
                    if into:  # started on a stop, moving into it
                        impact_velocity(M, qd, held, rhs, A)
                        for i in range(n):
                            qd[i] = rhs[i]
                        call_at(fa[DYN], (ptr(q), ptr(qd), ptr(M), ptr(b)))  # b at the new velocity
                        constrained_qdd_n(n, M, b, tau_full, held, k1v, A)
            else:
                constrained_qdd_n(n, M, b, tau_full, lk, k1v, A)
        have = False
        rk4_stage(0.5 * h, q, qd, qd, k1v, q2, v2)
        _slope(fast, fa, n, q2, v2, tau_full, lk, k2v, M, b, A)
        rk4_stage(0.5 * h, q, qd, v2, k2v, q3, v3)
        _slope(fast, fa, n, q3, v3, tau_full, lk, k3v, M, b, A)
        rk4_stage(h, q, qd, v3, k3v, q4, v4)
        _slope(fast, fa, n, q4, v4, tau_full, lk, k4v, M, b, A)
        rk4_update(h, q, qd, v2, v3, v4)  # q first: it reads qd before its update
        rk4_update(h, qd, k1v, k2v, k3v, k4v)
        if use_stops and stop_crossings_n(n, lower, upper, q_old, q, qd, held,
                                          t + (s + 1) * h, stops) > 0:
            call_at(fa[DYN], (ptr(q), ptr(qd), ptr(M), ptr(b)))
            impact_velocity(M, qd, held, rhs, A)
            for i in range(n):
                qd[i] = rhs[i]


@njit(cache=True, _nrt=False)
def chain_rollout_kernel(fa, active, passive, locked, jscale, policy, threshold, damping,
                         tau_max, kp, kv, ki, zlim, feedforward, ref_kind, R, q, qd, dt, nsub,
                         N, W, RK, T_q, T_qd, T_tau, T_mu, T_y, T_ref, use_stops, lower,
                         upper, held, q_old, stops):
    """One closed-loop run (module doc) on the arm's generated cfuncs at the addresses ``fa``
    (passivearm.model.symbolic.chain.chain_terms); q, qd (n,) advanced in place, row k of T_q, T_qd
    (N, n), T_tau, T_y, T_ref (N, r), T_mu (N,) is sample k; RK (RK_ROWS, n) the RK4 slopes
    and stage states (:func:`_substeps`). With ``use_stops``: lower, upper (n,) the
    joints' ranges, held (n,) bool and q_old (n,) scratch, stops (4, n) the hits
    (kernels.dynamics.stop_crossings_n). Returns (status, samples done);
    status 0 ok, 1 dynamic singularity, 3 a torque beyond the bound (policy "raise"), 2
    non-finite state; on 1 and 3 the law's tau and M stay in W (the error's numbers)."""
    n = q.shape[0]
    r = active.shape[0]
    M = W[0:n]
    A = W[n:2 * n]
    A2 = W[2 * n:3 * n]
    Jy = W[3 * n:3 * n + r]
    v = 3 * n + r
    b, qdd, rhs, tau_full = W[v], W[v + 6], W[v + 7], W[v + 12]
    ay, y, yd, ydd, tau = W[v + 1, :r], W[v + 2, :r], W[v + 3, :r], W[v + 4, :r], W[v + 5, :r]
    y_d, yd_d, ydd_d, z = W[v + 8, :r], W[v + 9, :r], W[v + 10, :r], W[v + 11, :r]
    for i in range(r):
        z[i] = 0.0
    t_prev = math.nan
    saturated = False
    h = dt / nsub
    status = OK
    done = 0
    for k in range(N):
        t = k * dt
        for i in range(n):
            if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                status = NONFINITE
        if status != OK:
            break
        reference_kernel(ref_kind, R, t, y_d, yd_d, ydd_d)
        if not feedforward:
            for i in range(r):
                ydd_d[i] = 0.0
        call_at(fa[TERMS], (ptr(q), ptr(qd), ptr(M), ptr(b), ptr(y), ptr(Jy), ptr(ay)))
        for i in range(r):
            s = 0.0
            for j in range(n):
                s += Jy[i, j] * qd[j]
            yd[i] = s
        pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, y, yd, z, t_prev, saturated, ydd)
        t_prev = t
        mu, status = coupling_law_call(n, M, b, Jy, ay, ydd, active, passive, locked, jscale,
                                       policy, threshold, damping, tau_max, tau, qdd, A, A2, rhs)
        T_mu[k] = mu
        if status != OK:
            break
        saturated = clip_torque(tau, tau_max, active, tau_full)
        for i in range(r):
            tau[i] = tau_full[active[i]]
        for i in range(n):
            T_q[k, i] = q[i]
            T_qd[k, i] = qd[i]
        for i in range(r):
            T_tau[k, i] = tau[i]
            T_y[k, i] = y[i]
            T_ref[k, i] = y_d[i]
        done = k + 1
        if k == N - 1:
            break
        # M, b are still the terms' at (q, qd): the law reads them, never writes them
        _substeps(fa, n, q, qd, tau_full, locked, h, nsub, True, use_stops, lower,
                  upper, held, q_old, stops, t, M, b, A, rhs, RK)
    return status, done


@njit(cache=True, _nrt=False)
def chain_step_kernel(fa, q, qd, K, KI, W, t, t_prev, saturated, z, locked):
    """One control period of a URDF or MJCF arm on its generated terms (module doc): M, b,
    y, J_y, Jdot_y qd = terms(q, qd), yd = J_y qd, then pid_law_kernel (reference, eq 9,
    the stacked law eq 8). K, KI, W: the packs and scratch of
    kernels.control.terms_law_kernel (its layout; jp and S, the engine's plan, unused here);
    z (r,) updated in place. Returns (mu, status) of the law; tau in W as there."""
    (_, _, _, R, G, jscale, threshold, damping, active, passive, M, b, y, Jy, ay, yd, Y,
     WL) = terms_law_unpack(K, KI, W)
    n = M.shape[0]
    call_at(fa[TERMS], (ptr(q), ptr(qd), ptr(M), ptr(b), ptr(y), ptr(Jy), ptr(ay)))
    for i in range(y.shape[0]):
        s = 0.0
        for j in range(n):
            s += Jy[i, j] * qd[j]
        yd[i] = s
    return pid_law_kernel(M, b, Jy, ay, y, yd, KI[3], R, Y, KI[4] != 0, G, t, t_prev,
                          saturated, z, active, passive, locked, jscale, KI[5], threshold,
                          damping, WL)
