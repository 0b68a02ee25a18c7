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
#: columns of :data:`PUBLISHED` per board (criteria as published, rounded; robustness tests
#: in %)
PUBLISHED_COLUMNS = {
    "performance": ("controller", "swingup_time", "energy", "torque_cost",
                    "torque_smoothness", "velocity_cost", "score"),
    "robustness": ("controller", "model", "velocity_noise", "torque_noise",
                   "torque_response", "delay", "perturbation", "score"),
}
#: every v2 entry of the leaderboards (simulation, 2024-09-03), in the published order
PUBLISHED = {
    "pendubot": {
        "performance": (
            ("History SAC", 1.15, 7.67, 2.36, 0.007, 62.07, 0.682),
            ("AR-EAPO", 1.15, 7.72, 2.43, 0.01, 64.33, 0.659),
            ("evolsac", 0.71, 9.83, 4.37, 0.014, 58.15, 0.596),
            ("iLQR Riccati Gains", 4.13, 9.53, 1.25, 0.005, 211.34, 0.536),
            ("TVLQR", 4.13, 9.53, 1.26, 0.007, 211.12, 0.526),
            ("mcpilco", 1.14, 8.35, 2.42, 0.054, 114.26, 0.48),
            ("iLQR MPC stabilization", 4.12, 9.91, 1.77, 0.083, 211.98, 0.353)),
        "robustness": (
            ("AR-EAPO", 87.6, 81.0, 100.0, 100.0, 81.0, 98.0, 0.913),
            ("evolsac", 75.2, 57.1, 100.0, 100.0, 71.4, 68.0, 0.786),
            ("History SAC", 68.1, 47.6, 100.0, 100.0, 100.0, 46.0, 0.770),
            ("TVLQR", 62.9, 90.5, 100.0, 100.0, 42.9, 64.0, 0.767),
            ("iLQR MPC stabilization", 31.9, 90.5, 100.0, 100.0, 38.1, 44.0, 0.674),
            ("mcpilco", 24.8, 76.2, 61.9, 95.2, 28.6, 82.0, 0.614),
            ("iLQR Riccati Gains", 5.2, 38.1, 9.5, 85.7, 14.3, 0.0, 0.255)),
    },
    "acrobot": {
        "performance": (
            ("History SAC", 1.0, 8.08, 1.8, 0.01, 88.5, 0.655),
            ("AR-EAPO", 1.39, 8.32, 1.52, 0.008, 117.96, 0.633),
            ("evolsac", 0.96, 9.26, 2.71, 0.03, 96.56, 0.524),
            ("TVLQR", 4.05, 10.43, 1.87, 0.016, 105.83, 0.504),
            ("iLQR Riccati Gains", 4.04, 10.55, 1.98, 0.067, 106.49, 0.396),
            ("iLQR MPC stabilization", 4.86, 11.54, 2.68, 0.096, 110.4, 0.345),
            ("mcpilco", 1.45, 19.43, 3.22, 0.097, 253.59, 0.316)),
        "robustness": (
            ("History SAC", 58.1, 23.8, 100.0, 100.0, 90.5, 78.0, 0.751),
            ("AR-EAPO", 67.6, 28.6, 100.0, 100.0, 76.2, 64.0, 0.727),
            ("evolsac", 64.8, 23.8, 100.0, 100.0, 47.6, 76.0, 0.687),
            ("TVLQR", 48.1, 19.0, 100.0, 95.2, 23.8, 78.0, 0.607),
            ("iLQR MPC stabilization", 6.7, 9.5, 90.5, 52.4, 4.8, 42.0, 0.343),
            ("mcpilco", 9.0, 9.5, 19.0, 52.4, 4.8, 50.0, 0.241),
            ("iLQR Riccati Gains", 4.8, 9.5, 9.5, 52.4, 4.8, 2.0, 0.138)),
    },
}
#: the published v2 scores to beat, per board the best of :data:`PUBLISHED`: (score, entry)
PUBLISHED_BEST = {system: {board: max((row[-1], row[0]) for row in rows)
                           for board, rows in boards.items()}
                  for system, boards in PUBLISHED.items()}


def published_table(system: str) -> dict:
    """Every published v2 entry of ``system`` as {board: [{column: value}]}
    (:data:`PUBLISHED_COLUMNS`)."""
    return {board: [dict(zip(PUBLISHED_COLUMNS[board], row, strict=True)) for row in rows]
            for board, rows in PUBLISHED[system].items()}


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
