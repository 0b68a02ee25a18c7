"""The PID outer loop of docs/method.md eq (9) and its anti-windup bound, the one copy
(passivearm.control.pid.pid_acceleration and the compiled control steps both run it).

    z += (y_d - y) (t - t_prev)     (unless t_prev is NaN, dt <= 0 or saturated)
    |z| <= zlim = integral_limit / K_i   (per component; inf where K_i = 0 or no limit)
    ydd* = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)


def integral_bounds(ki, integral_limit: float, r: int) -> np.ndarray:
    """zlim (r,): the |z| bound of the anti-windup clamp, integral_limit / K_i (so that
    |K_i z| <= integral_limit, an acceleration), inf where K_i = 0 or the limit is inf."""
    if np.isfinite(integral_limit):
        return np.broadcast_to(np.where(ki > 0, integral_limit / np.maximum(ki, 1e-300),
                                        np.inf).astype(float), (r,)).copy()
    return np.full(r, np.inf)


@njit(cache=True, _nrt=False, inline="always")
def pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, y, yd, z, t_prev, saturated, ydd):
    """docs/method.md eq (9) in place (the one copy: the compiled control steps and
    :func:`passivearm.control.pid.pid_acceleration` run it):

        z += (y_d - y) (t - t_prev)   (unless t_prev is NaN, dt <= 0 or ``saturated``),
        z clipped to |z| <= zlim (per component, inf for none),
        ydd* = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z.

    Inputs (r,) arrays; z (r,) is updated; ydd (r,) is the output.
    """
    r = kp.shape[0]
    dt, advance = pid_advance(t, t_prev, saturated)
    for i in range(r):
        z[i], ydd[i] = pid_component(kp[i], kv[i], ki[i], zlim[i], dt, advance, y_d[i], yd_d[i],
                                     ydd_d[i], y[i], yd[i], z[i])


@njit(cache=True, _nrt=False, inline="always")
def pid_advance(t, t_prev, saturated):
    """(dt, advance) of :func:`pid_kernel`: dt = t - t_prev (0 if t_prev is NaN), and
    whether the integral advances (dt > 0 and not ``saturated``)."""
    dt = 0.0 if math.isnan(t_prev) else t - t_prev
    return dt, dt > 0 and not saturated


@njit(cache=True, _nrt=False, inline="always")
def pid_component(kp, kv, ki, zlim, dt, advance, y_d, yd_d, ydd_d, y, yd, z):
    """One component of :func:`pid_kernel` (scalars): returns (z, ydd*) after the period."""
    e = y_d - y
    if advance:
        z = z + e * dt
        if z > zlim:
            z = zlim
        elif z < -zlim:
            z = -zlim
    return z, ydd_d + kv * (yd_d - yd) + kp * e + ki * z
