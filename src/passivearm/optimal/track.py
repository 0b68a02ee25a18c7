"""Closed-loop execution of an optimised brake-mode trajectory: :class:`ModeTracker`.

Phase by phase, at the optimised times t_m, the brakes take the phase's mode (switched at the
first control instant at or after t_m), and the coupling law (eq 8, stacked form, the locked
rows qdd_L = 0 included) makes the controlled joints follow the optimised trajectory
(q*(t), qd*(t), qdd*(t)), the fine roll-out :func:`passivearm.optimal.modes.dense`, through
eq (9) without the integral:

    ydd = qdd*_y + K_v (qd*_y - qd_y) + K_p (q*_y - q_y),   K_v = 2 omega, K_p = omega^2

The controlled coordinates: in a phase that releases passive joints R, the released joints
and the last r - |R| motors (joint-space coupling); where the stacked law's measure |mu|
of that choice falls below ``mu_switch`` (the dynamic singularity band, where the motor
cannot accelerate the released joint) the motors themselves, which are always regular.
In a locked phase, the motors. After the last phase every brake locks and the motors hold
the final posture, their angle corrected for the passive angles actually reached: on a
planar arm with a tip goal, joint 1 turns by the bearing error of the tip,

    delta = atan2(g_y, g_x) - atan2(p_y, p_x),   p = tip(q*_end with the passive angles of q)

blended into the last locked phase (smoothstep) when it has one.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

import numpy as np

from passivearm.control.interface import ControlOutput, period_state
from passivearm.control.law import SingularityPolicy, coupling_law, singularity_measure
from passivearm.control.lqr import tvlqr_gains
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.errors import ConfigError, PassiveArmError
from passivearm.optimal.modes import (
    ModeOptions,
    ModeTrajectory,
    dense,
    line_warm,
    optimise_modes,
)


def tvlqr_phase(arm, traj: ModeTrajectory, k: int, plan, dt_c: float, Q, R, Qf):
    """Finite-horizon discrete TVLQR of phase k along the plan's fine roll-out sampled at the
    control instants t_i = t_k + i dt_c, i < M = ceil(T_k / dt_c)::

        K_i = (R + B_i^T P_i+1 B_i)^-1 B_i^T P_i+1 A_i,   P_i = Q + A_i^T P_i+1 (A_i - B_i K_i)

    from P_M = Qf, with A_i, B_i the Jacobians of one RK4 step of dt_c of the phase's
    dynamics (:class:`~passivearm.optimal.modes.PhaseModel`, the symbolic model) at the
    nominal (x_i, u_i), u held over the step; the recursion is
    :func:`passivearm.control.lqr.tvlqr_gains`. Returns (K (M, r, 2n), u* (M, r) N m)."""
    from passivearm._optional import require

    ca = require("casadi", "codegen", "the brake-mode tracker (passivearm.optimal)")
    from passivearm.model.symbolic import symbolic_arm
    from passivearm.optimal.modes import PhaseModel, _locked_indices

    pm = PhaseModel(symbolic_arm(arm), arm, _locked_indices(arm, traj.modes[k]), 1)
    n, r = arm.n, arm.actuation.r
    x, u = ca.SX.sym("x", 2 * n), ca.SX.sym("u", r)
    step = pm.interval(x, u, dt_c)
    AB = ca.Function("AB", [x, u], [ca.jacobian(step, x), ca.jacobian(step, u)])
    t0, T = plan.starts[k], traj.durations[k]
    M = max(1, int(math.ceil(T / dt_c - 1e-9)))
    us = np.empty((M, r))
    P = np.asarray(Qf, float)
    xs, uu = [], []
    for i in range(M):
        ti = t0 + i * dt_c
        q, qd, _ = plan.ref(ti)
        j = int(np.clip(np.searchsorted(plan.t, ti, side="right") - 1, 0, len(plan.t) - 1))
        xs.append(np.concatenate([q, qd]))
        uu.append(plan.u[j])
    A = np.empty((M, 2 * n, 2 * n))
    B = np.empty((M, 2 * n, r))
    for i in range(M):
        A[i], B[i] = (np.array(m) for m in AB(xs[i], uu[i]))
        us[i] = uu[i]
    Ks, _ = tvlqr_gains(A, B, Q, R, P)
    return Ks, us


#: TVLQR weights of the released phases (2-link arms): diag Q (q rad, qd rad/s), R (N m)^-2,
#: diag Q_f (the state when the brake locks: the passive joint's angle and speed weigh most)
LQR_WEIGHTS = ((100.0, 100.0, 1.0, 1.0), (1e-3,), (100.0, 1e6, 1.0, 1e4))


class _Plan:
    """A trajectory started at t0 s: its fine roll-out (absolute times), phase starts, end,
    final posture and its last phase that locks every brake (index or None)."""

    def __init__(self, arm, traj: ModeTrajectory, t0: float, dt: float, lqr=None):
        self.traj, self.t0 = traj, float(t0)
        t, self.q, self.qd, self.qdd, self.u, _ = dense(arm, traj, dt)
        self.t = t + self.t0
        self.starts = traj.starts + self.t0
        self.end = self.t0 + traj.duration
        self.q_end = self.q[-1].copy()
        last = [k for k in range(len(traj.modes)) if traj.durations[k] > 0]
        self.last_locked = (last[-1] if last and set(traj.modes[last[-1]]) == {
            arm.joint_names[i] for i in arm.actuation.brakes} else None)
        # TVLQR gains of the released phases: phase -> (K (M, r, 2n), u* (M, r)) at the
        # control instants starts[k] + i dt_c
        self.gains = {} if lqr is None else {
            k: tvlqr_phase(arm, traj, k, self, *lqr) for k in range(len(traj.modes))
            if traj.durations[k] > 0 and len(traj.modes[k]) < len(arm.actuation.brakes)}

    def phase_at(self, t: float) -> int:
        """Index of the phase running at t (len(modes) once the schedule is over)."""
        if t >= self.end - 1e-12:
            return len(self.traj.modes)
        k = int(np.searchsorted(self.starts, t, side="right")) - 1
        return min(max(k, 0), len(self.traj.modes) - 1)

    def ref(self, t):
        """(q*, qd*, qdd*) (n,) each at t: linear in the fine roll-out, copies."""
        t = min(max(t, self.t[0]), self.t[-1])
        i = int(np.clip(np.searchsorted(self.t, t) - 1, 0, len(self.t) - 2))
        a = (t - self.t[i]) / max(self.t[i + 1] - self.t[i], 1e-15)
        q = self.q[i] + a * (self.q[i + 1] - self.q[i])
        qd = self.qd[i] + a * (self.qd[i + 1] - self.qd[i])
        return q, qd, self.qdd[i].copy()


class TrackMemory(NamedTuple):
    """Explicit memory of :class:`ModeTracker`: pid (PIDMemory), controlled (tuple of joint
    indices now controlled), phase (index, P once holding), delta (rad, the bearing
    correction of joint 1, NaN until the last locked phase), peak (largest |tau| commanded,
    N m), events ((t, kind, controlled names, locked names, None), ...: kind ``"couple c.k"``
    or ``"lock c.k"`` for phase k of cycle c, ``"hold"``), blend ((t0, T, offset, rate) of the
    reference's blend after a switch of the controlled joints, or ()), plan (the running
    plan: the optimised trajectory or a correction cycle's), cycle (correction cycles)."""

    pid: PIDMemory
    controlled: tuple
    phase: int
    delta: float
    peak: float
    events: tuple
    blend: tuple = ()
    plan: Any = None
    cycle: int = 0


class ModeTracker:
    """Track a :class:`~passivearm.optimal.modes.ModeTrajectory` in closed loop (module doc):
    ``reset``, ``brake_command``, ``compute`` for :func:`passivearm.sim.simulate` and
    :func:`passivearm.sim.mujoco_engine.simulate_mujoco`.

    Parameters
    ----------
    arm : the controller's model (the arm the trajectory was optimised for).
    traj : the trajectory.  omega : feedback pole, rad/s; default 80 (omega dt = 0.08 at
        the 1 ms control period: keep omega dt <= 0.1).
    dt : step of the reference's roll-out, s; default 2.5e-4.
    mu_switch : |mu| below which a released phase controls the motors; default 0.1.
    tip : (2,) the tip goal (planar arms) for the final correction; default ``traj.goal`` if
        it is a tip goal.
    switch_blend : s over which a switch of the controlled joints inside a phase blends the
        new joints' reference (cubic Hermite) from their measured state into the plan.
    hold_blend : s over which the hold blends the bearing correction in when the plan ends
        in a released phase.

    The commanded torque is clipped to the motors' limit.
    """

    def __init__(self, arm, traj: ModeTrajectory, *, omega: float = 80.0, dt: float = 2.5e-4,
                 mu_switch: float = 0.1, tip=None, switch_blend: float = 0.1,
                 hold_blend: float = 0.08, tol_tip: float = 5e-5, max_cycles: int = 3,
                 options: ModeOptions | None = None, released: str = "tvlqr",
                 dt_control: float = 1e-3, lqr_weights=None):
        if released not in ("tvlqr", "coupling"):
            raise ConfigError(f"released must be 'tvlqr' or 'coupling', got {released!r}")
        if tuple(arm.joint_names) != tuple(traj.joint_names):
            raise ConfigError(f"the trajectory is for joints {list(traj.joint_names)}, the arm "
                              f"has {list(arm.joint_names)}")
        self.arm, self.traj = arm, traj
        self.mu_switch = float(mu_switch)
        self.switch_blend, self.hold_blend = float(switch_blend), float(hold_blend)
        self.tol_tip, self.max_cycles = float(tol_tip), int(max_cycles)
        self.options = options or ModeOptions()
        self.gains = PIDGains.critically_damped(omega, 1, integral=False)
        self.policy = SingularityPolicy("damped", 1e-3)
        self._dt = float(dt)
        self._active = tuple(arm.actuation.active)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        g = traj.goal if tip is None else np.asarray(tip, float)
        self.tip = g if (g.shape == (2,) and hasattr(arm, "tip")) else None
        w = LQR_WEIGHTS if lqr_weights is None else lqr_weights
        self._lqr: Any = (None if released == "coupling" else
                     (float(dt_control), np.diag(np.asarray(w[0], float)),
                      np.atleast_2d(np.asarray(w[1], float)),
                      np.diag(np.asarray(w[2], float))))
        self.released = released
        self.plan = _Plan(arm, traj, 0.0, self._dt, self._lqr)
        self.controlled = ()
        self.reference = None

    # -- helpers --------------------------------------------------------------------------
    def _mask(self, plan, k: int) -> np.ndarray:
        if k >= len(plan.traj.modes):
            m = np.zeros(self.arm.n, np.bool_)
            m[list(self.arm.actuation.brakes)] = True
            return m
        return plan.traj.locked_mask(k)

    def _delta(self, plan, q) -> float:
        """Bearing correction of joint 1 for the passive angles of q (module doc)."""
        if self.tip is None:
            return 0.0
        qe = plan.q_end.copy()
        qe[self._passive] = q[self._passive]
        p = self.arm.tip(qe)
        d = math.atan2(self.tip[1], self.tip[0]) - math.atan2(p[1], p[0])
        return (d + math.pi) % (2 * math.pi) - math.pi

    def _replan(self, t, q, mem):
        """A correction cycle from rest at q: release, couple, lock (module doc); None if the
        arm has no inverse kinematics or the optimiser fails."""
        arm = self.arm
        if self.tip is None or not hasattr(arm, "inverse_kinematics") or arm.n != 2:
            return None
        j = int(self._passive[0])
        try:
            qg = arm.inverse_kinematics(*self.tip, branch=1 if math.sin(q[j]) >= 0 else -1)
        except PassiveArmError:
            return None
        qg = q + (qg - q + math.pi) % (2 * math.pi) - math.pi
        locked = tuple(arm.joint_names[i] for i in arm.actuation.brakes)
        try:
            traj = optimise_modes(arm, q, tip=self.tip, q_goal=None, modes=((), locked),
                                  warm=line_warm(arm, q, qg, ((), locked)),
                                  options=self.options)
        except PassiveArmError:
            return None
        return _Plan(arm, traj, t, self._dt, self._lqr)

    def _choice(self, q, lk) -> tuple:
        released = [int(j) for j in self._passive if not lk[j]]
        act = list(self._active)
        if not released:
            return tuple(act)
        ctrl = tuple(released + act[len(released):])
        M = self.arm.mass_matrix(q)
        E = np.eye(self.arm.n)[list(ctrl)]
        mu = abs(singularity_measure(M, E, passive=self._passive, locked=lk))
        return ctrl if mu >= self.mu_switch else tuple(act)

    # -- the controller protocol -------------------------------------------------------------
    def reset(self) -> TrackMemory:
        """Fresh memory."""
        r = self.arm.actuation.r
        return TrackMemory(PIDMemory.zeros(r), (), 0, math.nan, 0.0, (), (), self.plan, 0)

    def brake_command(self, t, q, qd, memory: TrackMemory, locked):
        """The brake mask of the phase running at t (all brakes once the schedule is
        over), or None when the brakes are already so."""
        plan = memory.plan or self.plan
        mask = self._mask(plan, plan.phase_at(t))
        return None if np.array_equal(mask, np.asarray(locked, bool)) else mask

    def compute(self, t, q, qd, memory: TrackMemory, locked=None, saturated=False):
        """ControlOutput (tau (r,) N m, memory, mu) of one control period (module doc)."""
        n = self.arm.n
        q, qd, lk = period_state(t, q, qd, n, locked)
        mem = memory
        plan = mem.plan or self.plan
        k = plan.phase_at(t)
        hold = k >= len(plan.traj.modes)
        if (hold and mem.cycle < self.max_cycles and self.tip is not None
                and t - plan.end > self.hold_blend and np.abs(qd).max() < 1e-3
                and np.all(lk[list(self.arm.actuation.brakes)])
                and np.hypot(*(self.arm.tip(q) - self.tip)) > self.tol_tip):
            # at rest off the goal: a correction cycle from here
            new = self._replan(t, q, mem)
            mem = mem._replace(cycle=mem.cycle + 1)
            if new is not None:
                plan = new
                mem = mem._replace(plan=new, delta=math.nan, phase=-1)
                k = plan.phase_at(t)
                hold = k >= len(plan.traj.modes)
        qr, qdr, qddr = plan.ref(t)
        if hold:  # the plan's end, at rest
            qdr, qddr = np.zeros(n), np.zeros(n)
        if (hold or k == plan.last_locked) and math.isnan(mem.delta):
            mem = mem._replace(delta=self._delta(plan, q))
        if not math.isnan(mem.delta):
            d = mem.delta
            if hold and plan.last_locked is not None:
                s, sd, sdd = 1.0, 0.0, 0.0
            else:
                T0, T = ((plan.end, self.hold_blend) if hold else
                         (plan.starts[k], plan.traj.durations[k]))
                x = min(max((t - T0) / T, 0.0), 1.0)
                s = x ** 3 * (10 - 15 * x + 6 * x * x)
                sd = 30 * x * x * (1 - x) ** 2 / T
                sdd = 60 * x * (1 - x) * (1 - 2 * x) / T ** 2
                if x >= 1.0:
                    sd = sdd = 0.0
            a0 = self._active[0]
            qr[a0] += d * s
            qdr[a0] += d * sd
            qddr[a0] += d * sdd
        if not hold and k in plan.gains:
            ctrl = tuple(range(n))  # the whole state: TVLQR
        else:
            ctrl = tuple(self._active) if hold else self._choice(q, lk)
        if ctrl != mem.controlled or k != mem.phase:
            names = tuple(self.arm.joint_names[i] for i in ctrl)
            lkn = tuple(self.arm.joint_names[i] for i in np.flatnonzero(lk))
            blend: tuple = ()
            if k == mem.phase and not hold and k not in plan.gains:
                # a switch inside a phase (the band): start the new joints' reference from
                # where they are, blended into the plan over the switch's blend time
                c = list(ctrl)
                T = min(self.switch_blend, max(plan.starts[k + 1] - t, 1e-3) / 2)
                blend = (float(t), T, q[c] - qr[c], qd[c] - qdr[c])
            mem = mem._replace(pid=PIDMemory.zeros(len(ctrl)), controlled=ctrl, phase=k,
                               blend=blend, events=mem.events + (
                                   (float(t), "hold" if hold else (
                                       "lock" if len(lkn) == len(self.arm.actuation.brakes)
                                       else "couple") + f" {mem.cycle}.{k}", names, lkn,
                                    None),))
        if not hold and k in plan.gains:
            K, us = plan.gains[k]
            i = int(np.clip(round((t - plan.starts[k]) / self._lqr[0]), 0, len(us) - 1))
            e = np.concatenate([q - qr, qd - qdr])
            tau = np.clip(us[i] - K[i] @ e, -self._tmax, self._tmax)
            M = self.arm.mass_matrix(q)
            mu = singularity_measure(M, np.eye(n)[self._active], passive=self._passive,
                                     locked=lk)
            mem = mem._replace(peak=max(mem.peak, float(np.abs(tau).max())))
            return ControlOutput(tau, mem, mu)
        c = list(ctrl)
        if mem.blend:
            t0, T, o, od = mem.blend
            x = (t - t0) / T
            if x < 1.0:
                h00, h10 = 2 * x**3 - 3 * x**2 + 1, (x**3 - 2 * x**2 + x) * T
                d00, d10 = (6 * x**2 - 6 * x) / T, 3 * x**2 - 4 * x + 1
                e00, e10 = (12 * x - 6) / T**2, (6 * x - 4) / T
                qr[c] += o * h00 + od * h10
                qdr[c] += o * d00 + od * d10
                qddr[c] += o * e00 + od * e10
        ydd, pid = pid_acceleration(self.gains.for_size(len(c)), t, (qr[c], qdr[c], qddr[c]),
                                    q[c], qd[c], mem.pid, saturated)
        M, b = self.arm.mass_and_bias(q, qd)
        E = np.eye(n)[c]
        out = coupling_law(M, b, E, np.zeros(len(c)), ydd, passive=self._passive, locked=lk,
                           policy=self.policy, torque_limit=self._tmax)
        tau = np.clip(out.tau, -self._tmax, self._tmax)  # the motors' limit, never beyond
        mem = mem._replace(pid=pid, peak=max(mem.peak, float(np.abs(tau).max())))
        return ControlOutput(tau, mem, out.measure)

    def plan_at_end(self, memory: TrackMemory, t: float) -> bool:
        """Whether the running plan (the last correction cycle's) is over at t and no further
        correction cycle can start: holding for good."""
        plan = memory.plan or self.plan
        return t >= plan.end + 2 * self.hold_blend and (
            memory.cycle >= self.max_cycles or self.tip is None
            or memory.phase == len(plan.traj.modes))

    def phase_at(self, t: float) -> int:
        """Index of the optimised trajectory's phase at t (its phase count once over)."""
        return self.plan.phase_at(t)

    def __repr__(self):
        return (f"ModeTracker({len(self.traj.modes)} phases, {self.traj.duration:.3f} s, "
                f"modes {[list(m) for m in self.traj.modes]})")
