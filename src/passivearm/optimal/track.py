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
from typing import NamedTuple

import numpy as np

from passivearm.control.interface import ControlOutput
from passivearm.control.law import SingularityPolicy, coupling_law, singularity_measure
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.optimal.modes import ModeTrajectory, dense


class TrackMemory(NamedTuple):
    """Explicit memory of :class:`ModeTracker`: pid (PIDMemory), controlled (tuple of joint
    indices now controlled), phase (index, P once holding), delta (rad, the bearing
    correction of joint 1, NaN until the last locked phase), peak (largest |tau| commanded,
    N m), events ((t, what, controlled names), ...)."""

    pid: PIDMemory
    controlled: tuple
    phase: int
    delta: float
    peak: float
    events: tuple


class ModeTracker:
    """Track a :class:`~passivearm.optimal.modes.ModeTrajectory` in closed loop (module doc):
    ``reset``, ``brake_command``, ``compute`` for :func:`passivearm.sim.simulate` and
    :func:`passivearm.sim.mujoco_engine.simulate_mujoco`.

    Parameters
    ----------
    arm : the controller's model (the arm the trajectory was optimised for).
    traj : the trajectory.  omega : feedback pole, rad/s; default 25.
    dt : step of the reference's roll-out, s; default 2.5e-4.
    mu_switch : |mu| below which a released phase controls the motors; default 0.1.
    tip : (2,) the tip goal (planar arms) for the final correction; default ``traj.goal`` if
        it is a tip goal.
    """

    def __init__(self, arm, traj: ModeTrajectory, *, omega: float = 25.0, dt: float = 2.5e-4,
                 mu_switch: float = 0.1, tip=None):
        if tuple(arm.joint_names) != tuple(traj.joint_names):
            raise ConfigError(f"the trajectory is for joints {list(traj.joint_names)}, the arm "
                              f"has {list(arm.joint_names)}")
        self.arm, self.traj = arm, traj
        self.mu_switch = float(mu_switch)
        self.gains = PIDGains.critically_damped(omega, 1, integral=False)
        self.policy = SingularityPolicy("damped", 1e-3)
        self._t, self._q, self._qd, self._qdd, _, self._ph = dense(arm, traj, dt)
        self.starts = traj.starts
        self.duration = traj.duration
        self._active = tuple(arm.actuation.active)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        g = traj.goal if tip is None else np.asarray(tip, float)
        self.tip = g if (g.shape == (2,) and hasattr(arm, "tip")) else None
        self.q_end = self._q[-1].copy()
        last = [k for k in range(len(traj.modes)) if traj.durations[k] > 0]
        self._last_locked = (last[-1] if last and set(traj.modes[last[-1]]) == {
            arm.joint_names[i] for i in arm.actuation.brakes} else None)
        self.controlled = ()
        self.reference = None

    # -- helpers --------------------------------------------------------------------------
    def phase_at(self, t: float) -> int:
        """Index of the phase running at t (len(modes) once the schedule is over)."""
        if t >= self.duration - 1e-12:
            return len(self.traj.modes)
        k = int(np.searchsorted(self.starts, t, side="right")) - 1
        return min(max(k, 0), len(self.traj.modes) - 1)

    def _mask(self, k: int) -> np.ndarray:
        if k >= len(self.traj.modes):
            m = np.zeros(self.arm.n, np.bool_)
            m[list(self.arm.actuation.brakes)] = True
            return m
        return self.traj.locked_mask(k)

    def _ref(self, t):
        t = min(max(t, self._t[0]), self._t[-1])
        i = int(np.clip(np.searchsorted(self._t, t) - 1, 0, len(self._t) - 2))
        a = (t - self._t[i]) / max(self._t[i + 1] - self._t[i], 1e-15)
        q = self._q[i] + a * (self._q[i + 1] - self._q[i])
        qd = self._qd[i] + a * (self._qd[i + 1] - self._qd[i])
        return q, qd, self._qdd[i].copy()

    def _delta(self, q) -> float:
        """Bearing correction of joint 1 for the passive angles of q (module doc)."""
        if self.tip is None:
            return 0.0
        qe = self.q_end.copy()
        qe[self._passive] = q[self._passive]
        p = self.arm.tip(qe)
        d = math.atan2(self.tip[1], self.tip[0]) - math.atan2(p[1], p[0])
        return (d + math.pi) % (2 * math.pi) - math.pi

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
        return TrackMemory(PIDMemory.zeros(r), (), 0, math.nan, 0.0, ())

    def brake_command(self, t, q, qd, memory: TrackMemory, locked):
        """The brake mask of the phase running at t (all brakes once the schedule is
        over), or None when the brakes are already so."""
        mask = self._mask(self.phase_at(t))
        return None if np.array_equal(mask, np.asarray(locked, bool)) else mask

    def compute(self, t, q, qd, memory: TrackMemory, locked=None, saturated=False):
        """ControlOutput (tau (r,) N m, memory, mu) of one control period (module doc)."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise NonFiniteError(f"state is not finite at t={t:g} s")
        n = self.arm.n
        lk = np.zeros(n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
        mem = memory
        k = self.phase_at(t)
        qr, qdr, qddr = self._ref(t)
        hold = k >= len(self.traj.modes)
        if (hold or k == self._last_locked) and math.isnan(mem.delta):
            mem = mem._replace(delta=self._delta(q))
        if not math.isnan(mem.delta):
            d = mem.delta
            if hold or self._last_locked is None:
                s, sd, sdd = 1.0, 0.0, 0.0
            else:
                T0, T = self.starts[k], self.traj.durations[k]
                x = min(max((t - T0) / T, 0.0), 1.0)
                s = x ** 3 * (10 - 15 * x + 6 * x * x)
                sd = 30 * x * x * (1 - x) ** 2 / T
                sdd = 60 * x * (1 - x) * (1 - 2 * x) / T ** 2
            a0 = self._active[0]
            qr, qdr, qddr = qr.copy(), qdr.copy(), qddr.copy()
            qr[a0] += d * s
            qdr[a0] += d * sd
            qddr[a0] += d * sdd
        if hold:
            qdr, qddr = np.zeros(n), np.zeros(n)
            ctrl = tuple(self._active)
        else:
            ctrl = self._choice(q, lk)
        if ctrl != mem.controlled or k != mem.phase:
            names = tuple(self.arm.joint_names[i] for i in ctrl)
            mem = mem._replace(pid=PIDMemory.zeros(len(ctrl)), controlled=ctrl, phase=k,
                               events=mem.events + ((float(t), "hold" if hold else
                                                     f"phase {k}", names),))
        c = list(ctrl)
        ydd, pid = pid_acceleration(self.gains.for_size(len(c)), t, (qr[c], qdr[c], qddr[c]),
                                    q[c], qd[c], mem.pid, saturated)
        M, b = self.arm.mass_and_bias(q, qd)
        E = np.eye(n)[c]
        out = coupling_law(M, b, E, np.zeros(len(c)), ydd, passive=self._passive, locked=lk,
                           policy=self.policy, torque_limit=self._tmax)
        tau = out.tau
        mem = mem._replace(pid=pid, peak=max(mem.peak, float(np.abs(tau).max())))
        return ControlOutput(tau, mem, out.measure)

    def __repr__(self):
        return (f"ModeTracker({len(self.traj.modes)} phases, {self.traj.duration:.3f} s, "
                f"modes {[list(m) for m in self.traj.modes]})")
