"""The brake point-to-point executor: :class:`PTPController` (``brake_command`` and
``compute``, explicit memory :class:`PTPMemory`) runs a plan in
:func:`passivearm.simulate`, on MuJoCo or on hardware, re-planning from the state
reached.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import NamedTuple

import numpy as np

from passivearm.control.interface import ControlOutput, period_state
from passivearm.control.law import (
    SingularityPolicy,
    coupling_law_kernel,
)
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.control.reference import Step
from passivearm.errors import (
    DynamicSingularityError,
    PlanningError,
)
from passivearm.motion.ptp.options import PTPOptions
from passivearm.motion.ptp.plan import PTPPlan, Segment
from passivearm.motion.ptp.planner import (
    _check_arm,
    _check_goal,
    _Coords,
    _mass_bias,
    _measure,
    _names,
    _passive_measure,
    _scan,
    _speed_scale,
    _wrap_near,
    active_goal,
    plan_ptp,
    segment_choices,
    segment_locks,
)
from passivearm.motion.reference import Quintic

_NO_SCALES: dict[int, np.ndarray] = {}


def _no_scales(r: int) -> np.ndarray:
    """zeros (r,), read-only like a CouplingController's row scales (measure_scales), so
    coupling_law_kernel compiles one signature for both callers (not a second for a writable
    array)."""
    z = _NO_SCALES.get(r)
    if z is None:
        z = _NO_SCALES[r] = np.zeros(r)
        z.flags.writeable = False
    return z


# -- the executor ----------------------------------------------------------------------------
class PTPMemory(NamedTuple):
    """Explicit memory of :class:`PTPController`.

    plan : the current cycle's segments (tuple) or None before the first call.
    seg : index of the running segment.  t0 : its start time (NaN until entered), s.
    choice : index into the segment's controlled-coordinate choices.
    ref : the reference of the running choice (:class:`Quintic`).  pid : PID memory.
    t_switch : time of the last choice switch, s.  mark : when the end condition first held.
    cycle : re-plans so far.  qdd : the law's qdd at the previous call (n,), rad/s^2.
    events : ((t, kind, controlled, locked, reference), ...) what ran, for the executed
        schedule.
    done : the goal was reached; the arm is held.  peak : largest |tau| commanded, N m.
    """

    plan: tuple | None
    seg: int
    t0: float
    choice: int
    ref: Quintic | Step | None
    pid: PIDMemory
    t_switch: float
    mark: float
    cycle: int
    qdd: np.ndarray
    events: tuple
    done: bool
    peak: float


class PTPController:
    """Brake point-to-point executor: ``brake_command`` and ``compute`` for
    :func:`passivearm.sim.simulate` (and the MuJoCo engine), memory explicit.

    Parameters
    ----------
    arm : the controller's model of the arm (PlanarArm).
    goal : (x, y) tip goal, m.
    q0 : (n,) start posture at rest; with it the plan is made in :meth:`reset` (and
        :attr:`plan` is the nominal schedule); without, at the first :meth:`compute`.
    options : :class:`PTPOptions`.
    policy : singularity policy of the law (default ``"damped"`` at 1e-3: the supervisor
        switches long before; the policy only keeps a surprise finite).
    plan : a plan already made by :func:`plan_ptp` for this goal (instead of q0).
    """

    def __init__(self, arm, goal, *, q0=None, options: PTPOptions | None = None,
                 policy: SingularityPolicy | None = None, plan: PTPPlan | None = None):
        self.arm = arm
        self.options = options or PTPOptions()
        _check_arm(arm)
        self.goal = _check_goal(arm, goal)
        self.policy = policy or SingularityPolicy("damped", 1e-3)
        self.gains = (self.options.gains or PIDGains.critically_damped(self.options.omega, 1))
        self.plan = plan if plan is not None else (
            None if q0 is None else plan_ptp(arm, q0, self.goal, options=self.options))
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self._coords: dict[tuple, _Coords] = {}  # controlled names -> their coordinates
        self._gain_cache: dict[int, PIDGains] = {}  # size -> gains
        self.controlled = ()  # varies by phase; the simulator logs no single reference
        self.reference = None

    # -- helpers -------------------------------------------------------------------------
    def _coordset(self, names):
        cs = self._coords.get(names)
        if cs is None:
            cs = _Coords(self.arm, names)
            self._coords[names] = cs
        return cs

    def _gains(self, r):
        g = self._gain_cache.get(r)
        if g is None:
            g = self._gain_cache[r] = self.gains.for_size(r)
        return g

    def reset(self) -> PTPMemory:
        """Fresh memory (the plan from q0 if given)."""
        n = self.arm.n
        return PTPMemory(self.plan.segments if self.plan is not None else None, 0, math.nan,
                         0, None, PIDMemory.zeros(self.arm.actuation.r), math.nan, math.nan,
                         0, np.zeros(n), (), False, 0.0)

    def brake_command(self, t, q, qd, memory: PTPMemory, locked):
        """Brake mask (n,) bool the running segment needs; catches a passing goal."""
        if memory.plan is None:
            return None
        if memory.done or memory.seg >= len(memory.plan):
            mask = self._all_locked()
            return None if np.array_equal(mask, locked) else mask
        seg = memory.plan[memory.seg]
        mask = segment_locks(self.arm, seg)
        if seg.catch and not np.isnan(memory.t0) and memory.t0 < t:
            j = seg.joint
            e = q[j] - seg.target
            toward = e * qd[j] < 0
            started = t - memory.t0 > self.options.stop_time
            if (toward and abs(e) <= abs(e + qd[j] * self.options.dt)) or (
                    started and not toward
                    and abs(qd[j]) > self.options.stall_fraction * self.options.coast_min
                    and abs(e) < self.options.catch_window):
                mask[j] = True  # the nearest control instant to the goal: catch it
        return None if np.array_equal(mask, locked) else mask

    def _all_locked(self):
        mask = np.zeros(self.arm.n, np.bool_)
        mask[list(self.arm.actuation.brakes)] = True
        return mask

    def _hold_ydd(self, qd):
        return -self.gains.kv[0] * qd[self._active]

    def _law(self, q, qd, Jy, ay, ydd, locked):
        M, b = _mass_bias(self.arm, q, qd)
        tau, qdd = np.empty(self.arm.actuation.r), np.empty(self.arm.n)
        mu, _ = coupling_law_kernel(M, b, Jy, ay, ydd, self._active, self._passive, locked,
                                    _no_scales(Jy.shape[0]), self.policy.code,
                                    self.policy.threshold, self.policy.damping, self._tmax,
                                    tau, qdd, *self._scratch)
        return tau, qdd, float(mu)

    def _choice_measure(self, q, names, locked):
        M, _ = _mass_bias(self.arm, q, np.zeros(self.arm.n))
        _, J, _ = self._coordset(names).evaluate(q, np.zeros(self.arm.n))
        return _measure(M, J, self._passive, locked)

    def _reference(self, t, seg, names, q, qd, qdd_prev, mem):
        """Reference for choice ``names`` of ``seg`` planned from the measured state."""
        opt = self.options
        y, J, ay = self._coordset(names).evaluate(q, qd)
        v = J @ qd
        a = J @ qdd_prev + ay
        if seg.kind == "couple" and names[0] not in _names(self.arm, self.arm.actuation.active):
            target = np.array([seg.target] + [y[k] + v[k] * opt.lookahead
                                               for k in range(1, len(y))])
            _, mus = _scan(self.arm, q, seg.joint, q[seg.joint], self._joint_target(seg, q))
            s = _speed_scale(float(mus.min()))
            return Quintic.fit(t, y, v, a, target, vmax=opt.vmax_passive * s,
                               amax=opt.amax_passive * s)
        if seg.kind == "spin":
            w = np.full_like(y, seg.velocity)
            T = max(opt.spin_time_min, 2.0 * abs(seg.velocity) / opt.amax_active)
            return Quintic(t, T, y, v, 0 * a, y + 0.5 * (v + w) * T, w)
        if seg.kind == "escape":
            w = np.full_like(y, opt.escape_speed)
            T = opt.escape_time
            return Quintic(t, T, y, v, a, y + 0.5 * (v + w) * T, w)
        if seg.kind == "lock":
            qg, _ = active_goal(self.arm, q, self.goal)
            target = qg[self._active]
            return Quintic.fit(t, y, v, a, target, vmax=opt.vmax_active, amax=opt.amax_active)
        # launch, settle, couple fallback: bring the motors to rest
        T = opt.stop_time if seg.kind == "launch" else max(
            opt.settle_time_min, float(np.abs(v).max()) / opt.settle_deceleration)
        return Quintic(t, T, y, v, a, y + 0.5 * v * T, 0 * v)

    def _joint_target(self, seg, q):
        if self.options.released == "r" and self.arm.n == 2:
            c = (seg.target**2 - 2 * self.arm.lengths[0] ** 2) / (2 * self.arm.lengths[0] ** 2)
            e = math.acos(min(1.0, max(-1.0, c)))
            return _wrap_near(math.copysign(e, math.sin(q[1]) or 1.0), q[1])
        return seg.target

    def _event(self, mem, t, seg, names, locked, ref=None):
        lk = _names(self.arm, np.flatnonzero(locked))
        return mem.events + ((float(t), seg.kind, tuple(names), lk, ref),)

    # -- one control step --------------------------------------------------------------------
    def compute(self, t, q, qd, memory: PTPMemory, locked=None, saturated=False):
        """ControlOutput (tau (r,) N m, memory, mu) for one control period (module doc)."""
        n = self.arm.n
        q, qd, lk = period_state(t, q, qd, n, locked)
        mem = memory
        if mem.plan is None:
            plan = plan_ptp(self.arm, q, self.goal, options=self.options, t0=t)
            mem = mem._replace(plan=plan.segments)
        assert mem.plan is not None  # planned above at the first call
        act = _names(self.arm, self.arm.actuation.active)
        if mem.done or mem.seg >= len(mem.plan):
            return self._hold(t, q, qd, mem, lk)
        seg = mem.plan[mem.seg]
        need = segment_locks(self.arm, seg)
        if seg.catch and lk[seg.joint] and not need[seg.joint] and not np.isnan(mem.t0):
            # the brake caught the goal: start the next segment now
            return self.compute(t, q, qd, self._advance(t, q, qd, mem, lk), lk, saturated)
        if not np.array_equal(need, lk):
            # brakes not yet as the segment needs (one period): damp the motors
            Jy = np.eye(n)[self._active]
            tau, qdd, mu = self._law(q, qd, Jy, np.zeros(len(act)), self._hold_ydd(qd), lk)
            return ControlOutput(
                tau, mem._replace(qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max()))), mu)
        choices = segment_choices(self.arm, seg, self.options)
        if np.isnan(mem.t0):
            ch = self._best_choice(q, choices, lk) if seg.kind == "couple" else 0
            qdd0 = mem.qdd if seg.kind in ("couple",) and mem.seg > 0 and mem.plan[
                mem.seg - 1].kind == "launch" else np.zeros(n)
            ref = self._reference(t, seg, choices[ch], q, qd, qdd0, mem)
            mem = mem._replace(t0=t, choice=ch, ref=ref, pid=PIDMemory.zeros(len(act)),
                               t_switch=t, mark=math.nan,
                               events=self._event(mem, t, seg, choices[ch], lk, ref))
        # supervisor: switch the controlled coordinates on the singularity measure
        if seg.kind == "couple":
            mem = self._supervise(t, q, qd, mem, seg, choices, lk)
        names = choices[mem.choice] if seg.kind == "couple" else act
        y, Jy, ay = self._coordset(names).evaluate(q, qd)
        assert mem.ref is not None  # planned when the segment was entered
        ydd, pid = pid_acceleration(self._gains(len(names)), t, mem.ref(t), y,
                                    Jy @ qd, mem.pid, saturated)
        tau, qdd, mu = self._law(q, qd, Jy, ay, ydd, lk)
        if seg.kind in ("couple", "launch", "escape") and (
                np.any(np.abs(tau) > self.options.runaway_torque * self._tmax) or
                float(np.abs(qd[self._active]).max()) > self.options.runaway_speed):
            # the motor's zero dynamics run away (or the law asks for the motor's limit):
            # do not command it; brake now, come to rest and plan again from there
            lim = self.options.runaway_torque * self._tmax
            tau = np.clip(tau, -lim, lim)
            mem = mem._replace(pid=pid, qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max())))
            mem = self._advance(t, q, qd, mem, lk, settle=True)
            return ControlOutput(tau, mem._replace(events=mem.events + (
                (float(t), "abort", act, _names(self.arm, np.flatnonzero(lk)), None),)), mu)
        mem = mem._replace(pid=pid, qdd=qdd, peak=max(mem.peak, float(np.abs(tau).max())))
        return ControlOutput(tau, self._maybe_end(t, q, qd, mem, seg, names, y, Jy, lk), mu)

    def _hold(self, t, q, qd, mem, lk):
        act = _names(self.arm, self.arm.actuation.active)
        if mem.ref is None or not mem.done:
            qg, _ = active_goal(self.arm, q, self.goal)
            mem = mem._replace(done=True, ref=Step(qg[self._active]), pid=PIDMemory.zeros(
                len(act)), events=mem.events + ((float(t), "hold", act, _names(
                    self.arm, np.flatnonzero(lk)), None),))
        y, Jy, ay = self._coordset(act).evaluate(q, qd)
        ydd, pid = pid_acceleration(self._gains(len(act)), t, mem.ref(t), y, Jy @ qd,
                                    mem.pid)
        tau, qdd, mu = self._law(q, qd, Jy, ay, ydd, lk)
        return ControlOutput(tau, mem._replace(pid=pid, qdd=qdd, peak=max(
            mem.peak, float(np.abs(tau).max()))), mu)

    def _best_choice(self, q, choices, lk):
        mus = [abs(self._choice_measure(q, c, lk)) for c in choices[:-1]]
        k = int(np.argmax(mus))
        return k if mus[k] >= self.options.mu_switch else len(choices) - 1

    def _supervise(self, t, q, qd, mem, seg, choices, lk):
        opt = self.options
        fb = len(choices) - 1
        cur = mem.choice
        if t - mem.t_switch < opt.switch_dwell:
            return mem
        new = cur
        if cur != fb:
            if abs(self._choice_measure(q, choices[cur], lk)) < opt.mu_switch:
                new = self._best_choice(q, choices, lk)
                if new != fb and abs(self._choice_measure(q, choices[new], lk)) < opt.mu_band:
                    new = fb
        else:
            k = self._best_choice(q, choices, lk)
            if k != fb and abs(self._choice_measure(q, choices[k], lk)) >= opt.mu_band:
                new = k
        if new == cur:
            return mem
        ref = self._reference(t, seg if new != fb else replace(seg, kind="settle"),
                              choices[new], q, qd, mem.qdd, mem)
        return mem._replace(choice=new, ref=ref, pid=PIDMemory.zeros(len(choices[new])),
                            t_switch=t, events=self._event(mem, t, seg, choices[new], lk,
                                                           ref))

    def _maybe_end(self, t, q, qd, mem, seg, names, y, Jy, lk):
        """Advance to the next segment when the running one has done its job."""
        opt = self.options
        rest_a = float(np.abs(qd[self._active]).max()) < opt.tol_velocity
        past_ref = t >= mem.ref.t_end if isinstance(mem.ref, Quintic) else True
        if seg.kind == "spin":
            return self._advance(t, q, qd, mem, lk) if past_ref else mem
        if seg.kind == "settle":
            return self._end_cycle(t, q, qd, mem, lk) if past_ref and rest_a else mem
        j = seg.joint
        if seg.kind == "escape":
            if abs(_passive_measure(self.arm, q, j)) >= opt.escape_margin * opt.mu_start:
                return self._advance(t, q, qd, mem, lk, settle=True)
            if t - mem.t0 < opt.escape_timeout:
                return mem
            return self._advance(t, q, qd, mem, lk, settle=True)
        if seg.kind == "launch":
            toward = (seg.target - q[j]) * qd[j] > 0
            stalled = t - mem.t0 > opt.stop_time + opt.launch_grace and (
                abs(qd[j]) < opt.stall_fraction * opt.coast_min or not toward)
            if stalled or t - mem.t0 > opt.launch_timeout:
                return self._advance(t, q, qd, mem, lk, settle=True)
            return mem
        if seg.kind == "couple":
            if mem.choice == len(segment_choices(self.arm, seg, opt)) - 1:
                # on the fallback: give up this cycle if the passive joint has stopped
                if (t - mem.t_switch > opt.fallback_timeout and abs(qd[j]) < opt.tol_velocity
                        and rest_a):
                    return self._end_cycle(t, q, qd, mem, lk)
                return mem
            e = abs(y[0] - seg.target)
            tol = opt.tol_joint if opt.released == "joint" else opt.tol_joint * opt.r_tol_factor
            if past_ref and e < tol and abs(qd[j]) < opt.tol_velocity:
                return self._advance(t, q, qd, mem, lk)
            if t - mem.ref.t_end > opt.overrun_timeout:
                return self._advance(t, q, qd, mem, lk, settle=True)
            return mem
        if seg.kind == "lock":
            qg = mem.ref.y1
            e = float(np.abs(y - qg).max())
            if past_ref and e < opt.tol_joint and rest_a:
                _, err = active_goal(self.arm, q, self.goal)
                tip_err = float(np.hypot(*(self.arm.tip(q) - self.goal)))
                if tip_err <= opt.tol_tip:
                    return mem._replace(seg=len(mem.plan), ref=None)
                return self._end_cycle(t, q, qd, mem, lk)
            return mem
        return mem

    def _advance(self, t, q, qd, mem, lk, settle=False):
        if settle:
            plan = mem.plan[:mem.seg + 1] + (Segment("settle"),)
            return mem._replace(plan=plan, seg=mem.seg + 1, t0=math.nan, ref=None)
        return mem._replace(seg=mem.seg + 1, t0=math.nan, ref=None)

    def _end_cycle(self, t, q, qd, mem, lk):
        """Re-plan from the present state (at rest, braked)."""
        if mem.cycle + 1 > self.options.max_cycles:
            return mem._replace(seg=len(mem.plan), ref=None)
        q_rest = np.array(q, float)
        try:
            plan = plan_ptp(self.arm, q_rest, self.goal, options=self.options, t0=t,
                            cycle=mem.cycle + 1)
        except (PlanningError, DynamicSingularityError):
            return mem._replace(seg=len(mem.plan), ref=None)
        return mem._replace(plan=plan.segments, seg=0, t0=math.nan, ref=None,
                            cycle=mem.cycle + 1)

    def __repr__(self):
        return (f"PTPController(goal={self.goal.tolist()}, released="
                f"{self.options.released!r})")
