"""The benchmark's criteria and the v2 RealAI score (docs/optimal.md):

    S = success (1 - 1/5 sum_k tanh(pi c_k / n_k)),  k in time, energy, tau_cost,
        tau_smooth, vel_cost;  n = (20 s, 60, 20, 0.1, 400)

with, over N samples (sums i = 0 .. N-2, dt_i = t_{i+1} - t_i, j = joint)::

    c_energy    = sum_j sum_i |(q_j,i+1 - q_j,i) u_j,i|
    c_tau_cost  = sum_i u_i^T u_i dt_i          c_vel_cost = sum_i qd_i^T qd_i dt_i
    c_tau_smooth = sum_j std(diff(u_j))          (population std; the passive joint gives 0)
    c_time      = swing-up time by the height rule (:func:`swingup_time`)
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.realaigym.plant import Parameters, end_effector_height

CRITERIA = ("swingup_time", "energy", "torque_cost", "torque_smoothness", "velocity_cost")
NORMALISATION = {"swingup_time": 20.0, "energy": 60.0, "torque_cost": 20.0,
                 "torque_smoothness": 0.1, "velocity_cost": 400.0}
#: the published v2 scores to beat (leaderboards, 2024-09-03): (performance, robustness)
PUBLISHED_BEST = {"pendubot": {"performance": (0.682, "History SAC"),
                               "robustness": (0.913, "AR-EAPO")},
                  "acrobot": {"performance": (0.655, "History SAC"),
                              "robustness": (0.751, "History SAC")}}


def swingup_time(t, x, params: Parameters | None = None) -> float:
    """Height rule, has_to_stay: walk back from sample N-2 to 1 while y_ee > 0.9 (l1 + l2);
    the time of the earliest sample of that run, t[N-1] (failure) if sample N-2 is not up,
    inf if the record ends before 0.99 T."""
    p = params or Parameters()
    t = np.asarray(t, dtype=float)
    if t[-1] < 0.99 * 10.0:
        return math.inf
    up = end_effector_height(p, x) > 0.9 * (p.l1 + p.l2)
    n = len(t)
    if not up[n - 2]:
        return float(t[n - 1])
    i = n - 2
    while i > 1 and up[i - 1]:
        i -= 1
    return float(t[i])


def criteria(t, x, u, params: Parameters | None = None) -> dict:
    """Every criterion (module doc) of a record t (N,), x (N, 4), u (N, 2), plus ``success``
    (swing-up time < t[N-1]), ``max_torque`` and ``integrated_torque``."""
    t, x, u = (np.asarray(a, dtype=float) for a in (t, x, u))
    dt = np.diff(t)
    tsu = swingup_time(t, x, params)
    return {
        "swingup_time": tsu,
        "success": int(tsu < t[-1]),
        "energy": float(np.sum(np.abs(np.diff(x[:, :2], axis=0) * u[:-1]))),
        "torque_cost": float(np.sum(np.sum(u[:-1] ** 2, axis=1) * dt)),
        "torque_smoothness": float(np.sum(np.std(np.diff(u, axis=0), axis=0))),
        "velocity_cost": float(np.sum(np.sum(x[:-1, 2:] ** 2, axis=1) * dt)),
        "max_torque": float(np.max(np.abs(u))),
        "integrated_torque": float(np.sum(np.abs(u[:-1]) * dt[:, None])),
    }


def realai_score(c: dict) -> float:
    """The v2 score S (module doc) of a criteria dict (:func:`criteria`); 0 without success."""
    if not c["success"]:
        return 0.0
    s = sum(math.tanh(math.pi * c[k] / NORMALISATION[k]) for k in CRITERIA)
    return 1.0 - s / len(CRITERIA)
