"""Independent closed-form references of the paper's arm (docs/method.md section 6), written
without passivearm: the stacked law in plain Python floats (the floor of a law written in
Python), and a numba rollout of the closed loop (eq 9 with the integral, the stacked law
solved as a 2 x 2 in closed form, RK4 at 1 ms whose stages need only the sine and cosine of
the relative angle, no fastmath). The benchmark checks both against passivearm first.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

M1, M2, L, D1, JM = 2.0, 1.0, 0.3, 2.2, 0.24


def _mb_py(q1, qd0, qd1):
    """M (m11, m12, m22) and b (b1, b2) of the paper's arm (docs/method.md section 6)."""
    c2, s2 = math.cos(q1), math.sin(q1)
    m11 = M1 * L * L / 3 + 4 / 3 * M2 * L * L + M2 * L * L * c2 + JM
    m12 = M2 * L * L / 3 + 0.5 * M2 * L * L * c2
    m22 = M2 * L * L / 3
    b1 = -M2 * L * L * s2 * qd0 * qd1 - 0.5 * M2 * L * L * s2 * qd1 * qd1 + D1 * qd0
    b2 = 0.5 * M2 * L * L * s2 * qd0 * qd0
    return m11, m12, m22, b1, b2


_mb = njit(cache=False)(_mb_py)


def python_law_y(q0, q1, qd0, qd1, ydd):
    """(tau, mu) of the stacked law controlling the tip's y (passive joint psi), floats."""
    m11, m12, m22, b1, b2 = _mb_py(q1, qd0, qd1)
    c1, s1 = math.cos(q0), math.sin(q0)
    c12, s12 = math.cos(q0 + q1), math.sin(q0 + q1)
    j0, j1 = L * (c1 + c12), L * c12
    w12 = qd0 + qd1
    ay = -L * (s1 * qd0 * qd0 + s12 * w12 * w12)
    nm = math.sqrt(m12 * m12 + m22 * m22)
    nj = math.sqrt(j0 * j0 + j1 * j1)
    a00, a01, a10, a11 = m12 / nm, m22 / nm, j0 / nj, j1 / nj
    r0, r1 = -b2 / nm, (ydd - ay) / nj
    det = a00 * a11 - a01 * a10
    x0 = (a11 * r0 - a01 * r1) / det
    x1 = (a00 * r1 - a10 * r0) / det
    return m11 * x0 + m12 * x1 + b1, det




@njit(cache=False)
def _acc(q1, v0, v1, tau):
    m11, m12, m22, b1, b2 = _mb(q1, v0, v1)
    det = m11 * m22 - m12 * m12
    r0, r1 = tau - b1, -b2
    return (m22 * r0 - m12 * r1) / det, (m11 * r1 - m12 * r0) / det


@njit(cache=False)
def numba_rollout_y(q0, q1, target, omega, duration, dt):
    """Final (q0, q1) of the closed loop: Step(target) in y from rest, kp, kv, ki of the
    triple pole at omega, sample and hold, RK4 at dt."""
    kp, kv, ki = 3 * omega * omega, 3 * omega, omega ** 3
    v0 = v1 = 0.0
    z = 0.0
    N = int(round(duration / dt)) + 1
    for k in range(N):
        c1, s1 = math.cos(q0), math.sin(q0)
        c12, s12 = math.cos(q0 + q1), math.sin(q0 + q1)
        y = L * (s1 + s12)
        j0, j1 = L * (c1 + c12), L * c12
        yd = j0 * v0 + j1 * v1
        e = target - y
        if k > 0:
            z += e * dt
        ydd = kv * (0.0 - yd) + kp * e + ki * z
        m11, m12, m22, b1, b2 = _mb(q1, v0, v1)
        w12 = v0 + v1
        ay = -L * (s1 * v0 * v0 + s12 * w12 * w12)
        nm = math.sqrt(m12 * m12 + m22 * m22)
        nj = math.sqrt(j0 * j0 + j1 * j1)
        a00, a01, a10, a11 = m12 / nm, m22 / nm, j0 / nj, j1 / nj
        r0, r1 = -b2 / nm, (ydd - ay) / nj
        det = a00 * a11 - a01 * a10
        x0 = (a11 * r0 - a01 * r1) / det
        x1 = (a00 * r1 - a10 * r0) / det
        tau = m11 * x0 + m12 * x1 + b1
        if k == N - 1:
            break
        h = dt
        k1a, k1b = _acc(q1, v0, v1, tau)
        k2a, k2b = _acc(q1 + 0.5 * h * v1, v0 + 0.5 * h * k1a, v1 + 0.5 * h * k1b, tau)
        u0, u1 = v0 + 0.5 * h * k1a, v1 + 0.5 * h * k1b
        k3a, k3b = _acc(q1 + 0.5 * h * u1, v0 + 0.5 * h * k2a, v1 + 0.5 * h * k2b, tau)
        w0, w1 = v0 + 0.5 * h * k2a, v1 + 0.5 * h * k2b
        k4a, k4b = _acc(q1 + h * w1, v0 + h * k3a, v1 + h * k3b, tau)
        x0_, x1_ = v0 + h * k3a, v1 + h * k3b
        q0 += h / 6 * (v0 + 2 * u0 + 2 * w0 + x0_)
        q1 += h / 6 * (v1 + 2 * u1 + 2 * w1 + x1_)
        v0 += h / 6 * (k1a + 2 * k2a + 2 * k3a + k4a)
        v1 += h / 6 * (k1b + 2 * k2b + 2 * k3b + k4b)
    return np.array([q0, q1])
