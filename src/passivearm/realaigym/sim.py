"""The benchmark's simulation loop (``Simulator.controller_step``), every robustness effect
included:

    t_0 = 0, x_0 = (0, 0, 0, 0);  while t < 10:  (t accumulated, t += 0.002: 5000 steps)
        x_meas = X[max(0, i - n)] + N(0, diag(sigma_meas^2))         n = int(delay / dt)
        u      = controller(x_meas, t)
        u_app  = clip(u_prev + k (u - u_prev) + N(0, sigma_u^2) on the driven joint, +-limit)
        x      = RK4(x, u_app + p[:, int(t / dt)])                 p: perturbation (2, 5000)
        record t, x, u_app + p

``u_prev`` is the previous clipped torque (0 at the first step); nominally k = 1 and every
sigma, delay and p are 0, so u_app = clip(u, +-limit) (the passive joint's entry 0). The
record is cut to the shortest list, 5000 rows (t_i, x_i, u_i) with u_i applied over
[t_i, t_i+1] (the final state is dropped), as the benchmark's CSV.

A controller is any object with ``reset()`` and ``__call__(x (4,), t) -> u (2,)`` N m.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from passivearm.errors import InputError
from passivearm.realaigym.plant import DT, T_FINAL, Parameters, rk4_step

COLUMNS = ("time", "pos_meas1", "pos_meas2", "vel_meas1", "vel_meas2", "tau_con1", "tau_con2")


@dataclass(frozen=True)
class Effects:
    """The robustness board's effects (all off by default): ``delay`` s (positions and
    velocities), ``sigma_meas`` (4,) std of the measurement noise (rad, rad/s), ``sigma_u``
    N m on the driven joint before the clip, ``responsiveness`` k, ``perturbation`` (2, 5000)
    N m added after the clip (sampled at int(t / dt))."""

    delay: float = 0.0
    sigma_meas: tuple = (0.0, 0.0, 0.0, 0.0)
    sigma_u: float = 0.0
    responsiveness: float = 1.0
    perturbation: np.ndarray | None = None


@dataclass
class Trajectory:
    """A run: ``t`` (N,) s, ``x`` (N, 4) rad, rad/s (true state), ``u`` (N, 2) N m (applied),
    N = 5000; ``x_final`` (4,) the state after the last step."""

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    x_final: np.ndarray

    def write_csv(self, path) -> None:
        """The benchmark's ``sim_swingup.csv``: header :data:`COLUMNS`, values ``%.18e``."""
        data = np.column_stack([self.t, self.x, self.u])
        np.savetxt(path, data, fmt="%.18e", delimiter=",", header=",".join(COLUMNS),
                   comments="")


def read_csv(path) -> Trajectory:
    """A trajectory CSV of :meth:`Trajectory.write_csv` (or of the benchmark) back."""
    data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    return Trajectory(data[:, 0], data[:, 1:5], data[:, 5:7], data[-1, 1:5])


def simulate(controller, params: Parameters | None = None, effects: Effects | None = None,
             rng: np.random.Generator | None = None, x0=None) -> Trajectory:
    """Run ``controller`` on the plant ``params`` under ``effects`` (module doc); ``rng``
    draws the noise (needed only when a sigma is > 0)."""
    p = params or Parameters()
    e = effects or Effects()
    lim = p.limits
    act = p.actuated
    n_delay = int(e.delay / DT)
    sig = np.asarray(e.sigma_meas, dtype=float)
    noisy = bool(np.any(sig > 0) or e.sigma_u > 0)
    if noisy and rng is None:
        raise InputError("simulate: noise needs a numpy Generator; pass "
                         "rng=np.random.default_rng(seed)")
    pert = e.perturbation
    x = np.zeros(4) if x0 is None else np.array(x0, dtype=float)
    controller.reset()
    t = 0.0
    ts, xs, us = [t], [x], []
    u_prev = np.zeros(2)
    k = e.responsiveness
    while t < T_FINAL:
        i = len(xs) - 1
        xm = xs[i - n_delay] if i >= n_delay else xs[0]
        if rng is not None and np.any(sig > 0):  # rng is given whenever noisy
            xm = xm + rng.normal(0.0, 1.0, 4) * sig
        u = np.asarray(controller(xm, t), dtype=float)
        ua = u_prev + k * (u - u_prev) if k != 1.0 else u.copy()
        if rng is not None and e.sigma_u > 0:
            ua[act] += rng.normal(0.0, e.sigma_u)
        ua = np.clip(ua, -lim, lim)
        u_prev = ua
        if pert is not None:
            ua = ua + pert[:, min(int(t / DT), pert.shape[1] - 1)]
        x = rk4_step(p, x, ua)
        t += DT
        ts.append(t)
        xs.append(x)
        us.append(ua)
    n = min(len(ts), len(xs), len(us))
    return Trajectory(np.array(ts[:n]), np.array(xs[:n]), np.array(us[:n]), x)
