"""Compiled single-state paths for the planar family: the measure, the law, one control step.

Each kernel here is a composition of the formula kernels, never a second copy of a formula:

    M, b            planar_mass_bias         (passivearm.model.planar)
    y, J_y, Jdot_y  planar_coords_sc         (passivearm.coords.planar; shares the sines)
    ydd* (eq 9)     pid_kernel               (this module; the readable twin is pid_acceleration)
    tau, qdd, mu    coupling_law_kernel      (passivearm.control.law)

All scratch lives in one float workspace ``ws`` of shape (ws_rows(n, r), n) laid out by
:func:`ws_rows`; the kernels are compiled without the numba runtime (no allocation, no
reference counting), so the cost at n = 2 is the arithmetic. The planar fast paths need
n >= 2 (a one-joint arm has nothing passive and runs the generic path).

:class:`FastPlanarStep` is the documented preallocated entry point for the Python API: one
object per controller, ``step(t, q, qd) -> tau`` in about a microsecond.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from passivearm.control.law import OK, build_stacked, coupling_law_kernel, solve_inplace
from passivearm.coords.planar import planar_coords_sc
from passivearm.model.planar import planar_mass_bias

# Row offsets in the workspace after M, A, A2 (3 n rows), J_y (r rows), tip J (2 rows).
_B, _WORK, _RHS, _TP, _TA, _P, _A, _QDD, _ZERO, _YDD, _TAU, _YD = (
    0, 1, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14)
_N_VEC = 15


def ws_rows(n: int, r: int) -> int:
    """Rows of the workspace of the kernels in this module: 3 n + r + 2 + 15 (width n)."""
    return 3 * n + r + 2 + _N_VEC


def workspace(n: int, r: int) -> np.ndarray:
    """A fresh workspace, shape (ws_rows(n, r), n), float64."""
    if n < 2:
        raise ValueError("the compiled planar paths need at least two joints")
    return np.zeros((ws_rows(n, r), n))


@njit(cache=True, _nrt=False, inline="always")
def planar_kinematics(P, g, kinds, idx, q, qd, ws):
    """M, b (planar_mass_bias) and y, J_y, Jdot_y qd (planar_coords_sc) into ``ws``, sharing
    the sines and cosines of the absolute link angles."""
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    M = ws[0:n]
    Jy = ws[3 * n:3 * n + r]
    tipJ = ws[3 * n + r:3 * n + r + 2]
    work = ws[base + _WORK:base + _WORK + 4]
    planar_mass_bias(P, g, q, qd, M, ws[base + _B], work)
    planar_coords_sc(P, kinds, idx, work[0], work[1], q, qd, ws[base + _P], Jy,
                     ws[base + _A], ws[base + _TP], tipJ, ws[base + _TA])


@njit(cache=True, _nrt=False, inline="always")
def measure_from_ws(passive, locked, ws, n, r):
    """mu = det of the row-normalised [M_p; J_y] from M and J_y already in ``ws``."""
    base = 3 * n + r + 2
    z = ws[base + _ZERO]
    for i in range(n):
        z[i] = 0.0
    A = ws[n:2 * n]
    rhs = ws[base + _RHS]
    build_stacked(ws[0:n], z, ws[3 * n:3 * n + r], z, z, passive, locked, A, rhs)
    return solve_inplace(A, rhs)


@njit(cache=True, _nrt=False, inline="always")
def planar_measure(P, g, kinds, idx, passive, locked, q, ws):
    """Singularity measure mu(q) (dimensionless, see passivearm.control.law) of a planar arm.

    q : (n,) rad.  ws : workspace (:func:`workspace`); its zero row is used as qd = 0.
    """
    n = q.shape[0]
    r = kinds.shape[0]
    z = ws[3 * n + r + 2 + _ZERO]
    for i in range(n):
        z[i] = 0.0
    planar_kinematics(P, g, kinds, idx, q, z, ws)
    return measure_from_ws(passive, locked, ws, n, r)


@njit(cache=True, _nrt=False, inline="always")
def pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, y, yd, z, t_prev, saturated, ydd):
    """METHOD.md eq (9) in place, the compiled twin of
    :func:`passivearm.control.pid.pid_acceleration`:

        z += (y_d - y) (t - t_prev)   (unless t_prev is NaN, dt <= 0 or ``saturated``),
        z clipped to |z| <= zlim (per component, inf for none),
        ydd* = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z.

    Inputs (r,) arrays; z (r,) is updated; ydd (r,) is the output.
    """
    r = kp.shape[0]
    dt = 0.0 if math.isnan(t_prev) else t - t_prev
    advance = dt > 0 and not saturated
    for i in range(r):
        e = y_d[i] - y[i]
        if advance:
            zi = z[i] + e * dt
            lim = zlim[i]
            if zi > lim:
                zi = lim
            elif zi < -lim:
                zi = -lim
            z[i] = zi
        ydd[i] = ydd_d[i] + kv[i] * (yd_d[i] - yd[i]) + kp[i] * e + ki[i] * z[i]


@njit(cache=True, _nrt=False, inline="always")
def planar_law(P, g, kinds, idx, active, passive, locked, policy, threshold, damping, tau_max,
               q, qd, ydd, ws):
    """The coupling law for one state: tau (r,) in ws's tau row, qdd (n,) in its qdd row.

    ydd : (r,) commanded acceleration of the controlled coordinates.
    Returns (mu, status) as :func:`~passivearm.control.law.coupling_law_kernel`.
    """
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    planar_kinematics(P, g, kinds, idx, q, qd, ws)
    return coupling_law_kernel(ws[0:n], ws[base + _B], ws[3 * n:3 * n + r], ws[base + _A],
                               ydd, active, passive, locked, policy, threshold, damping,
                               tau_max, ws[base + _TAU], ws[base + _QDD], ws[n:2 * n],
                               ws[2 * n:3 * n], ws[base + _RHS])


@njit(cache=True, _nrt=False, inline="always")
def planar_control_step(P, g, kinds, idx, active, passive, locked, policy, threshold, damping,
                        tau_max, kp, kv, ki, zlim, t, q, qd, y_d, yd_d, ydd_d, z, t_prev,
                        saturated, ws):
    """One step of :class:`~passivearm.control.coupling.CouplingController` (eq 9 + eq 8).

    M, b, y, J_y, Jdot_y qd at (q, qd); yd = J_y qd; ydd* from :func:`pid_kernel` (z (r,)
    updated in place); tau, qdd from the stacked law. tau is left in the workspace's tau row,
    y in its p row, ydd* in its ydd row. Returns (mu, status).
    """
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    planar_kinematics(P, g, kinds, idx, q, qd, ws)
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
    return coupling_law_kernel(ws[0:n], ws[base + _B], Jy, ws[base + _A], ydd, active,
                               passive, locked, policy, threshold, damping, tau_max,
                               ws[base + _TAU], ws[base + _QDD], ws[n:2 * n], ws[2 * n:3 * n],
                               ws[base + _RHS])


def row(n: int, r: int, name: str) -> int:
    """Index of the named vector row (``"tau"``, ``"qdd"``, ``"p"``, ``"ydd"``, ...) of ws."""
    names = {"b": _B, "rhs": _RHS, "p": _P, "a": _A, "qdd": _QDD, "ydd": _YDD, "tau": _TAU,
             "yd": _YD}
    return 3 * n + r + 2 + names[name]


__all__ = ["OK", "planar_control_step", "planar_kinematics", "planar_law", "planar_measure",
           "measure_from_ws", "pid_kernel", "row", "workspace", "ws_rows"]
