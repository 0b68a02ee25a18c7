"""Compiled evaluation of the Step, Ramp and ConstantVelocity references (the one copy: the
classes of passivearm.control.reference evaluate this kernel).

A reference is packed as (kind, R), R a float vector (layouts in :func:`reference_kernel`).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)

REF_EXTERNAL, REF_STEP, REF_RAMP, REF_CONSTVEL = 0, 1, 2, 3


@njit(cache=True, _nrt=False, inline="always")
def reference_kernel(kind, R, t, y_d, yd_d, ydd_d):
    """y_d, yd_d, ydd_d (r,) at time t of a packed reference (:func:`pack_step`, :func:`pack_ramp`,
    :func:`pack_constant_velocity`).

    REF_STEP      R = [t0, has_initial, target (r), initial (r)]:
                  y_d = target if t >= t0 or no initial, else initial.
    REF_RAMP      R = [t0, rise_time, start (r), speed (r)]: up at speed until t0 + rise_time,
                  back down until t0 + 2 rise_time (velocity -speed), then hold.
    REF_CONSTVEL  R = [t0, start (r), velocity (r)]: start + velocity (t - t0) after t0.
    REF_EXTERNAL  the arrays are left as they are (filled by the caller).
    """
    r = y_d.shape[0]
    if kind == REF_EXTERNAL:
        return
    for i in range(r):
        yd_d[i] = 0.0
        ydd_d[i] = 0.0
    if kind == REF_STEP:
        use_target = t >= R[0] or R[1] == 0.0
        for i in range(r):
            y_d[i] = R[2 + i] if use_target else R[2 + r + i]
    elif kind == REF_RAMP:
        t0 = R[0]
        tr = t0 + R[1]
        te = t0 + 2 * R[1]
        for i in range(r):
            start = R[2 + i]
            speed = R[2 + r + i]
            if t < t0:
                y_d[i] = start
            elif t < tr:
                y_d[i] = start + speed * (t - t0)
                yd_d[i] = speed
            elif t < te:
                y_d[i] = start + speed * (te - t)
                yd_d[i] = -speed
            else:
                y_d[i] = start
    elif kind == REF_CONSTVEL:
        t0 = R[0]
        for i in range(r):
            if t < t0:
                y_d[i] = R[1 + i]
            else:
                y_d[i] = R[1 + i] + R[1 + r + i] * (t - t0)
                yd_d[i] = R[1 + r + i]


def _vec(v, r: int) -> np.ndarray:
    return np.broadcast_to(np.asarray(v, float), (r,))


def pack_step(target, initial, t0: float, r: int) -> tuple[int, np.ndarray]:
    """(REF_STEP, R) of a step to ``target`` at t0 (``initial`` before, None for none)."""
    init = np.zeros(r) if initial is None else _vec(initial, r)
    return REF_STEP, np.concatenate([[t0, initial is not None], _vec(target, r), init])


def pack_ramp(start, speed, rise_time: float, t0: float, r: int) -> tuple[int, np.ndarray]:
    """(REF_RAMP, R) of the up-and-back ramp (passivearm.control.reference.Ramp)."""
    return REF_RAMP, np.concatenate([[t0, rise_time], _vec(start, r), _vec(speed, r)])


def pack_constant_velocity(start, velocity, t0: float, r: int) -> tuple[int, np.ndarray]:
    """(REF_CONSTVEL, R) of start + velocity (t - t0) after t0."""
    return REF_CONSTVEL, np.concatenate([[t0], _vec(start, r), _vec(velocity, r)])


def evaluate_reference(kind: int, R: np.ndarray, t: float, r: int):
    """(y_d, yd_d, ydd_d), each a new (r,) array, of a packed reference at time t (s)."""
    y = np.empty(r)
    yd = np.empty(r)
    ydd = np.empty(r)
    reference_kernel(kind, R, float(t), y, yd, ydd)
    return y, yd, ydd
