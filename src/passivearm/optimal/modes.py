"""Trajectory optimisation of an arm with braked passive joints over a sequence of brake modes.

A mode sequence m = 1 .. P assigns each phase the set L_m of passive joints its brakes hold
(the others are released). Phase m lasts T_m (a decision variable, T_m >= 0) and is cut into
N intervals of h_m = T_m / N. In phase m, with F the free joints (active and released),

    M_FF qdd_F + b_F = (S_a^T u)_F,     qdd_L = 0,  qd_L = 0          (rows of eq 1)
    lambda_L = M_LF qdd_F + b_L                                      (the brakes' torque, N m)

so a released joint gets no torque (its row of S_a^T u is zero) and a locked joint stays where
it is, held by the brake's reaction lambda_L, which must stay within the holding torque H.
Multiple shooting: nodes x_m,k = (q, qd) (2n,), motor torques u_m,k (r,) held over each
interval, RK4 with ``substeps`` steps per interval::

    min  sum_m T_m + w sum_m,k h_m |u_m,k / tau_max|^2
    s.t. x_1,0 = (q0, 0),  x_m,k+1 = Phi(x_m,k, u_m,k, h_m),  x_m,N = x_m+1,0   (continuity)
         qd_L(x_m,0) = 0 for the joints L_m locks,  |lambda_L| <= H at every node
         |u| <= margin tau_max,  q_lo <= q <= q_hi,  |qd| <= v_max,  0 <= T_m <= T_max
         final: tip(q) = goal (or q = q_goal),  qd = 0

on the project's own symbolic model (:func:`passivearm.model.symbolic.symbolic_arm`: M(q),
b(q, qd) in CasADi SX), solved with IPOPT. Each phase's interval is one SX function mapped
over its N intervals under a thin MX NLP (an inlined SX graph takes IPOPT's set-up tens of
seconds). The initial guess is a :class:`WarmStart`: any run with brakes (for example the
heuristic planner's, :func:`warm_from_run`) gives the mode sequence, the durations, the
states and the torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from passivearm.errors import ConfigError, OptimisationError


@dataclass(frozen=True)
class ModeOptions:
    """Settings of :func:`optimise_modes` (SI units).

    intervals : N, shooting intervals per phase; default 16.
    substeps : RK4 steps per interval; default 3.
    torque_margin : fraction of the motors' limit the plan may use (the rest is left to the
        feedback that tracks it); default 0.85.
    holding_torque : the brakes' holding torque H, N m, one value or one per brake (in the
        order of ``arm.actuation.brakes``); default inf (no bound).
    joint_limits : (n, 2) [lower, upper] rad; default the arm's ``joint_limits`` if it has
        them, else none.
    velocity_limit : |qd| bound, rad/s, one value or (n,); default none.
    regularisation : w of the torque term (module doc); default 1e-3.
    max_phase : T_max, longest phase, s; default 10.
    max_iter : IPOPT iterations; default 400.  tol : IPOPT tolerance; default 1e-8.
    """

    intervals: int = 16
    substeps: int = 3
    torque_margin: float = 0.85
    holding_torque: object = math.inf
    joint_limits: object = None
    velocity_limit: object = None
    regularisation: float = 1e-3
    max_phase: float = 10.0
    max_iter: int = 400
    tol: float = 1e-8

    def __post_init__(self):
        if not (isinstance(self.intervals, int) and 2 <= self.intervals <= 400):
            raise ConfigError(f"intervals must be an integer in 2..400, got {self.intervals!r}")
        if not (isinstance(self.substeps, int) and 1 <= self.substeps <= 50):
            raise ConfigError(f"substeps must be an integer in 1..50, got {self.substeps!r}")
        if not (0 < self.torque_margin <= 1):
            raise ConfigError(f"torque_margin must be in (0, 1], got {self.torque_margin}")
        h = np.asarray(self.holding_torque, float)
        if h.size == 0 or np.any(np.isnan(h)) or np.any(h <= 0):
            raise ConfigError(f"holding_torque must be positive (inf for none), got "
                              f"{self.holding_torque!r}")
        for name in ("regularisation", "max_phase", "tol"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0 and (name == "regularisation" or v > 0)):
                raise ConfigError(f"{name} must be finite and positive, got {v}")
        if not (isinstance(self.max_iter, int) and self.max_iter >= 1):
            raise ConfigError(f"max_iter must be a positive integer, got {self.max_iter!r}")


@dataclass(frozen=True)
class WarmStart:
    """An initial guess: ``modes`` (P,) tuples of locked joint names, ``durations`` (P,) s,
    and a sampled trajectory ``t`` (m,) s, ``x`` (m, 2n) (q rad, qd rad/s), ``u`` (m, r) N m
    from which the nodes are interpolated."""

    modes: tuple
    durations: np.ndarray
    t: np.ndarray
    x: np.ndarray
    u: np.ndarray


@dataclass(frozen=True)
class ModeTrajectory:
    """An optimised trajectory over a mode sequence (module doc).

    Attributes
    ----------
    joint_names : (n,).  active : indices of the motors.  modes : (P,) tuples of the joint
        names each phase locks.  durations : (P,) T_m, s.
    t : per phase, node times (N+1,) s.  x : per phase, nodes (N+1, 2n).  u : per phase,
        torques (N, r) N m held over each interval.  brake : per phase, the brakes' torque
        lambda_L at the nodes (N+1, |L_m|) N m.
    substeps : RK4 steps per interval.  goal : what the final node reaches (tip (2,) m or
        q (n,) rad).  cost : the NLP's objective.  iterations : IPOPT's count.
    """

    joint_names: tuple
    active: tuple
    modes: tuple
    durations: np.ndarray
    t: tuple
    x: tuple
    u: tuple
    brake: tuple
    substeps: int
    goal: np.ndarray
    cost: float
    iterations: int
    info: dict = field(default_factory=dict)

    @property
    def duration(self) -> float:
        """Total time sum T_m, s."""
        return float(np.sum(self.durations))

    @property
    def starts(self) -> np.ndarray:
        """(P+1,) phase boundary times, s."""
        return np.concatenate([[0.0], np.cumsum(self.durations)])

    def locked_mask(self, k: int) -> np.ndarray:
        """(n,) bool: the joints phase k locks."""
        return np.array([name in self.modes[k] for name in self.joint_names])

    def as_dict(self) -> dict:
        """Plain data (lists, numbers, strings)."""
        return {"joint_names": list(self.joint_names), "active": list(self.active),
                "modes": [list(m) for m in self.modes],
                "durations": np.asarray(self.durations).tolist(), "duration": self.duration,
                "t": [a.tolist() for a in self.t], "x": [a.tolist() for a in self.x],
                "u": [a.tolist() for a in self.u], "brake": [a.tolist() for a in self.brake],
                "substeps": self.substeps, "goal": np.asarray(self.goal).tolist(),
                "cost": self.cost, "iterations": self.iterations, "info": dict(self.info)}

    @classmethod
    def from_dict(cls, d: dict) -> ModeTrajectory:
        """The trajectory :meth:`as_dict` described (the same numbers)."""
        n2 = 2 * len(d["joint_names"])
        r = len(d["active"])
        return cls(tuple(d["joint_names"]), tuple(d["active"]),
                   tuple(tuple(m) for m in d["modes"]), np.asarray(d["durations"], float),
                   tuple(np.asarray(a, float) for a in d["t"]),
                   tuple(np.asarray(a, float).reshape(-1, n2) for a in d["x"]),
                   tuple(np.asarray(a, float).reshape(-1, r) for a in d["u"]),
                   tuple(np.asarray(a, float).reshape(len(t), -1)
                         for a, t in zip(d["brake"], d["t"], strict=True)),
                   int(d["substeps"]), np.asarray(d["goal"], float), float(d["cost"]),
                   int(d["iterations"]), dict(d.get("info", {})))


# -- the model ---------------------------------------------------------------------------------
class PhaseModel:
    """CasADi functions of one brake mode of ``arm`` (module doc): ``rhs`` (x, u) -> (xdot,
    lambda_L) and ``interval`` (x, u, h) -> x after ``substeps`` RK4 steps of h / substeps."""

    def __init__(self, sym, arm, locked_idx, substeps: int):
        import casadi as ca

        n, act = arm.n, list(arm.actuation.active)
        free = [i for i in range(n) if i not in locked_idx]
        x, u, h = ca.SX.sym("x", 2 * n), ca.SX.sym("u", len(act)), ca.SX.sym("h")
        dyn = sym.dynamics()
        M, b = dyn(x[:n], x[n:])
        tau = ca.SX.zeros(n)
        for k, a in enumerate(act):
            tau[a] = u[k]
        qdd_f = ca.solve(M[free, free], tau[free] - b[free])
        qdd = ca.SX.zeros(n)
        qd = ca.SX(x[n:])
        for k, i in enumerate(free):
            qdd[i] = qdd_f[k]
        for i in locked_idx:
            qd[i] = 0.0
        lam = (ca.mtimes(M[locked_idx, free], qdd_f) + b[locked_idx] if locked_idx
               else ca.SX.zeros(0))
        self.rhs = ca.Function("rhs", [x, u], [ca.vertcat(qd, qdd), lam])
        self.n, self.locked = n, tuple(locked_idx)
        xs, dt = x, h / substeps
        f = self.rhs
        for _ in range(substeps):
            k1 = f(xs, u)[0]
            k2 = f(xs + dt / 2 * k1, u)[0]
            k3 = f(xs + dt / 2 * k2, u)[0]
            k4 = f(xs + dt * k3, u)[0]
            xs = xs + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        self.interval = ca.Function("interval", [x, u, h], [xs])
        self.reaction = ca.Function("reaction", [x, u], [lam])

    def rk4(self, x, u, h, steps: int) -> np.ndarray:
        """x after ``steps`` RK4 steps of h / steps (numbers)."""
        dt = h / steps
        x = np.asarray(x, float)
        for _ in range(steps):
            k1 = np.array(self.rhs(x, u)[0]).ravel()
            k2 = np.array(self.rhs(x + dt / 2 * k1, u)[0]).ravel()
            k3 = np.array(self.rhs(x + dt / 2 * k2, u)[0]).ravel()
            k4 = np.array(self.rhs(x + dt * k3, u)[0]).ravel()
            x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x


def _locked_indices(arm, mode) -> tuple[int, ...]:
    names = list(arm.joint_names)
    out = []
    for j in mode:
        if j not in names:
            raise ConfigError(f"mode locks {j!r}, which is not a joint of the arm; joints: "
                              f"{names}")
        i = names.index(j)
        if i not in arm.actuation.brakes:
            raise ConfigError(f"mode locks {j!r}, which has no brake; braked joints: "
                              f"{[names[b] for b in arm.actuation.brakes]}")
        out.append(i)
    return tuple(sorted(out))


def _mode(arm, mode) -> tuple[str, ...]:
    return tuple(arm.joint_names[i] for i in _locked_indices(arm, mode))


def _vector(value, size, name) -> np.ndarray:
    v = np.asarray(value, float).reshape(-1)
    if v.size == 1:
        v = np.full(size, float(v[0]))
    if v.shape != (size,):
        raise ConfigError(f"{name} needs one value or {size}, got {v.size}")
    return v


# -- warm starts -------------------------------------------------------------------------------
def warm_from_run(result, arm=None) -> WarmStart:
    """The :class:`WarmStart` of a run with brakes (a :class:`~passivearm.sim.SimResult`):
    phases where the recorded brake mask changes, their durations, and the run's states and
    torques. A run that ends at rest after its last switch keeps that phase only up to the
    first sample at rest (the run's idle tail is not a phase to optimise)."""
    names = tuple(result.joint_names)
    lk = np.asarray(result.locked, bool)
    t = np.asarray(result.t, float)
    cut = np.flatnonzero(np.any(lk[1:] != lk[:-1], axis=1)) + 1
    bounds = np.concatenate([[0], cut, [len(t) - 1]])
    modes, durs = [], []
    for a, b in zip(bounds[:-1], bounds[1:], strict=True):
        modes.append(tuple(names[i] for i in np.flatnonzero(lk[a])))
        durs.append(float(t[b] - t[a]))
    # trim the last phase to its motion: up to the first sample after which the speed stays low
    speed = np.abs(result.qd).max(axis=1)
    a = bounds[-2]
    moving = np.flatnonzero(speed[a:] > 1e-3)
    if moving.size:
        durs[-1] = float(t[min(a + moving[-1] + 1, len(t) - 1)] - t[a])
    x = np.column_stack([result.q, result.qd])
    return WarmStart(tuple(modes), np.asarray(durs), t, x, np.asarray(result.tau, float))


def line_warm(arm, q0, q_goal, modes, duration: float = 0.5) -> WarmStart:
    """A :class:`WarmStart` that moves in a straight line in joint space from rest at q0 to
    rest at q_goal over ``duration`` s (smoothstep), the phases of ``modes`` of equal length."""
    q0, qg = np.asarray(q0, float), np.asarray(q_goal, float)
    t = np.linspace(0.0, duration, 101)
    x = t / duration
    s = x**3 * (10 - 15 * x + 6 * x * x)
    sd = 30 * x * x * (1 - x) ** 2 / duration
    q = q0 + s[:, None] * (qg - q0)
    qd = sd[:, None] * (qg - q0)
    P = len(modes)
    return WarmStart(tuple(modes), np.full(P, duration / P), t, np.column_stack([q, qd]),
                     np.zeros((len(t), arm.actuation.r)))


def _interp(t, values, tq):
    return np.column_stack([np.interp(tq, t, values[:, i]) for i in range(values.shape[1])])


# -- the optimiser -----------------------------------------------------------------------------
def optimise_modes(arm, q0, *, modes=None, tip=None, q_goal=None, warm: WarmStart | None = None,
                   options: ModeOptions | None = None, durations=None) -> ModeTrajectory:
    """Minimum-time trajectory of ``arm`` from rest at q0 over a brake mode sequence (module
    doc).

    Parameters
    ----------
    arm : an arm the symbolic model supports, with brakes on its passive joints and finite
        motor torque limits.
    q0 : (n,) start posture at rest, rad.
    modes : (P,) tuples of the joint names each phase locks; default ``warm.modes``.
    tip : (2,) tip goal of a planar arm, m; or ``q_goal`` (n,) rad: the final posture.
    warm : :class:`WarmStart` (default: a straight line from q0 to q_goal; with a tip goal a
        warm start is needed).
    options : :class:`ModeOptions`.  durations : (P,) initial phase durations, s (default
        the warm start's, else 0.5 s each).

    Returns
    -------
    ModeTrajectory

    Raises
    ------
    ConfigError : bad modes, goal or options.  OptimisationError : IPOPT did not converge
        (the message says how it ended and what to try).
    """
    from passivearm._optional import require

    ca = require("casadi", "codegen", "the brake-mode optimiser (passivearm.optimal)")
    from passivearm.model.symbolic import symbolic_arm

    opt = options or ModeOptions()
    n, act = arm.n, list(arm.actuation.active)
    r = len(act)
    q0 = np.asarray(q0, float).reshape(-1)
    if q0.shape != (n,) or not np.all(np.isfinite(q0)):
        raise ConfigError(f"q0 must be {n} finite joint angles, got {q0.tolist()}")
    if modes is None:
        if warm is None:
            raise ConfigError("give the mode sequence (modes=) or a warm start")
        modes = warm.modes
    modes = tuple(_mode(arm, m) for m in modes)
    if not modes:
        raise ConfigError("the mode sequence is empty; give at least one phase")
    if (tip is None) == (q_goal is None):
        raise ConfigError("give exactly one goal: tip=(x, y) or q_goal=(q1, ..., qn)")
    if tip is not None:
        goal = np.asarray(tip, float).reshape(-1)
        if goal.shape != (2,) or not hasattr(arm, "tip"):
            raise ConfigError("tip= is for planar arms: a goal (x, y) in m")
    else:
        goal = np.asarray(q_goal, float).reshape(-1)
        if goal.shape != (n,):
            raise ConfigError(f"q_goal needs {n} joint angles, got {goal.size}")
    if not np.all(np.isfinite(goal)):
        raise ConfigError(f"the goal {goal.tolist()} is not finite")
    tmax = np.asarray(arm.actuation.torque_limit, float)
    if not np.all(np.isfinite(tmax)):
        raise ConfigError("minimum-time optimisation needs finite motor torque limits; give "
                          "the arm a torque_limit")
    brakes = list(arm.actuation.brakes)
    hold = _vector(opt.holding_torque, len(brakes), "holding_torque") if brakes else np.zeros(0)
    lim = opt.joint_limits if opt.joint_limits is not None else getattr(arm, "joint_limits",
                                                                        None)
    lim = (np.tile([-np.inf, np.inf], (n, 1)) if lim is None else np.asarray(lim, float))
    if lim.shape != (n, 2):
        raise ConfigError(f"joint_limits must be (n, 2) = ({n}, 2), got {lim.shape}")
    vlim = (np.full(n, np.inf) if opt.velocity_limit is None
            else _vector(opt.velocity_limit, n, "velocity_limit"))
    N, P = opt.intervals, len(modes)
    sym = symbolic_arm(arm)
    models = {}
    for m in modes:
        if m not in models:
            models[m] = PhaseModel(sym, arm, _locked_indices(arm, m), opt.substeps)
    # -- the NLP --
    Xs = [ca.MX.sym(f"X{k}", 2 * n, N + 1) for k in range(P)]
    Us = [ca.MX.sym(f"U{k}", r, N) for k in range(P)]
    T = ca.MX.sym("T", P)
    g, lbg, ubg = [], [], []

    def eq(expr):
        g.append(ca.vec(expr))
        lbg.append(np.zeros(g[-1].shape[0]))
        ubg.append(np.zeros(g[-1].shape[0]))

    eq(Xs[0][:, 0] - np.concatenate([q0, np.zeros(n)]))
    J: Any = 0
    scale = ca.DM(1.0 / tmax)
    for k, m in enumerate(modes):
        pm = models[m]
        h = T[k] / N
        ends = pm.interval.map(N)(Xs[k][:, :N], Us[k], ca.repmat(h, 1, N))
        eq(ends - Xs[k][:, 1:])
        li = list(pm.locked)
        if li:
            eq(Xs[k][[n + i for i in li], 0])
            lam = pm.reaction.map(N + 1)(Xs[k], ca.horzcat(Us[k], Us[k][:, -1]))
            H = np.array([hold[brakes.index(i)] for i in li])
            if np.any(np.isfinite(H)):
                g.append(ca.vec(lam))
                lbg.append(np.tile(-H, N + 1))
                ubg.append(np.tile(H, N + 1))
        if k + 1 < P:
            eq(Xs[k][:, N] - Xs[k + 1][:, 0])
        J = J + T[k] + opt.regularisation * h * ca.sumsqr(ca.mtimes(ca.diag(scale), Us[k]))
    xe = Xs[-1][:, N]
    eq(xe[n:])
    if tip is not None:
        p_tip = sym.frame("tip")[0][:2]
        tipf = ca.Function("tip", [sym.q], [p_tip])
        eq(tipf(xe[:n]) - goal)
    else:
        eq(xe[:n] - goal)
    z = ca.vertcat(*[ca.vec(X) for X in Xs], *[ca.vec(U) for U in Us], T)
    nlp = {"x": z, "f": J, "g": ca.vertcat(*g)}
    solver = ca.nlpsol("modes", "ipopt", nlp, {
        "ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False,
        "ipopt.max_iter": opt.max_iter, "ipopt.tol": opt.tol,
        "ipopt.acceptable_tol": 1e-6, "ipopt.acceptable_iter": 10})
    # -- bounds --
    umax = opt.torque_margin * tmax
    xlo = np.concatenate([lim[:, 0], -vlim])
    xhi = np.concatenate([lim[:, 1], vlim])
    lbz = np.concatenate([np.tile(xlo, (N + 1) * P), np.tile(-umax, N * P), np.zeros(P)])
    ubz = np.concatenate([np.tile(xhi, (N + 1) * P), np.tile(umax, N * P),
                          np.full(P, opt.max_phase)])
    # -- the initial guess --
    if durations is not None:
        d0 = _vector(durations, P, "durations")
    elif warm is not None and len(warm.durations) == P:
        d0 = np.asarray(warm.durations, float)
    else:
        d0 = np.full(P, 0.5)
    d0 = np.clip(d0, 1e-3, opt.max_phase)
    starts = np.concatenate([[0.0], np.cumsum(d0)])
    x0s, u0s = [], []
    for k in range(P):
        tk = np.linspace(starts[k], starts[k + 1], N + 1)
        if warm is not None:
            # a warm start with another phase count: its motion (the sum of its phases,
            # not an idle tail) spread over these phases
            scale_t = (float(np.sum(warm.durations)) / starts[-1]
                       if len(warm.durations) != P else 1.0)
            tw = warm.t[0] + (tk - starts[0]) * scale_t
            xk = _interp(warm.t, warm.x, tw)
            uk = _interp(warm.t, warm.u, tw[:-1])
        else:
            if q_goal is None:
                raise ConfigError("a tip goal needs a warm start (warm=) to choose the posture")
            s = (tk / starts[-1])[:, None]
            xk = np.column_stack([(1 - s) * q0 + s * goal, np.zeros((N + 1, n))])
            uk = np.zeros((N, r))
        for i in _locked_indices(arm, modes[k]):
            xk[:, n + i] = 0.0
        x0s.append(xk)
        u0s.append(np.clip(uk, -umax, umax))
    z0 = np.concatenate([*(x.ravel() for x in x0s),  # column-major of (2n, N+1) = row of x
                         *(u.ravel() for u in u0s), d0])
    z0 = np.clip(z0, lbz, ubz)
    sol = solver(x0=z0, lbx=lbz, ubx=ubz, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    st = solver.stats()
    if not st["success"]:
        raise OptimisationError(
            f"the brake-mode trajectory optimisation did not converge ({st['return_status']} "
            f"after {st['iter_count']} iterations, modes {[list(m) for m in modes]}); try "
            "another warm start (the heuristic planner's run, warm_from_run), another mode "
            "sequence, more intervals, or a larger torque_margin")
    zs = np.array(sol["x"]).ravel()
    off = 0
    xs, us = [], []
    for _ in range(P):
        xs.append(zs[off:off + 2 * n * (N + 1)].reshape(N + 1, 2 * n))
        off += 2 * n * (N + 1)
    for _ in range(P):
        us.append(zs[off:off + r * N].reshape(N, r))
        off += r * N
    Ts = np.maximum(zs[off:off + P], 0.0)  # IPOPT's bound tolerance: -1e-8 is 0
    starts = np.concatenate([[0.0], np.cumsum(Ts)])
    ts, brake = [], []
    for k, m in enumerate(modes):
        ts.append(np.linspace(starts[k], starts[k + 1], N + 1))
        pm = models[m]
        ue = np.vstack([us[k], us[k][-1:]])
        brake.append(np.array([np.array(pm.reaction(xs[k][i], ue[i])).ravel()
                               for i in range(N + 1)]).reshape(N + 1, len(pm.locked)))
    return ModeTrajectory(tuple(arm.joint_names), tuple(act), modes, Ts, tuple(ts), tuple(xs),
                          tuple(us), tuple(brake), opt.substeps, goal, float(sol["f"]),
                          int(st["iter_count"]),
                          {"return_status": st["return_status"],
                           "torque_bound": umax.tolist(),
                           "holding_torque": hold.tolist()})


def dense(arm, traj: ModeTrajectory, dt: float):
    """The optimised trajectory rolled out at a fine step: the model's RK4 from each phase's
    first node with the phase's held torques, every interval cut into steps of at most
    ``dt`` s. Returns (t (m,) s, q (m, n), qd (m, n), qdd (m, n), u (m, r), phase (m,) int)."""
    from passivearm.model.symbolic import symbolic_arm

    sym = symbolic_arm(arm)
    n = arm.n
    T, Q, QD, QDD, U, PH = [], [], [], [], [], []
    for k, m in enumerate(traj.modes):
        pm = PhaseModel(sym, arm, _locked_indices(arm, m), 1)
        N = len(traj.u[k])
        h = traj.durations[k] / N
        steps = max(1, int(math.ceil(h / dt - 1e-9)))
        x = traj.x[k][0].copy()
        for i in range(N):
            u = traj.u[k][i]
            for s in range(steps):
                xdot = np.array(pm.rhs(x, u)[0]).ravel()
                T.append(traj.t[k][0] + (i + s / steps) * h)
                Q.append(x[:n])
                QD.append(x[n:])
                QDD.append(xdot[n:])
                U.append(u)
                PH.append(k)
                x = pm.rk4(x, u, h / steps, 1)
        if k == len(traj.modes) - 1:
            xdot = np.array(pm.rhs(x, traj.u[k][-1])[0]).ravel()
            T.append(traj.t[k][-1])
            Q.append(x[:n])
            QD.append(x[n:])
            QDD.append(np.zeros(n))
            U.append(traj.u[k][-1])
            PH.append(k)
    return (np.array(T), np.array(Q), np.array(QD), np.array(QDD), np.array(U),
            np.array(PH, dtype=np.int64))
