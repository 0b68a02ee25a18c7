"""The singularity measure and the coupling law over arrays of states, compiled and split
into chunks over the cores (numba ``prange``); readable API in passivearm.batch and
passivearm.analysis.singularity.

    measure_points_kernel   mu(Q[k]) for every state
    measure_grid_kernel     mu over a joint grid (q1 x q2, other joints fixed)
    law_points_kernel       tau, qdd, mu of the stacked law for every state
    workspace_map_kernel    mu at the IK solution of every tip position of a 2-link arm
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.law import measure_from_ws, planar_law, planar_measure
from passivearm.kernels.planar import planar_coords_sc_n, planar_ik2, planar_mass_bias_n
from passivearm.kernels.scratch import _A, _B, _P, _QDD, _TA, _TAU, _TP, _WORK, _YD, _YDD, _ZERO

#: the grid rows' M and b (once per row) as a call (kernels.cache.called) rather than
#: IR-inlined; the per-point coordinates and measure stay inlined (as calls they took 1.8 x
#: the run time of a readable grid)
_mass_bias_call = called(planar_mass_bias_n, "batch_mass_bias_call",
                         readonly=("P", "g", "q", "qd"))


@njit(cache=True, _nrt=False)
def _measure_range(P, g, kinds, idx, passive, locked, jscale, Q, out, lo, hi, ws):
    for k in range(lo, hi):
        out[k] = planar_measure(P, g, kinds, idx, passive, locked, jscale, Q[k], ws)


@njit(cache=True, parallel=True)
def measure_points_kernel(P, g, kinds, idx, passive, locked, jscale, Q, out, wss):
    """out[k] = mu(Q[k]) for k < N, in len(wss) chunks over the cores."""
    nch = wss.shape[0]
    N = Q.shape[0]
    for c in prange(nch):
        _measure_range(P, g, kinds, idx, passive, locked, jscale, Q, out, c * N // nch,
                       (c + 1) * N // nch, wss[c])


@njit(cache=True, _nrt=False)
def _grid_rows(P, g, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest, out, j0, j1, ws,
               q):
    """Rows j0..j1 of the joint grid (:func:`_grid_rows_n` with n = len(q))."""
    _grid_rows_n(q.shape[0], P, g, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest,
                 out, j0,
                 j1, ws, q)


@njit(cache=True, _nrt=False, inline="always")
def _grid_rows_n(n, P, g, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest, out, j0,
                 j1, ws,
                 q):
    """Rows j0..j1 of the joint grid, n given (a constant in the specialised copies).
    M depends on q2.. only (rotating the whole arm about
    joint 1 changes no inertia), so it is computed once per row; the absolute angles are
    theta_k = q1 + phi_k with phi_k fixed along a row, so their sines come from the tables
    s1, c1 = sin, cos(q1) by the addition theorem."""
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
        _mass_bias_call(n, P, g, q, z, ws[0:n], ws[base + _B], work)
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
            planar_coords_sc_n(n, P, kinds, idx, s, c, q, z, ws[base + _P], Jy, ws[base + _A],
                               ws[base + _TP], tipJ, ws[base + _TA])
            out[j, i] = measure_from_ws(passive, locked, jscale, ws, n, r)


def measure_grid_kernel_py(P, g, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest, out,
                           wss,
                           qs):
    """out[j, i] = mu(q1[i], q2[j], *qrest), rows of q2 split into len(wss) chunks."""
    nch = wss.shape[0]
    m = q2.shape[0]
    for c in prange(nch):
        _grid_rows(P, g, kinds, idx, passive, locked, jscale, q1, s1, c1, q2, qrest, out,
                   c * m // nch,
                   (c + 1) * m // nch, wss[c], qs[c])


measure_grid_kernel = njit(cache=True, parallel=True)(measure_grid_kernel_py)


@njit(cache=True, _nrt=False)
def _law_range(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold, damping,
               tau_max,
               Q, Qd, Ydd, tau, qdd, mu, status, lo, hi, ws):
    n = Q.shape[1]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    for k in range(lo, hi):
        m, s = planar_law(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold,
                          damping, tau_max, Q[k], Qd[k], Ydd[k], ws)
        mu[k] = m
        status[k] = s
        for i in range(r):
            tau[k, i] = ws[base + _TAU, i]
        for i in range(n):
            qdd[k, i] = ws[base + _QDD, i]


@njit(cache=True, parallel=True)
def law_points_kernel(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold, damping,
                      tau_max, Q, Qd, Ydd, tau, qdd, mu, status, wss):
    """The stacked law for every state, in len(wss) chunks over the cores."""
    nch = wss.shape[0]
    N = Q.shape[0]
    for c in prange(nch):
        _law_range(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold, damping,
                   tau_max, Q, Qd, Ydd, tau, qdd, mu, status, c * N // nch,
                   (c + 1) * N // nch, wss[c])


@njit(cache=True, _nrt=False)
def _workspace_rows(P, g, kinds, idx, passive, locked, jscale, xs, ys, branch, out, q1o, q2o, j0,
                    j1,
                    ws, q):
    l1 = P[0, 1]
    l2 = P[1, 1]
    nan = np.nan
    for j in range(j0, j1):
        for i in range(xs.shape[0]):
            if planar_ik2(l1, l2, xs[i], ys[j], branch, q):
                q1o[j, i] = q[0]
                q2o[j, i] = q[1]
                out[j, i] = planar_measure(P, g, kinds, idx, passive, locked, jscale, q, ws)
            else:
                q1o[j, i] = nan
                q2o[j, i] = nan
                out[j, i] = nan


@njit(cache=True, parallel=True)
def workspace_map_kernel(P, g, kinds, idx, passive, locked, jscale, xs, ys, branch, out, q1o,
                         q2o, wss,
                         qs):
    """mu at the IK solution of every (xs[i], ys[j]); NaN where unreachable."""
    nch = wss.shape[0]
    m = ys.shape[0]
    for c in prange(nch):
        _workspace_rows(P, g, kinds, idx, passive, locked, jscale, xs, ys, branch, out, q1o, q2o,
                        c * m // nch, (c + 1) * m // nch, wss[c], qs[c])
