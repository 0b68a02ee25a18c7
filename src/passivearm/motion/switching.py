"""Switching the controlled component (docs/method.md section 5).

A supervisor over the coupling law: it controls the first choice of coordinates (e.g. y)
towards its target and watches that choice's singularity measure mu (the signed Hadamard
ratio of [M_p; J_y], :mod:`passivearm.control.law`). When |mu| falls below ``mu_low`` it
switches to the complementary choice that is best conditioned (e.g. x, whose singular set
is, apart from the origin, disjoint from y's), and it returns to the task choice once that
choice's |mu| is back above ``mu_high`` > ``mu_low`` (hysteresis) and at least ``dwell``
seconds have passed.

At every switch the new choice's reference is planned from the measured state: a
:class:`~passivearm.motion.reference.Quintic` from the coordinate's present value, velocity
and acceleration (the acceleration the law produced one period before, J qdd + Jdot qd) to
its target at rest (the task target for the task choice; rest near the present value for a
complementary choice), and the PID integral starts at zero. The PID error is then zero at
the switch and the commanded acceleration ydd* = ydd_d(t_s) equals the acceleration the
coordinate already had: the command is continuous across the switch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from passivearm.control import CouplingController
from passivearm.control.interface import ControlOutput
from passivearm.control.law import (
    SingularityPolicy,
    coupling_law_kernel,
    law_error,
    measure_scales,
)
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.control.reference import ConstantVelocity
from passivearm.errors import ActuationError, ConfigError, DynamicSingularityError
from passivearm.model.planar import paper_arm
from passivearm.motion.ptp.planner import _measure
from passivearm.motion.reference import Quintic
from passivearm.sim import simulate


class Blended:
    """y_d(t) = base(t) + e(t): a task reference joined from the measured state, with e a
    :class:`Quintic` from the offset (y - base, yd - base', ydd - base'') at t0 to zero."""

    def __init__(self, base, t0, y, v, a, duration):
        b = base(t0)
        self.base = base
        self.offset = Quintic(t0, duration, y - b[0], v - b[1], a - b[2], 0 * y, 0 * y)
        self.t_end = self.offset.t_end

    def __call__(self, t):
        b = self.base(t)
        e = self.offset(t)
        return b[0] + e[0], b[1] + e[1], b[2] + e[2]


class SwitchMemory(NamedTuple):
    """Memory of :class:`SwitchingController`: choice index, its reference (Quintic), PID
    memory, time of the last switch (s), the law's qdd of the last call (n,) and the switch
    record ((t, controlled names), ...)."""

    choice: int
    ref: Quintic | Blended | None
    pid: PIDMemory
    t_switch: float
    qdd: np.ndarray
    switches: tuple


class SwitchingController:
    """Coupling control that switches its controlled coordinates on the singularity measure.

    Parameters
    ----------
    arm : the arm (r motors).
    choices : sequence of coordinate-name tuples, each of r names; the first is the task
        choice, e.g. ``(("y",), ("x",))``.
    target : task target (r,) of the first choice (m or rad), reached rest to rest; or
    reference : the task choice's reference t -> (y_d, yd_d, ydd_d); after a switch back the
        task rejoins it through :class:`Blended` over ``blend_time`` s.
    mu_low, mu_high : switch away below |mu| = mu_low, return above mu_high.
    dwell : shortest time between switches, s.
    vmax, amax : bounds of the planned references (coordinate units per s, per s^2).
    hold_time : how long a complementary choice takes to come to rest, s.
    gains : PID gains of eq (9); default critically damped at 10 rad/s with integral.
    policy : the law's singularity policy (default ``"raise"`` at 1e-3: a switching
        supervisor that works never gets there).
    """

    def __init__(self, arm, choices: Sequence[Sequence[str]], *, target=None, reference=None,
                 blend_time: float = 0.5, mu_low: float = 0.08,
                 mu_high: float = 0.2, dwell: float = 0.05, vmax: float = 0.15,
                 amax: float = 0.5, hold_time: float = 0.2, complement: str = "coast",
                 aside: float = 0.03,
                 gains: PIDGains | None = None, policy: SingularityPolicy | None = None):
        r = arm.actuation.r
        self.choices = tuple(tuple(c) for c in choices)
        if len(self.choices) < 2:
            raise ConfigError("switching needs at least two choices of controlled coordinates")
        for c in self.choices:
            if len(c) != r:
                raise ActuationError(f"choice {list(c)} has {len(c)} coordinates; the arm has "
                                     f"{r} motor(s)")
        if not (0 < mu_low < mu_high < 1):
            raise ConfigError(f"need 0 < mu_low < mu_high < 1, got {mu_low}, {mu_high}")
        self.arm = arm
        if (target is None) == (reference is None):
            raise ConfigError("give the task choice either a target (rest to rest) or a "
                              "reference (callable t -> (y, yd, ydd)), not both")
        self.target = None if target is None else np.broadcast_to(
            np.asarray(target, float), (r,)).copy()
        self.task_reference = reference
        self.blend_time = float(blend_time)
        self.mu_low, self.mu_high, self.dwell = float(mu_low), float(mu_high), float(dwell)
        self.vmax, self.amax, self.hold_time = float(vmax), float(amax), float(hold_time)
        if complement not in ("coast", "stop", "aside"):
            raise ConfigError(f"complement must be 'aside', 'coast' or 'stop', got "
                              f"{complement!r}")
        self.complement = complement
        self.aside = float(aside)
        self.gains = (gains or PIDGains.critically_damped(10.0, r)).for_size(r)
        self.policy = policy or SingularityPolicy()
        self._coords = [arm.coordinates(list(c)) for c in self.choices]
        # the choices' row scales (measure_scales) as writable copies: the kernels then take
        # the array type the other callers pass, one compiled variant instead of two
        self._jscales = [np.array(measure_scales(c)) for c in self._coords]
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self.controlled = self.choices[0]
        self.reference = None

    def reset(self) -> SwitchMemory:
        """Fresh memory: the task choice, reference planned at the first call."""
        return SwitchMemory(0, None, PIDMemory.zeros(self.arm.actuation.r), math.nan,
                            np.zeros(self.arm.n), ())

    def measures(self, q, locked=None) -> np.ndarray:
        """mu of every choice at posture q (k,)."""
        M = self.arm.mass_matrix(q)
        lk = np.zeros(self.arm.n, np.bool_) if locked is None else np.asarray(locked, bool)
        return np.array([_measure(M, c.jacobian(q), self._passive, lk, js)
                         for c, js in zip(self._coords, self._jscales, strict=True)])

    def _plan(self, t, k, q, qd, qdd_prev):
        y, J, ay = self._coords[k].evaluate(q, qd)
        v = J @ qd
        a = J @ qdd_prev + ay
        if k == 0:
            if self.task_reference is not None:
                return Blended(self.task_reference, t, y, v, a, self.blend_time)
            return Quintic.fit(t, y, v, a, self.target, vmax=self.vmax, amax=self.amax)
        T = self.hold_time
        if self.complement == "coast":
            return Quintic(t, T, y, v, a, y + v * T, v)
        if self.complement == "stop":
            return Quintic(t, T, y, v, a, y + 0.5 * v * T, np.zeros_like(y))
        # "aside": step the complementary coordinates by `aside` in the direction that
        # raises |mu| of the task choice (first order: qdd = G ydd at this state, G from the
        # stacked matrix of this choice with the passive rows homogeneous)
        M = self.arm.mass_matrix(q)
        lk = np.zeros(self.arm.n, np.bool_)
        n = self.arm.n
        A = np.vstack([M[self._passive], J])
        G = np.linalg.solve(A, np.vstack([np.zeros((len(self._passive), len(y))),
                                          np.eye(len(y))]))
        h = 1e-6
        js = self._jscales[0]
        mu0 = abs(_measure(M, self._coords[0].jacobian(q), self._passive, lk, js))
        step = np.zeros(len(y))
        for i in range(len(y)):
            dq = h * G[:, i] / max(float(np.linalg.norm(G[:, i])), 1e-12)
            qp = q + dq
            mup = abs(_measure(self.arm.mass_matrix(qp), self._coords[0].jacobian(qp),
                               self._passive, lk, js))
            step[i] = math.copysign(self.aside, mup - mu0)
        del n
        return Quintic.fit(t, y, v, a, y + step + 0.5 * v * T, vmax=self.vmax, amax=self.amax,
                           tmin=T)

    def compute(self, t, q, qd, memory: SwitchMemory, locked=None, saturated=False):
        """ControlOutput (tau (r,) N m, memory, mu of the choice in use) for one control
        period."""
        q = np.asarray(q, float)
        qd = np.asarray(qd, float)
        lk = np.zeros(self.arm.n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
        mem = memory
        if mem.ref is None:
            mus = self.measures(q, lk)
            k = 0 if abs(mus[0]) >= self.mu_low else int(np.argmax(np.abs(mus)))
            mem = mem._replace(choice=k, ref=self._plan(t, k, q, qd, mem.qdd), t_switch=t,
                               switches=((float(t), self.choices[k]),))
        elif t - mem.t_switch >= self.dwell:
            mus = self.measures(q, lk)
            k = mem.choice
            if k == 0 and abs(mus[0]) < self.mu_low:
                k = 1 + int(np.argmax(np.abs(mus[1:])))
            elif k != 0 and abs(mus[0]) >= self.mu_high:
                k = 0
            elif k != 0 and abs(mus[k]) < self.mu_low:
                k = int(np.argmax(np.abs(mus)))
            if k != mem.choice:
                mem = mem._replace(choice=k, ref=self._plan(t, k, q, qd, mem.qdd),
                                   pid=PIDMemory.zeros(self.arm.actuation.r), t_switch=t,
                                   switches=mem.switches + ((float(t), self.choices[k]),))
        y, Jy, ay = self._coords[mem.choice].evaluate(q, qd)
        assert mem.ref is not None  # planned above at the first call
        ydd, pid = pid_acceleration(self.gains, t, mem.ref(t), y, Jy @ qd, mem.pid, saturated)
        tau, qdd = np.empty(self.arm.actuation.r), np.empty(self.arm.n)
        M, b = self.arm.mass_and_bias(q, qd)
        mu, status = coupling_law_kernel(
            M, b, Jy, ay, ydd, self._active, self._passive, lk,
            self._jscales[mem.choice], self.policy.code,
            self.policy.threshold, self.policy.damping, self._tmax, tau, qdd, *self._scratch)
        if status == 3:  # TORQUE: the law would demand a torque beyond the bound
            raise law_error(status, mu, tau, self._tmax, M, threshold=self.policy.threshold,
                            where=f" at t={t:.4g} s")
        if status != 0:
            raise DynamicSingularityError(
                f"dynamic singularity at t={t:.4g} s controlling "
                f"{list(self.choices[mem.choice])}: measure {mu:.3g}; lower mu_low or add a "
                "choice", mu)
        return ControlOutput(tau, mem._replace(pid=pid, qdd=qdd), float(mu))

    def __repr__(self):
        return (f"SwitchingController(choices={[list(c) for c in self.choices]}, "
                f"target={None if self.target is None else self.target.tolist()})")


def fixed_choice_controller(arm, controlled, *, target, start, vmax=0.15, amax=0.5,
                            gains=None, policy=None):
    """The same task with a fixed choice: ``controlled`` driven from ``start`` to ``target``
    by a rest-to-rest :class:`Quintic` (the baseline the supervisor is compared with)."""
    ref = Quintic.fit(0.0, start, 0.0, 0.0, target, vmax=vmax, amax=amax)
    return CouplingController(arm, list(controlled), reference=ref, gains=gains,
                              policy=policy)


def switching_example(*, start=(0.3, 0.2), branch: int = -1, velocity: float = 0.05,
                      duration: float = 3.5, torque_limit: float = 30.0) -> dict:
    """The paper's arm tracks y_d(t) = y0 + velocity t (Fig. 5/6 style) from rest at
    ``start`` (m), x compensating, with a fixed choice and with switching.

    With y fixed, the motion runs into y's dynamic singularity (the posture reached does not
    depend on the speed) and the law raises :class:`~passivearm.errors.DynamicSingularityError`;
    the supervisor controls x through that region (x coasting at its present velocity) and
    rejoins the y trajectory past it.

    Returns {"fixed": SimResult up to the failure, "fixed_error": message ('' if none),
    "switching": SimResult, "switches": ((t, names), ...), "reference": the task reference,
    "tracking_error": |y - y_d| at the end (m), "peak_torque": N m}.
    """
    arm = paper_arm(torque_limit=torque_limit)
    q0 = arm.inverse_kinematics(*start, branch=branch)
    y0 = float(arm.tip(q0)[1])
    ref = ConstantVelocity([y0], [velocity])
    out = {"start": list(start), "branch": int(branch), "velocity": float(velocity),
           "reference": ref}
    fixed = CouplingController(arm, ["y"], reference=ref)
    try:
        out["fixed"] = simulate(arm, fixed, q0=q0, duration=duration, log=["x", "y"],
                                meta={"controller": "fixed y"})
        out["fixed_error"] = ""
    except DynamicSingularityError as e:
        out["fixed"] = e.result
        out["fixed_error"] = str(e)
    sw = SwitchingController(arm, (("y",), ("x",)), reference=ref)
    keep = _Keep(sw)
    res = simulate(arm, keep, q0=q0, duration=duration, log=["x", "y"],
                   meta={"controller": repr(sw)})
    out["switching"] = res
    assert keep.memory is not None  # simulate ran at least one period (duration > 0)
    out["switches"] = keep.memory.switches
    out["tracking_error"] = float(abs(res.coord("y")[-1] - ref(res.t[-1])[0][0]))
    out["peak_torque"] = float(np.abs(res.tau).max())
    return out


class _Keep:
    """Pass-through that keeps the supervisor's last memory (its switch record)."""

    def __init__(self, c):
        self.c, self.arm, self.controlled, self.reference = c, c.arm, c.choices[0], None
        self.memory: SwitchMemory | None = None

    def reset(self):
        return self.c.reset()

    def compute(self, *a, **k):
        out = self.c.compute(*a, **k)
        self.memory = out.memory
        return out
