"""Batched evaluation: the singularity measure, the law and closed-loop rollouts over arrays.

The same compiled kernels as the single-state API (:mod:`passivearm.control.fast`, which
composes ``planar_mass_bias``, ``planar_coords_sc`` and ``coupling_law_kernel``) are run over
N states, split into chunks over the cores with numba ``prange``. For a planar arm:

    measure_batch(arm, ["y"], Q)        mu_k = det of the row-normalised [M_p; J_y](q_k)
    law_batch(arm, ["y"], Q, Qd, Ydd)   tau_k, qdd_k, mu_k of the stacked law (eq 8)
    rollout_batch(arm, ["y"], q0=..., target=...)   closed-loop rollouts and their metrics

Any other :class:`~passivearm.model.Arm` (URDF, MJCF) runs the same functions through its
``mass_and_bias`` and coordinates, one state at a time (correct, not fast).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba import njit, prange

from passivearm.control.fast import (
    _A,
    _B,
    _P,
    _QDD,
    _TA,
    _TAU,
    _TP,
    _WORK,
    _YD,
    _YDD,
    _ZERO,
    PlanarPlan,
    _coords,
    measure_from_ws,
    planar_law,
    planar_measure,
    planar_plan,
    workspace,
    ws_rows,
)
from passivearm.control.law import OK, SingularityPolicy, singularity_measure
from passivearm.coords.planar import planar_coords_sc
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.model.planar import planar_mass_bias


def _n_chunks(N: int) -> int:
    return max(1, min(N, 8 * numba.get_num_threads()))


def _locked_mask(arm, locked) -> np.ndarray:
    if locked is None:
        return np.zeros(arm.n, np.bool_)
    arr = np.asarray(locked)
    if arr.dtype == np.bool_ and arr.shape == (arm.n,):
        return arr.copy()
    mask = np.zeros(arm.n, np.bool_)
    for j in locked:
        mask[arm.joint_index(j)] = True
    return mask


def _states(arm, name, X, N=None) -> np.ndarray:
    X = np.ascontiguousarray(np.asarray(X, dtype=float))
    if X.ndim == 1 and X.shape[0] == arm.n:
        X = X[None, :]
    if X.ndim != 2 or X.shape[1] != arm.n or (N is not None and X.shape[0] != N):
        want = f"({N if N is not None else 'N'}, {arm.n})"
        raise NonFiniteError(f"{name} must have shape {want}, got {X.shape}")
    if not np.all(np.isfinite(X)):
        raise NonFiniteError(f"{name} has non-finite entries; give finite joint states")
    return X


# -- the measure over states -----------------------------------------------------------------
@njit(cache=True, _nrt=False)
def _measure_range(P, g, kinds, idx, passive, locked, Q, out, lo, hi, ws):
    for k in range(lo, hi):
        out[k] = planar_measure(P, g, kinds, idx, passive, locked, Q[k], ws)


@njit(cache=True, parallel=True)
def measure_points_kernel(P, g, kinds, idx, passive, locked, Q, out, wss):
    """out[k] = mu(Q[k]) for k < N, in len(wss) chunks over the cores."""
    nch = wss.shape[0]
    N = Q.shape[0]
    for c in prange(nch):
        _measure_range(P, g, kinds, idx, passive, locked, Q, out, c * N // nch,
                       (c + 1) * N // nch, wss[c])


@njit(cache=True, _nrt=False, error_model="numpy")
def _grid_rows(P, g, kinds, idx, passive, locked, q1, s1, c1, q2, qrest, out, j0, j1, ws, q):
    """Rows j0..j1 of the joint grid. M depends on q2.. only (rotating the whole arm about
    joint 1 changes no inertia), so it is computed once per row; the absolute angles are
    theta_k = q1 + phi_k with phi_k fixed along a row, so their sines come from the tables
    s1, c1 = sin, cos(q1) by the addition theorem."""
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    z = ws[base + _ZERO]
    for k in range(n):
        z[k] = 0.0
    for k in range(n - 2):
        q[2 + k] = qrest[k]
    work = ws[base + _WORK:base + _WORK + 4]
    sp = ws[base + _YD]   # sin phi_k (the rows are free here)
    cp = ws[base + _YDD]  # cos phi_k
    Jy = ws[3 * n:3 * n + r]
    tipJ = ws[3 * n + r:3 * n + r + 2]
    for j in range(j0, j1):
        q[0] = q1[0]
        q[1] = q2[j]
        planar_mass_bias(P, g, q, z, ws[0:n], ws[base + _B], work)
        ph = 0.0
        for k in range(n):
            if k > 0:
                ph += q[k]
            sp[k] = math.sin(ph)
            cp[k] = math.cos(ph)
        s = work[0]
        c = work[1]
        for i in range(q1.shape[0]):
            q[0] = q1[i]
            si = s1[i]
            ci = c1[i]
            for k in range(n):
                s[k] = si * cp[k] + ci * sp[k]
                c[k] = ci * cp[k] - si * sp[k]
            planar_coords_sc(P, kinds, idx, s, c, q, z, ws[base + _P], Jy, ws[base + _A],
                             ws[base + _TP], tipJ, ws[base + _TA])
            out[j, i] = measure_from_ws(passive, locked, ws, n, r)


@njit(cache=True, parallel=True)
def measure_grid_kernel(P, g, kinds, idx, passive, locked, q1, s1, c1, q2, qrest, out, wss,
                        qs):
    """out[j, i] = mu(q1[i], q2[j], *qrest), rows of q2 split into len(wss) chunks."""
    nch = wss.shape[0]
    m = q2.shape[0]
    for c in prange(nch):
        _grid_rows(P, g, kinds, idx, passive, locked, q1, s1, c1, q2, qrest, out, c * m // nch,
                   (c + 1) * m // nch, wss[c], qs[c])


def _chunk_ws(plan: PlanarPlan, N: int, parallel: bool) -> np.ndarray:
    nch = _n_chunks(N) if parallel else 1
    return np.zeros((nch, ws_rows(plan.n, plan.r), plan.n))


def measure_batch(arm, controlled, q, qd=None, *, locked=None, parallel: bool = True
                  ) -> np.ndarray:
    """mu_k = det of the row-normalised [M_p; J_y](q_k) for every state (dimensionless).

    Parameters
    ----------
    arm : the arm.  controlled : r coordinate names (or a CoordinateSet).
    q : (N, n) joint positions, rad.  qd : (N, n) or None; accepted for symmetry with
        :func:`law_batch` and checked, but the measure depends on q only.
    locked : joints held by locked brakes (their rows become unit constraint rows).
    parallel : use every core (numba threads); False runs one thread.

    Returns
    -------
    mu : (N,) in [-1, 1]; equal to :func:`passivearm.control.law.singularity_measure` of
    each state (to rounding).
    """
    Q = _states(arm, "q", q)
    if qd is not None:
        _states(arm, "qd", qd, Q.shape[0])
    lk = _locked_mask(arm, locked)
    plan = planar_plan(arm, controlled)
    out = np.empty(Q.shape[0])
    if plan is None:
        coords = _coords(arm, controlled)
        passive = arm.actuation.passive
        for k in range(Q.shape[0]):
            out[k] = singularity_measure(arm.mass_matrix(Q[k]), coords.jacobian(Q[k]),
                                         passive=passive, locked=lk)
        return out
    if Q.shape[0] == 0:
        return out
    wss = _chunk_ws(plan, Q.shape[0], parallel)
    args = (plan.P, plan.g, plan.kinds, plan.idx, plan.passive, lk, Q, out)
    if parallel:
        measure_points_kernel(*args, wss)
    else:
        _measure_range(*args, 0, Q.shape[0], wss[0])
    return out


def measure_grid_planar(arm, controlled, q1, q2, *, q_rest=None, locked=None,
                        parallel: bool = True) -> np.ndarray:
    """mu over the joint grid: out[j, i] = mu(q1[i], q2[j], *q_rest), shape (len(q2), len(q1)).

    The planar compiled path; see :func:`passivearm.analysis.singularity.measure_grid`.
    """
    q1 = np.ascontiguousarray(np.asarray(q1, float).reshape(-1))
    q2 = np.ascontiguousarray(np.asarray(q2, float).reshape(-1))
    rest = np.zeros(max(arm.n - 2, 0)) if q_rest is None else np.ascontiguousarray(
        np.asarray(q_rest, float).reshape(-1))
    if rest.shape != (arm.n - 2,):
        raise ConfigError(f"q_rest must give the other {arm.n - 2} joint angles, got "
                          f"{rest.size}")
    if not (np.all(np.isfinite(q1)) and np.all(np.isfinite(q2)) and np.all(np.isfinite(rest))):
        raise NonFiniteError("grid angles must be finite")
    lk = _locked_mask(arm, locked)
    out = np.empty((q2.size, q1.size))
    if out.size == 0:
        return out
    plan = planar_plan(arm, controlled)
    if plan is None:
        Q = np.empty((q2.size, q1.size, arm.n))
        Q[..., 0] = q1[None, :]
        Q[..., 1] = q2[:, None]
        Q[..., 2:] = rest
        return measure_batch(arm, controlled, Q.reshape(-1, arm.n), locked=lk,
                             parallel=parallel).reshape(out.shape)
    nch = max(1, min(q2.size, 8 * numba.get_num_threads())) if parallel else 1
    wss = np.zeros((nch, ws_rows(plan.n, plan.r), plan.n))
    qs = np.zeros((nch, plan.n))
    args = (plan.P, plan.g, plan.kinds, plan.idx, plan.passive, lk, q1, np.sin(q1),
            np.cos(q1), q2, rest, out)
    if parallel:
        measure_grid_kernel(*args, wss, qs)
    else:
        _grid_rows(*args, 0, q2.size, wss[0], qs[0])
    return out


# -- the law over states ---------------------------------------------------------------------
@njit(cache=True, _nrt=False)
def _law_range(P, g, kinds, idx, active, passive, locked, policy, threshold, damping, tau_max,
               Q, Qd, Ydd, tau, qdd, mu, status, lo, hi, ws):
    n = Q.shape[1]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    for k in range(lo, hi):
        m, s = planar_law(P, g, kinds, idx, active, passive, locked, policy, threshold,
                          damping, tau_max, Q[k], Qd[k], Ydd[k], ws)
        mu[k] = m
        status[k] = s
        for i in range(r):
            tau[k, i] = ws[base + _TAU, i]
        for i in range(n):
            qdd[k, i] = ws[base + _QDD, i]


@njit(cache=True, parallel=True)
def law_points_kernel(P, g, kinds, idx, active, passive, locked, policy, threshold, damping,
                      tau_max, Q, Qd, Ydd, tau, qdd, mu, status, wss):
    """The stacked law for every state, in len(wss) chunks over the cores."""
    nch = wss.shape[0]
    N = Q.shape[0]
    for c in prange(nch):
        _law_range(P, g, kinds, idx, active, passive, locked, policy, threshold, damping,
                   tau_max, Q, Qd, Ydd, tau, qdd, mu, status, c * N // nch,
                   (c + 1) * N // nch, wss[c])


class LawBatch(NamedTuple):
    """tau (N, r) N m; qdd (N, n) rad/s^2; measure (N,); singular (N,) bool (only under the
    ``"raise"`` policy: there tau and qdd are 0 instead of an exception)."""

    tau: np.ndarray
    qdd: np.ndarray
    measure: np.ndarray
    singular: np.ndarray


def law_batch(arm, controlled, q, qd, ydd, *, locked=None,
              policy: SingularityPolicy | None = None, parallel: bool = True) -> LawBatch:
    """The stacked coupling law (METHOD.md eq 8) for N states at once.

        [M_p; J_y] qdd = [-b_p; ydd - Jdot_y qd],   tau = M_a qdd + b_a

    Parameters
    ----------
    arm, controlled : as :class:`~passivearm.control.coupling.CouplingController`.
    q, qd : (N, n) states, rad and rad/s.  ydd : (N, r) (or (r,), broadcast) commanded
        accelerations of the controlled coordinates.
    locked : joints held by locked brakes.  policy : :class:`SingularityPolicy`.

    Returns
    -------
    :class:`LawBatch`; row k equals :func:`passivearm.control.law.coupling_law` of state k
    (states that would raise are flagged in ``singular``).
    """
    Q = _states(arm, "q", q)
    N = Q.shape[0]
    Qd = _states(arm, "qd", qd, N)
    r = arm.actuation.r
    Y = np.ascontiguousarray(np.broadcast_to(np.asarray(ydd, float).reshape(
        (-1, r) if np.ndim(ydd) > 1 else (r,)), (N, r)))
    if not np.all(np.isfinite(Y)):
        raise NonFiniteError("ydd has non-finite entries")
    policy = policy or SingularityPolicy()
    lk = _locked_mask(arm, locked)
    tmax = arm.actuation.torque_limit_array
    plan = planar_plan(arm, controlled)
    tau, qdd = np.zeros((N, r)), np.zeros((N, arm.n))
    mu, status = np.empty(N), np.zeros(N, np.int64)
    if plan is None:
        from passivearm.control.law import coupling_law_kernel

        coords = _coords(arm, controlled)
        act = np.array(arm.actuation.active, np.int64)
        pas = np.array(arm.actuation.passive, np.int64)
        n = arm.n
        A, A2, rhs = np.empty((n, n)), np.empty((n, n)), np.empty(n)
        for k in range(N):
            M, b = arm.mass_and_bias(Q[k], Qd[k])
            _, Jy, ay = coords.evaluate(Q[k], Qd[k])
            mu[k], status[k] = coupling_law_kernel(
                M, b, Jy, ay, Y[k], act, pas, lk, policy.code, policy.threshold,
                policy.damping, tmax, tau[k], qdd[k], A, A2, rhs)
        return LawBatch(tau, qdd, mu, status != OK)
    if N:
        wss = _chunk_ws(plan, N, parallel)
        args = (plan.P, plan.g, plan.kinds, plan.idx, plan.active, plan.passive, lk,
                policy.code, policy.threshold, policy.damping, tmax, Q, Qd, Y, tau, qdd, mu,
                status)
        if parallel:
            law_points_kernel(*args, wss)
        else:
            _law_range(*args, 0, N, wss[0])
    return LawBatch(tau, qdd, mu, status != OK)


__all__ = ["LawBatch", "PlanarPlan", "law_batch", "measure_batch", "measure_grid_planar",
           "planar_plan", "workspace"]
