"""Swing-up by trajectory optimisation, TVLQR along it, LQR at the top.

Multiple shooting on the exact benchmark map (2 ms RK4 of the symbolic model,
:mod:`passivearm.realaigym.lqr`): K intervals of ``s`` steps; the driven joint's torque is
piecewise linear between the nodes u_k (held over each 2 ms step at its interpolated value,
so the 2 ms simulator reproduces the optimised states exactly)::

    min  sum_k [w_u u_k^2 + w_v |qd_k|^2 + w_e (qd_k,a u_k)^2] h + w_du sum_k (u_k+1 - u_k)^2
    s.t. x_0 = 0,  x_k+1 = Phi_s(x_k, u_k, u_k+1),  x_K = (pi, 0, 0, 0),  |u_k| <= 6 N m

(h = s dt; qd_a the driven joint's velocity: the energy criterion's |dq u|), solved with IPOPT
on CasADi (the intervals SX, mapped). The finite-horizon TVLQR along the 2 ms nominal
(x_i, u_i), i < N,

    K_i = (R + B_i^T P_i+1 B_i)^-1 B_i^T P_i+1 A_i,   P_i = Q + A_i^T P_i+1 (A_i - B_i K_i)

from P_N = the top LQR's P, gives u = clip(u_i - K_i (x - x_i)) for t < t_N and the top LQR
after.
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.control.lqr import tvlqr_gains as riccati_gains
from passivearm.errors import PlanningError
from passivearm.realaigym.lqr import (
    Q_TOP,
    R_TOP,
    LQRController,
    discrete_map,
    linearisation,
    wrap_error,
)
from passivearm.realaigym.plant import DT, GOAL, Parameters

#: default cost weights of the swing-up problem (module doc)
WEIGHTS = {"u": 1.0, "v": 0.05, "e": 0.02, "du": 2.0}


def optimise_swingup(params: Parameters | None = None, *, horizon: float = 2.0,
                     interval_steps: int = 25, weights: dict | None = None, warm=None,
                     max_iter: int = 500, x0=None) -> dict:
    """Solve the swing-up problem (module doc). ``warm``: a previous result to interpolate
    as the initial guess. ``x0`` (4,): the start instead of hanging at rest (a re-plan); the
    goal is then the top nearest to it (q1 = pi + 2 pi k, q2 = 2 pi m). Returns
    ``{"u_nodes" (K+1,), "x_nodes" (K+1, 4), "u" (N,) N m per 2 ms step, "x" (N+1, 4),
    "interval_steps", "horizon"}``; :class:`PlanningError` if IPOPT does not converge."""
    import casadi as ca

    p = params or Parameters()
    w = {**WEIGHTS, **(weights or {})}
    s = int(interval_steps)
    K = int(round(horizon / (s * DT)))
    h = s * DT
    step = discrete_map(p)
    x = ca.SX.sym("x", 4)
    ua, ub = ca.SX.sym("ua"), ca.SX.sym("ub")
    xn = x
    for j in range(s):
        xn = step(xn, ua + (ub - ua) * (j / s))
    interval = ca.Function("interval", [x, ua, ub], [xn])
    # the intervals are one SX function mapped over the horizon; the NLP around it is a thin
    # MX graph, so building the exact Hessian stays cheap (inlining 1000+ RK4 steps in one SX
    # graph takes IPOPT's set-up minutes)
    X = ca.MX.sym("X", 4, K + 1)
    U = ca.MX.sym("U", 1, K + 1)
    a = p.actuated
    ends = interval.map(K)(X[:, :K], U[:, :K], U[:, 1:])
    du = U[:, 1:] - U[:, :K]
    J = (h * (w["u"] * ca.sumsqr(U[:, :K]) + w["v"] * ca.sumsqr(X[2:, :K])
              + w["e"] * ca.sumsqr(X[2 + a, :K] * U[:, :K])) + w["du"] * ca.sumsqr(du))
    start = np.zeros(4) if x0 is None else np.asarray(x0, dtype=float)
    goal = GOAL.copy()
    goal[0] += 2 * math.pi * round((start[0] - math.pi) / (2 * math.pi))
    goal[1] += 2 * math.pi * round(start[1] / (2 * math.pi))
    g = [X[:, 0] - start, ca.vec(ends - X[:, 1:]), X[:, K] - goal]
    z = ca.vertcat(ca.vec(X), ca.vec(U))
    nlp = {"x": z, "f": J, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("swingup", "ipopt", nlp, {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False, "ipopt.max_iter": max_iter,
        "ipopt.tol": 1e-8, "ipopt.acceptable_tol": 1e-6})
    tk = np.linspace(0.0, horizon, K + 1)
    if warm is not None:
        tw = np.linspace(0.0, warm["horizon"], len(warm["u_nodes"]))
        x_guess = np.column_stack([np.interp(tk, tw, warm["x_nodes"][:, i]) for i in range(4)])
        u_guess = np.interp(tk, tw, warm["u_nodes"])
    else:
        frac = (tk / horizon)[:, None]
        x_guess = start + (goal - start) * frac
        u_guess = np.zeros_like(tk)
    z0 = np.concatenate([x_guess.ravel(), u_guess])
    lim = p.torque_limit
    lbz = np.concatenate([np.full(4 * (K + 1), -np.inf), np.full(K + 1, -lim)])
    ubz = np.concatenate([np.full(4 * (K + 1), np.inf), np.full(K + 1, lim)])
    sol = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=0.0, ubg=0.0)
    if not solver.stats()["success"]:
        raise PlanningError(f"swing-up optimisation did not converge "
                            f"({solver.stats()['return_status']}); try another horizon")
    zs = np.array(sol["x"]).ravel()
    x_nodes = zs[:4 * (K + 1)].reshape(K + 1, 4)
    u_nodes = zs[4 * (K + 1):]
    # the 2 ms torque sequence and its exact roll-out on the same map
    u = np.concatenate([u_nodes[k] + (u_nodes[k + 1] - u_nodes[k]) * np.arange(s) / s
                        for k in range(K)])
    xs = [start]
    for ui in u:
        xs.append(np.array(step(xs[-1], ui)).ravel())
    return {"u_nodes": u_nodes, "x_nodes": x_nodes, "u": u, "x": np.array(xs),
            "interval_steps": s, "horizon": K * h, "cost": float(sol["f"])}


def tvlqr_gains(params: Parameters, x, u, P_final, Q, R, *, with_cost: bool = False):
    """K_i (N, 1, 4) of the finite-horizon discrete TVLQR along x (N+1, 4), u (N,) from P_N =
    ``P_final`` (module doc); ``with_cost``: (K, P) with P_i (N + 1, 4, 4) the cost-to-go
    matrices (e^T P_i e is the tracking error's cost-to-go at step i)."""
    AB = linearisation(params)
    N = len(u)
    A, B = np.empty((N, 4, 4)), np.empty((N, 4, 1))
    for i in range(N):
        A[i], B[i] = (np.array(m) for m in AB(x[i], u[i]))
    Ks, Ps = riccati_gains(A, B, Q, R, P_final)  # the one recursion (control.lqr)
    return (Ks, Ps) if with_cost else Ks


class SwingUpController:
    """Trajectory optimisation + TVLQR + top LQR (module doc), built at construction.

    ``reset()``; ``__call__(x (4,), t) -> u (2,)`` N m (the driven joint's entry)."""

    def __init__(self, params: Parameters | None = None, *, horizon: float | None = None,
                 weights: dict | None = None, Q=Q_TOP, R=R_TOP, Q_track=None, R_track=None):
        self.params = p = params or Parameters()
        if horizon is None:
            horizon = 2.0 if p.system == "pendubot" else 2.0
        coarse = optimise_swingup(p, horizon=horizon, interval_steps=50, weights=weights)
        self.plan = optimise_swingup(p, horizon=horizon, interval_steps=10, weights=weights,
                                     warm=coarse)
        self.top = LQRController(p, Q=Q, R=R)
        self.Q_track = np.asarray(Q_TOP if Q_track is None else Q_track, float)
        self.R_track = np.asarray(R_TOP if R_track is None else R_track, float)
        self.K, self.P = tvlqr_gains(p, self.plan["x"], self.plan["u"], self.top.P,
                                     self.Q_track, self.R_track, with_cost=True)

    def reset(self) -> None:
        """No memory: nothing to reset."""

    def __call__(self, x, t) -> np.ndarray:
        p = self.params
        i = int(round(t / DT))
        if i >= len(self.plan["u"]):
            return self.top(x, t)
        return tvlqr_torque(p, self.plan["x"][i], self.plan["u"][i], self.K[i], x)


def tvlqr_torque(params: Parameters, x_ref, u_ref: float, K, x) -> np.ndarray:
    """u (2,) N m: clip(u_ref - K wrap(x - x_ref), +-limit) on the driven joint (module doc),
    K (1, 4), x_ref and x (4,)."""
    u = np.zeros(2)
    u[params.actuated] = np.clip(u_ref - (K @ wrap_error(x, x_ref))[0], -params.torque_limit,
                                 params.torque_limit)
    return u
