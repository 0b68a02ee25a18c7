"""Compiled closed-loop rollouts of the coupling controller on URDF and MJCF arms, on terms
generated from the symbolic model at load time (passivearm.model.symbolic.chain; the
readable API in passivearm.sim.chain_rollout).

    t_k = k dt_control,  k = 0 .. N - 1
    (y_d, yd_d, ydd_d) = reference(t_k)               (reference_kernel)
    M, b, y, J_y, Jdot_y qd = _TERMS(q, qd)           (generated for the arm and coordinates)
    ydd* = eq (9) (pid_kernel), tau = eq (8) stacked  (coupling_law_call)
    tau clipped to the torque limits; saturated -> integral frozen next period
    (q, qd) <- RK4 over dt_control with tau held (the stages of
    kernels.dynamics._rk4_body_n, its one source, copied with the derivative), qdd from
    _DYN(q, qd) = (M, b) with the locked joints held (constrained_qdd_n); with joint stops
    (``use_stops``), each RK4 step holds the stops that push and puts the joints that
    crossed one back on it with the impact (kernels.dynamics.stop_hold_n, stop_crossings_n,
    impact_velocity: the built-in Simulator's stops, step for step)

``_chain_rollout_py`` is the one source; :func:`chain_rollout_kernel` compiles a copy whose
globals _TERMS and _DYN are the generated functions of one arm (numba freezes them), named
after the hash of the generated source (its own entry in numba's cache). The law is called,
not inlined (kernels.law.coupling_law_call, compiled once for every arm): an inlined copy
made each new arm's first rollout compile in 20 s instead of 7 s, for 4 % of its period.
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import copy_with_globals
from passivearm.kernels.dynamics import (
    _rk4_body_n,
    constrained_qdd_n,
    impact_velocity,
    stop_crossings_n,
    stop_hold_n,
)
from passivearm.kernels.law import NONFINITE, OK, coupling_law_call
from passivearm.kernels.limits import clip_torque
from passivearm.kernels.pid import pid_kernel
from passivearm.kernels.reference import reference_kernel

#: rows of the chain rollout's scratch W (width n): M, A, A2 (n rows each), J_y (r rows),
#: then vectors: b, ay, y, yd, ydd, tau, qdd, rhs, y_d, yd_d, ydd_d, z, tau_full (13 rows)
N_VEC = 13


def chain_scratch_rows(n: int, r: int) -> int:
    """Rows of the scratch W of :func:`chain_rollout_kernel` (width n)."""
    return 3 * n + r + N_VEC


def _deriv(n, P, g, q, qd, tau_full, locked, qdd, M, b, A, work):
    """kernels.dynamics._planar_deriv_n's interface on the generated dynamics (P, g, work
    unused)."""
    _DYN(q, qd, M, b)  # noqa: F821  (a global of the compiled copies)
    constrained_qdd_n(n, M, b, tau_full, locked, qdd, A)


def _chain_rollout_py(active, passive, locked, jscale, policy, threshold, damping, tau_max, kp, kv,
                      ki, zlim, feedforward, ref_kind, R, q, qd, dt, nsub, N, W, RK, T_q, T_qd,
                      T_tau, T_mu, T_y, T_ref, use_stops, lower, upper, held, q_old, stops):
    """One closed-loop run (module doc); q, qd (n,) advanced in place, row k of T_q, T_qd
    (N, n), T_tau, T_y, T_ref (N, r), T_mu (N,) is sample k; RK (2 n + 14, n) the RK4
    workspace (kernels.scratch.planar_workspace). With ``use_stops``: lower, upper (n,) the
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
    P0 = W[0:1]  # unused by the chain's derivative (the planar RK4's P, g arguments)
    g0 = W[v]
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
        _TERMS(q, qd, M, b, y, Jy, ay)  # noqa: F821  (a global of the compiled copies)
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
        if not use_stops:
            _RK4(n, P0, g0, q, qd, tau_full, locked, h, nsub, RK, M, b, False)  # noqa: F821
            continue
        for s in range(nsub):
            _DYN(q, qd, M, b)  # noqa: F821  (a global of the compiled copies)
            if stop_hold_n(n, M, b, tau_full, locked, lower, upper, q, qd, held, qdd, A) > 0:
                into = False
                for i in range(n):
                    if held[i] and not locked[i] and qd[i] != 0.0:
                        into = True
                if into:  # started on a stop, moving into it
                    impact_velocity(M, qd, held, rhs, A)
                    for i in range(n):
                        qd[i] = rhs[i]
            for i in range(n):
                q_old[i] = q[i]
            _RK4(n, P0, g0, q, qd, tau_full, held, h, 1, RK, M, b, False)  # noqa: F821
            if stop_crossings_n(n, lower, upper, q_old, q, qd, held, t + (s + 1) * h,
                                stops) > 0:
                _DYN(q, qd, M, b)  # noqa: F821
                impact_velocity(M, qd, held, rhs, A)
                for i in range(n):
                    qd[i] = rhs[i]
    return status, done


_KERNELS = {}


def chain_rollout_kernel(terms, dyn, tag: str):
    """The rollout compiled for one arm: ``terms(q, qd, M, b, y, Jy, ay)`` and
    ``dyn(q, qd, M, b)`` numba functions (generated), ``tag`` a unique name (the hash of
    their source)."""
    k = _KERNELS.get(tag)
    if k is None:
        deriv = njit(cache=True, _nrt=False)(copy_with_globals(
            _deriv, f"chain_deriv_{tag}", _DYN=dyn))
        rk4 = njit(cache=True, _nrt=False)(copy_with_globals(
            _rk4_body_n.py_func, f"chain_rk4_{tag}", _planar_deriv_n=deriv))
        k = _KERNELS[tag] = njit(cache=True, _nrt=False)(copy_with_globals(
            _chain_rollout_py, f"chain_rollout_{tag}", _TERMS=terms, _RK4=rk4, _DYN=dyn))
    return k
