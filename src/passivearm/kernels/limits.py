"""The motors' torque limits: the clip of every control period, once (the readable engines,
the hardware loop and the compiled rollouts all call it).

    tau_full[active_i] = min(max(tau_i, -tau_max_i), tau_max_i)   for each motor i,
    tau_full[j] = 0 on the other joints,
    saturated = any motor's torque changed (what freezes eq (9)'s integral next period)

tau (r,) N m (N on slide joints), tau_max (r,) > 0 (inf: no limit), active (r,) joint index of
each motor, tau_full (n,) out. A NaN torque passes through and counts as changed.
:func:`clip_value` is the clip of one number (the rollout under hardware effects applies it
for the actuator's limit too).
"""

from __future__ import annotations

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)


@njit(cache=True, _nrt=False, inline="always")
def clip_value(t, m):
    """t clipped to [-m, m] (m >= 0, inf: no limit); a NaN passes through."""
    if t > m:
        return m
    if t < -m:
        return -m
    return t


@njit(cache=True, _nrt=False, inline="always")
def clip_torque(tau, tau_max, active, tau_full):
    """Clip tau to +-tau_max into tau_full at the motors' joints (module doc); returns
    whether any torque was clipped (saturated)."""
    for j in range(tau_full.shape[0]):
        tau_full[j] = 0.0
    saturated = False
    for i in range(tau_max.shape[0]):
        t = tau[i]
        c = clip_value(t, tau_max[i])
        if c != t:
            saturated = True
        tau_full[active[i]] = c
    return saturated
