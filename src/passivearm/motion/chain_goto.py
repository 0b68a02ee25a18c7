"""Point-to-point with brakes for URDF and MJCF arms: the brake strategy on a serial chain.

An arm of n joints with r motors and braked passive joints P moves from rest at q0 to a goal
(:mod:`passivearm.motion.chain_ik`: a frame position, a frame pose or a joint configuration)
and stops there. The plan (:func:`plan_chain_goto`) alternates two kinds of phase:

``lock``
    every brake locked: the r motors move the arm as an r-joint arm. Computed torque on the
    active joints (the stacked law with the locked rows, docs/method.md eq 8, which with every
    passive joint locked is tau = M_AA ydd + b_A) tracking a joint-space quintic
    (:class:`~passivearm.motion.reference.Quintic`) from the measured state to q_A*, with
    eq (9) around it. The last lock's q_A* is the inverse kinematics of the goal over the
    active joints *given the passive angles actually reached* (re-planned from the state at
    its start).
``couple``
    the brake of one passive joint j released: the controlled set is y = (q_j, q_c), q_c the
    r - 1 active joints other than one, the driver k; q_j follows a rest-to-rest quintic to
    its goal value, q_c hold still, and the driver moves as the passive row dictates (the
    free motion, M_jj qdd_j + M_jk qdd_k + b_j = 0 at held q_c). Then j is braked.

Every phase respects every joint's range (with ``margin``), the torque limits and the stated
velocity limit ``vmax`` (rad/s, every joint) and acceleration ``amax`` (rad/s^2) of the
quintics. The plan is checked before anything moves:

* a lock phase by sampling its quintic: the positions inside the ranges and the torques
  tau = (M qdd + b)_A within ``torque_margin`` x the limits (the quintic is lengthened until
  they are);
* a coupling phase by a predicted run of the executor on the controller's own model (MuJoCo)
  from the planned start: the free motion is verified, not assumed: every joint in its range,
  slower than vmax, the commanded torque within the limits, q_j at its goal. A driver,
  duration or release posture that fails is replaced by the next; when none passes, the
  planner first tries a release posture that unloads j (the active joints moved, j braked, to
  make the gravity torque on j along its path small: g_j = 0 for every q_j once the axis of j
  is vertical) and then gives up.

The goal met at rest is checked after the last lock; the last lock is re-planned from the
state reached (up to ``replans`` times) when it is not. Where no plan exists,
:func:`plan_chain_goto` raises before moving: :class:`~passivearm.errors.UnreachableError`
(no inverse kinematics within the ranges), :class:`~passivearm.errors.PlanningError` (the
free motion cannot be controlled within the limits, with what each candidate did),
:class:`~passivearm.errors.ActuationError` (a passive joint without a brake).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from passivearm._checks import real_number
from passivearm.control.interface import ControlOutput, period_state
from passivearm.control.law import SingularityPolicy, coupling_law_kernel
from passivearm.control.pid import PIDGains, PIDMemory
from passivearm.errors import (
    ActuationError,
    ConfigError,
    PlanningError,
    UnreachableError,
)
from passivearm.kernels.pid import integral_bounds, pid_kernel
from passivearm.model.friction import coulomb_friction
from passivearm.motion.chain_ik import ChainGoal, goal_distance, parse_goal, solve_ik
from passivearm.motion.ptp.plan import Phase
from passivearm.motion.reference import Quintic


@dataclass(frozen=True)
class ChainOptions:
    """Limits and tolerances of a chain goto (module doc); SI units, rad for hinges.

    vmax : stated velocity limit of every joint, rad/s.  amax : acceleration bound of the
    quintics, rad/s^2.  margin : kept distance to every range end, rad.  torque_margin :
    fraction of the torque limit a plan may use.  tol_pos : goal tolerance of a frame
    position, m.  tol_rot : of an orientation, rad.  tol_joint : of a joint goal, rad.
    rest_speed : every joint slower than this counts as rest, rad/s.  settle : time after a
    quintic's end before the next phase, s.  settle_max : longest wait for rest after a
    lock quintic, s.  replans : re-plans of the last lock.  omega : PID natural frequency,
    rad/s (triple pole).  couple_durations : multiples of the shortest coupling duration
    tried.  drivers : how many drivers are tried per coupling phase.  predict_budget :
    simulated seconds of predicted runs a plan may spend before it gives up, s (bounds the
    planning time: about 1.5 s of CPU for a 7-joint arm).
    """

    vmax: float = 1.0
    amax: float = 2.0
    margin: float = 0.02
    torque_margin: float = 0.9
    tol_pos: float = 1e-4
    tol_rot: float = 1e-3
    tol_joint: float = 1e-4
    rest_speed: float = 1e-3
    settle: float = 0.15
    settle_max: float = 1.5
    replans: int = 4
    omega: float = 10.0
    couple_durations: tuple = (1.0, 2.0, 3.5)
    drivers: int = 3
    predict_budget: float = 12.0

    def __post_init__(self):
        for k in ("vmax", "amax", "torque_margin", "tol_pos", "tol_rot", "tol_joint",
                  "rest_speed", "omega", "settle_max"):
            real_number(k, getattr(self, k), positive=True)
        for k in ("margin", "settle"):
            real_number(k, getattr(self, k), nonneg=True)
        if self.torque_margin > 1:
            raise ConfigError(f"torque_margin = {self.torque_margin:g} must be <= 1 (a fraction "
                              "of the torque limit)")


@dataclass(frozen=True)
class ChainSegment:
    """One phase of the plan: ``kind`` ``"lock"`` or ``"couple"``; ``joint`` the released
    passive joint and ``driver`` the uncontrolled active joint (couple, else -1); ``target``
    (n,) the posture aimed at, rad; ``duration`` s (the couple's quintic; a lock's nominal);
    ``final`` a lock whose target is re-solved from the goal given the passive angles
    reached."""

    kind: str
    target: tuple
    joint: int = -1
    driver: int = -1
    duration: float = 0.0
    final: bool = False

    def as_dict(self) -> dict:
        return {"kind": self.kind, "target": list(self.target), "joint": self.joint,
                "driver": self.driver, "duration": self.duration, "final": self.final}

    @classmethod
    def from_dict(cls, d: dict) -> ChainSegment:
        return cls(str(d["kind"]), tuple(float(v) for v in d["target"]), int(d["joint"]),
                   int(d["driver"]), float(d["duration"]), bool(d["final"]))


@dataclass(frozen=True)
class ChainPlan:
    """A verified plan: goal, q_start (n,) and q_goal (n,) rad, segments, the nominal
    schedule (:class:`~passivearm.motion.ptp.Phase`), and ``checks``: what the planner tried
    and measured (the predicted runs of the coupling phases)."""

    goal: ChainGoal
    q_start: np.ndarray
    q_goal: np.ndarray
    segments: tuple
    schedule: tuple = ()
    checks: tuple = field(default=())
    planning_time: float = math.nan

    @property
    def duration(self) -> float:
        """Nominal duration, s."""
        return self.schedule[-1].t_end if self.schedule else 0.0

    @property
    def brake_cycles(self) -> int:
        """Planned brake releases."""
        return sum(s.kind == "couple" for s in self.segments)

    def as_dict(self) -> dict:
        return {"goal": self.goal.as_dict(), "q_start": np.asarray(self.q_start).tolist(),
                "q_goal": np.asarray(self.q_goal).tolist(),
                "segments": [s.as_dict() for s in self.segments],
                "schedule": [p.as_dict() for p in self.schedule],
                "checks": list(self.checks), "planning_time": self.planning_time}

    @classmethod
    def from_dict(cls, d: dict) -> ChainPlan:
        return cls(ChainGoal.from_dict(d["goal"]), np.asarray(d["q_start"], float),
                   np.asarray(d["q_goal"], float),
                   tuple(ChainSegment.from_dict(s) for s in d["segments"]),
                   tuple(Phase.from_dict(p) for p in d["schedule"]),
                   tuple(d.get("checks", ())), float(d.get("planning_time", math.nan)))


# -- helpers shared by the planner and the executor ------------------------------------------
def _names(arm, idx) -> tuple[str, ...]:
    return tuple(arm.joint_names[int(i)] for i in idx)


def _ranges(arm, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    lims = np.asarray(arm.joint_limits, float)
    return lims[:, 0] + margin, lims[:, 1] - margin


def _locked_all(arm) -> np.ndarray:
    m = np.zeros(arm.n, np.bool_)
    m[list(arm.actuation.brakes)] = True
    return m


def file_velocity_limits(arm) -> np.ndarray:
    """(n,) the file's joint velocity limits (URDF ``<limit velocity>``), rad/s; inf where
    the file gives none (MJCF has no such attribute)."""
    import xml.etree.ElementTree as ET

    out = np.full(arm.n, np.inf)
    text = getattr(arm, "_text", None)
    if not text:
        return out
    for j in ET.fromstring(text).iter("joint"):
        lim = j.find("limit")
        vel = None if lim is None else lim.get("velocity")
        if j.get("name") in arm.joint_names and vel:
            try:
                v = float(vel)
            except ValueError:
                continue
            if v > 0:
                out[arm.joint_names.index(j.get("name"))] = v
    return out


def effective_options(arm, opt: ChainOptions) -> ChainOptions:
    """``opt`` with vmax no larger than the slowest velocity limit of the file (the quintics
    bound every joint by one vmax)."""
    from dataclasses import replace

    v = float(np.min(file_velocity_limits(arm)))
    return replace(opt, vmax=v) if v < opt.vmax else opt


def check_chain_arm(arm) -> None:
    """ActuationError unless ``arm`` is a model-file arm whose passive joints all have
    brakes (what this planner needs)."""
    if not hasattr(arm, "frame_motion") or not hasattr(arm, "joint_limits"):
        raise ActuationError(f"goto for {type(arm).__name__}: a URDF or MJCF arm "
                             "(load_urdf, load_mjcf) or a planar arm is needed")
    act = arm.actuation
    if not act.passive:
        return
    free = [arm.joint_names[i] for i in act.passive if i not in act.brakes]
    if free:
        raise ActuationError(
            f"passive joints {free} have no brake: goto plans with braked passive joints "
            "(a free-swinging joint cannot be held at a goal under gravity); give them a "
            "brake (brakes=[...]) or use a CouplingController")


def check_friction(arm, q, dt: float, *, limit: float = 1.0) -> None:
    """PlanningError when a joint's friction is too stiff for its inertia at the control
    period: dt (d_i + F_i / v_i) / M_ii(q) > ``limit`` (d viscous N m s/rad, F Coulomb N m
    regularised over v rad/s). Such a joint's velocity relaxes within a fraction of a period,
    so neither the computed torque nor an explicit integrator can follow it (the xArm7 file:
    1 N m of Coulomb friction on 1.4e-4 kg m^2 at joint 7, no rotor inertia)."""
    M = np.diag(arm.mass_matrix(q))
    D = np.asarray(getattr(arm, "damping", np.zeros(arm.n)), float)
    F = np.asarray(getattr(arm, "friction", np.zeros(arm.n)), float)
    v = np.asarray(getattr(arm, "friction_velocity", np.full(arm.n, 0.01)), float)
    with np.errstate(divide="ignore", invalid="ignore"):
        slope = D + np.where(F > 0, F / np.where(v > 0, v, 0.0), 0.0)
    ratio = dt * slope / M
    if np.any(ratio > limit):
        i = int(np.argmax(ratio))
        raise PlanningError(
            f"no plan within the model: {arm.joint_names[i]}'s friction ({F[i]:g} N m Coulomb "
            f"over {v[i]:g} rad/s, {D[i]:g} N m s/rad viscous) on its inertia {M[i]:.3g} kg m^2 "
            f"settles in {1e6 * dt / ratio[i]:.3g} us, far below the control period "
            f"{1e3 * dt:g} ms; give the motors' reflected rotor inertia (armature=...) or "
            "the real friction (friction=..., friction_velocity=...) when loading the arm")


def lock_quintic(arm, t: float, q, qd, target_a, opt: ChainOptions, *,
                 tmin: float = 0.2) -> tuple[Quintic, float, str]:
    """The joint-space quintic (r,) of a lock phase from the measured (q_A, qd_A) at rest
    acceleration to target_a at rest, lengthened until its samples stay inside the ranges
    (margin / 2) and the computed torque (M qdd + b)_A (passive joints locked, qd_P = 0)
    within torque_margin x the limits. Returns (quintic, peak torque ratio, "" or why it
    cannot)."""
    A = np.array(arm.actuation.active)
    q = np.asarray(q, float).copy()
    qd = np.asarray(qd, float).copy()
    qd[list(arm.actuation.passive)] = 0.0
    lo, hi = _ranges(arm, 0.5 * opt.margin)
    tmax = arm.actuation.torque_limit_array
    ref = Quintic.fit(t, q[A], qd[A], np.zeros(A.size), np.asarray(target_a, float),
                      vmax=opt.vmax, amax=opt.amax, tmin=tmin)
    why = ""
    for _ in range(12):
        worst, why = 0.0, ""
        for u in np.linspace(0.0, ref.duration, 25):
            y, v, a = ref(ref.t0 + u)
            qs, vs, acc = q.copy(), np.zeros(arm.n), np.zeros(arm.n)
            qs[A], vs[A], acc[A] = y, v, a
            if np.any(qs < lo) or np.any(qs > hi):
                i = int(np.argmax(np.maximum(lo - qs, qs - hi)))
                why = (f"joint {arm.joint_names[i]} would leave its range "
                       f"[{lo[i] - 0.5 * opt.margin:.4g}, {hi[i] + 0.5 * opt.margin:.4g}]")
                break
            M, b = arm.mass_and_bias(qs, vs)
            tau = (M @ acc + b)[A]
            worst = max(worst, float(np.max(np.abs(tau) / tmax)))
        if not why and worst <= opt.torque_margin:
            return ref, worst, ""
        if not why:
            why = (f"the motors would need {100 * worst:.0f} % of their torque limit (more "
                   f"than the {100 * opt.torque_margin:.0f} % a plan may use)")
        ref = Quintic(ref.t0, ref.duration * 1.35, ref.y0, ref.v0, ref.a0, ref.y1, ref.v1)
    return ref, worst, why


def final_target(arm, goal: ChainGoal, q, opt: ChainOptions, *, rng=None) -> np.ndarray:
    """q* (n,): the passive angles of q kept, the active ones solving the goal (joint goal:
    its active values; frame goal: IK over the active joints within the ranges)."""
    q = np.asarray(q, float)
    if goal.kind == "joints":
        out = q.copy()
        A = list(arm.actuation.active)
        assert goal.q is not None  # ChainGoal.__post_init__
        out[A] = goal.q[A]
        return out
    return solve_ik(arm, goal, q, free=arm.actuation.active, margin=opt.margin, rng=rng,
                    tol_pos=0.2 * opt.tol_pos, tol_rot=0.2 * opt.tol_rot)


def goal_met(arm, goal: ChainGoal, q, opt: ChainOptions) -> bool:
    """Whether the posture q (n,) meets the goal within the tolerances."""
    e, er = goal_distance(arm, goal, q)
    if goal.kind == "joints":
        return e <= opt.tol_joint
    return e <= opt.tol_pos and er <= opt.tol_rot


# -- the executor ------------------------------------------------------------------------------
def _ref_at(ref: Quintic, t: float):
    """(y, yd, ydd) of ``ref`` at t: the numbers of ``Quintic.__call__`` as one product of
    the (3, 6) power rows with its (6, r) coefficients (the per-period path)."""
    u = t - ref.t0
    T = ref.duration
    if u <= 0.0 or u >= T:
        return ref(t)
    u2 = u * u
    u3 = u2 * u
    P = np.array([[1.0, u, u2, u3, u2 * u2, u3 * u2],
                  [0.0, 1.0, 2 * u, 3 * u2, 4 * u3, 5 * u2 * u2],
                  [0.0, 0.0, 2.0, 6 * u, 12 * u2, 20 * u3]])
    out = P @ ref._c
    return out[0], out[1], out[2]


class ChainMemory(NamedTuple):
    """Explicit memory of :class:`ChainGotoController`.

    segments : the plan's segments (the last lock may be appended again by a re-plan).
    seg : running segment.  t0 : its start (NaN until entered), s.  ref : its reference.
    names : its controlled joints.  pid : PID memory.  cycle : re-plans so far.
    events : ((t, kind, controlled, locked, reference), ...).  done : holding the goal.
    peak : largest |tau_i| / limit_i commanded.  peak_torque : largest |tau| commanded, N m.
    failure : why the executor stopped short ("" if it did not).
    """

    segments: tuple
    seg: int
    t0: float
    ref: Quintic | None
    names: tuple
    pid: PIDMemory
    cycle: int
    events: tuple
    done: bool
    peak: float
    peak_torque: float
    failure: str


class ChainGotoController:
    """Executor of a :class:`ChainPlan`: ``brake_command`` and ``compute`` (memory
    :class:`ChainMemory`) for :func:`~passivearm.sim.simulate`,
    :func:`~passivearm.sim.mujoco_engine.simulate_mujoco` and the hardware loop.

    Parameters: arm (the controller's model), plan, options (:class:`ChainOptions`).
    """

    def __init__(self, arm, plan: ChainPlan, options: ChainOptions | None = None):
        self.arm = arm
        self.plan = plan
        self.options = options or ChainOptions()
        self.goal = plan.goal
        self.controlled = ()
        self.reference = None
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self._policy = SingularityPolicy("damped", 1e-3)
        self._gains = PIDGains.critically_damped(self.options.omega, arm.actuation.r)
        self._rows: dict[tuple, np.ndarray] = {}  # controlled joints -> J (len, n)
        self._masks: dict[int, np.ndarray] = {}  # coupled joint (-1: none) -> brake mask (n,)
        self._gain_cache: dict[int, tuple] = {}  # size -> (kp, kv, ki, zlim)
        self._zero_r = np.zeros(arm.actuation.r)
        self._guard_lo, self._guard_hi = _ranges(arm, 0.25 * self.options.margin)
        self._guard_v = 1.5 * self.options.vmax
        self._D = np.asarray(getattr(arm, "damping", np.zeros(n)), float)
        self._F = np.asarray(getattr(arm, "friction", np.zeros(n)), float)
        self._Fv = np.asarray(getattr(arm, "friction_velocity", np.full(n, 0.01)), float)
        self._coulomb = bool(np.any(self._F != 0))
        self._friction = bool(np.any(self._D != 0) or self._coulomb)
        self._terms = None
        if hasattr(arm, "terms_evaluator"):
            self._terms = arm.terms_evaluator(arm.coordinates([arm.joint_names[0]]))

    def reset(self) -> ChainMemory:
        return ChainMemory(tuple(self.plan.segments), 0, math.nan, None, (),
                           PIDMemory.zeros(self.arm.actuation.r), 0, (), False, 0.0, 0.0, "")

    def _mb(self, q, qd):
        if self._terms is not None:
            M, b = self._terms(q, qd)[:2]
            return M, b
        return self.arm.mass_and_bias(q, qd)

    def _J(self, idx):
        J = self._rows.get(idx)
        if J is None:
            J = self._rows[idx] = np.ascontiguousarray(np.eye(self.arm.n)[list(idx)])
        return J

    def _needed(self, mem) -> np.ndarray:
        j = -1
        if not mem.done and mem.seg < len(mem.segments):
            s = mem.segments[mem.seg]
            if s.kind == "couple":
                j = s.joint
        mask = self._masks.get(j)
        if mask is None:
            mask = _locked_all(self.arm)
            if j >= 0:
                mask[j] = False
            self._masks[j] = mask
        return mask

    def brake_command(self, t, q, qd, memory: ChainMemory, locked):
        """The brake mask (n,) bool the running segment needs (None: unchanged)."""
        mask = self._needed(memory)
        return None if mask.tobytes() == np.asarray(locked, np.bool_).tobytes() else mask.copy()

    def _law(self, q, qd, idx, ydd, locked, yd_ref=None):
        """tau (r,) of the stacked law for the joints ``idx`` at ydd, with each controlled
        joint's viscous and Coulomb friction taken at its reference velocity yd_ref
        (default 0) instead of the measured one (module doc, "friction")."""
        M, b = self._mb(q, qd)
        if self._friction:
            ix = list(idx)
            v = np.zeros(len(ix)) if yd_ref is None else yd_ref
            b = b.copy()
            b[ix] += self._fric(v, ix) - self._fric(qd[ix], ix)
        r = self.arm.actuation.r
        tau, qdd = np.empty(r), np.empty(self.arm.n)
        Jy = self._J(idx)
        mu, _ = coupling_law_kernel(M, b, Jy, self._zero_r, ydd,
                                    self._active, self._passive, locked, self._zero_r,
                                    self._policy.code, self._policy.threshold,
                                    self._policy.damping, self._tmax, tau, qdd,
                                    *self._scratch)
        return tau, float(mu)

    def _fric(self, v, ix):
        """d_i v_i + F_i tanh(v_i / v0_i) of the joints ix (the model's friction terms,
        :func:`~passivearm.model.friction.coulomb_friction`)."""
        if self._coulomb:
            return self._D[ix] * v + coulomb_friction(v, self._F[ix], self._Fv[ix])
        return self._D[ix] * v

    def _event(self, mem, t, kind, names, locked, ref):
        return mem.events + ((float(t), kind, _names(self.arm, names),
                              _names(self.arm, np.flatnonzero(locked)), ref),)

    def _enter(self, t, q, qd, mem, lk):
        """Plan the running segment's reference from the measured state."""
        seg = mem.segments[mem.seg]
        opt = self.options
        A = self._active
        if seg.kind == "couple":
            names = (seg.joint,) + tuple(int(i) for i in A if i != seg.driver)
            y = q[list(names)]
            target = y.copy()
            target[0] = seg.target[seg.joint]
            ref = Quintic(t, seg.duration, y, np.zeros_like(y), np.zeros_like(y), target,
                          np.zeros_like(y))
        else:
            names = tuple(int(i) for i in A)
            target = np.asarray(seg.target, float)
            if seg.final:
                again = self._recouple(q, mem)
                if again is not None:
                    # a failed joint ended off its goal value: couple it again, then lock
                    # (entered at the next period, once its brake is released)
                    return again
                try:
                    target = final_target(self.arm, self.goal, q, opt)
                except UnreachableError as exc:
                    return self._stop(t, q, qd, mem, lk, f"re-plan failed: {exc}")
            ref, _, why = lock_quintic(self.arm, t, q, qd, target[A], opt)
            if why:
                return self._stop(t, q, qd, mem, lk, f"lock phase from the state reached: {why}")
        return mem._replace(t0=t, ref=ref, names=names, pid=PIDMemory.zeros(len(names)),
                            events=self._event(mem, t, seg.kind, names, lk, ref))

    def _recouple(self, q, mem):
        """Memory with a correcting ``couple`` inserted before the running last lock when a
        failed joint is off its planned goal value by more than tol_joint and the goal needs
        it there (the goal not met with the motors alone), within ``replans``; the coupling
        is checked by the passive row's estimate (:func:`_candidates`, the strict form: the
        driver's estimated end inside the range and its speed within vmax). None if no
        correction is needed or possible."""
        opt = self.options
        if mem.cycle >= opt.replans:
            return None
        q_goal = np.asarray(self.plan.q_goal, float)
        P = list(self.arm.actuation.passive)
        off = [j for j in P if abs(q[j] - q_goal[j]) > opt.tol_joint]
        if not off:
            return None
        if self.goal.kind != "joints":
            try:
                final_target(self.arm, self.goal, q, opt)
                return None  # the motors alone reach the goal from here
            except UnreachableError:
                pass
        j = max(off, key=lambda i: abs(q[i] - q_goal[i]))
        lo, hi = _ranges(self.arm, opt.margin)
        for _, k, T, why in _candidates(self.arm, q, j, float(q_goal[j]), opt, 1e-3):
            if why:
                continue
            M = self.arm.mass_matrix(q)
            g = self.arm.bias(q, np.zeros(self.arm.n))[j]
            d = q_goal[j] - q[j]
            end = q[k] - (M[j, j] * d + 0.5 * g * T * T) / M[j, k]
            vk = 1.875 * abs(M[j, j] * d / M[j, k]) / T + abs(g / M[j, k]) * T
            if lo[k] <= end <= hi[k] and vk <= opt.vmax:
                target = q.copy()
                target[j] = q_goal[j]
                fix = ChainSegment("couple", tuple(target), joint=j, driver=k, duration=T)
                segs = mem.segments[:mem.seg] + (fix,) + mem.segments[mem.seg:]
                return mem._replace(segments=segs, cycle=mem.cycle + 1)
        return None

    def _stop(self, t, q, qd, mem, lk, why):
        """Hold where the arm is (every brake locked) and record why."""
        A = self._active
        ref = Quintic.fit(t, q[A], qd[A], np.zeros(A.size), q[A] + 0.05 * qd[A],
                          vmax=self.options.vmax, amax=self.options.amax)
        names = tuple(int(i) for i in A)
        return mem._replace(done=True, failure=why, ref=ref, names=names,
                            pid=PIDMemory.zeros(A.size),
                            events=self._event(mem, t, "hold", names, lk, ref))

    def compute(self, t, q, qd, memory: ChainMemory, locked=None, saturated=False):
        """ControlOutput (tau (r,) N m, memory, mu) of one control period (module doc)."""
        q, qd, lk = period_state(t, q, qd, self.arm.n, locked)
        mem = memory
        if self._needed(mem).tobytes() != lk.tobytes():
            # the brakes change at the next control instant: damp the motors for one period
            A = tuple(int(i) for i in self._active)
            tau, mu = self._law(q, qd, A, -self._gains.kv * qd[self._active], lk)
            return self._out(tau, mem, mu)
        if not mem.done and (np.any(q < self._guard_lo) or np.any(q > self._guard_hi)
                             or float(np.abs(qd).max()) > self._guard_v):
            # a guard, not the plan: a joint at a quarter of the margin from its range end,
            # or faster than 1.5 vmax: brake every passive joint and hold (never the stop)
            i = int(np.argmax(np.maximum(self._guard_lo - q, q - self._guard_hi)))
            why = (f"{self.arm.joint_names[i]} reached {q[i]:.4g}, within a quarter of the "
                   "margin of its range" if (q[i] < self._guard_lo[i] or
                                               q[i] > self._guard_hi[i]) else
                   f"a joint reached {float(np.abs(qd).max()):.3g} rad/s")
            mem = self._stop(t, q, qd, mem._replace(seg=len(mem.segments)), lk,
                             f"guard at t = {t:.3f} s: {why}")
            if self._needed(mem).tobytes() != lk.tobytes():
                A = tuple(int(i) for i in self._active)
                tau, mu = self._law(q, qd, A, -self._gains.kv * qd[self._active], lk)
                return self._out(tau, mem, mu)
        if not mem.done and math.isnan(mem.t0):
            mem = self._enter(t, q, qd, mem, lk)
            if not mem.done and math.isnan(mem.t0):  # a correction inserted: damp a period
                A = tuple(int(i) for i in self._active)
                tau, mu = self._law(q, qd, A, -self._gains.kv * qd[self._active], lk)
                return self._out(tau, mem, mu)
        idx = mem.names
        y = q[list(idx)]
        g = self._gain_cache.get(len(idx))
        if g is None:
            gs = self._gains.for_size(len(idx))
            g = self._gain_cache[len(idx)] = (gs.kp, gs.kv, gs.ki, integral_bounds(
                gs.ki, gs.integral_limit, len(idx)))
        # eq (9) (pid_acceleration's kernel, called on the preallocated gains)
        assert mem.ref is not None  # the segment was entered (or the hold) above
        y_d, yd_d, ydd_d = _ref_at(mem.ref, t)
        z = mem.pid.integral.copy()
        ydd = np.empty(len(idx))
        pid_kernel(*g, float(t), y_d, yd_d, ydd_d, y, qd[list(idx)], z,
                   float(mem.pid.t_prev), bool(saturated), ydd)
        pid = PIDMemory(z, t)
        tau, mu = self._law(q, qd, idx, ydd, lk, yd_d)
        mem = mem._replace(pid=pid)
        if not mem.done:
            mem = self._maybe_end(t, q, qd, mem, lk)
        return self._out(tau, mem, mu)

    def _out(self, tau, mem, mu):
        a = np.abs(tau)
        ratio = float((a / self._tmax).max())
        big = float(a.max())
        if ratio > mem.peak or big > mem.peak_torque:
            mem = mem._replace(peak=max(mem.peak, ratio), peak_torque=max(mem.peak_torque, big))
        return ControlOutput(tau, mem, mu)

    def _maybe_end(self, t, q, qd, mem, lk):
        opt = self.options
        seg = mem.segments[mem.seg]
        t_end = mem.ref.t_end
        if seg.kind == "couple":
            if t < t_end + opt.settle - 1e-9:
                return mem
            if mem.seg == len(mem.segments) - 1:  # a plan that ends released: hold braked
                return self._stop(t, q, qd, mem._replace(seg=mem.seg + 1), lk, "")
            return mem._replace(seg=mem.seg + 1, t0=math.nan)
        rest = float(np.abs(qd).max()) < opt.rest_speed
        if t < t_end + opt.settle - 1e-9 or not (rest or t >= t_end + opt.settle_max):
            return mem
        last = mem.seg == len(mem.segments) - 1
        if not last:
            return mem._replace(seg=mem.seg + 1, t0=math.nan)
        if goal_met(self.arm, self.goal, q, opt) and rest:
            return mem._replace(done=True, events=self._event(
                mem, t, "hold", mem.names, lk, mem.ref))
        if mem.cycle < opt.replans:
            again = ChainSegment("lock", seg.target, final=True)
            return mem._replace(segments=mem.segments + (again,), seg=mem.seg + 1,
                                t0=math.nan, cycle=mem.cycle + 1)
        return mem._replace(done=True, failure="goal not met after the re-plans",
                            events=self._event(mem, t, "hold", mem.names, lk, mem.ref))


# -- the planner -------------------------------------------------------------------------------
def _schedule(arm, segments, lock_times) -> tuple[Phase, ...]:
    out, t = [], 0.0
    for s, T in zip(segments, lock_times, strict=True):
        locked = _locked_all(arm)
        if s.kind == "couple":
            locked[s.joint] = False
            ctrl = (s.joint,) + tuple(i for i in arm.actuation.active if i != s.driver)
            value = s.target[s.joint]
        else:
            ctrl = tuple(arm.actuation.active)
            value = math.nan
        out.append(Phase(t, t + T, _names(arm, np.flatnonzero(locked)), _names(arm, ctrl),
                         (s.kind, float(value), float(T)), s.kind))
        t += T
    return tuple(out)


def _candidates(arm, q, j, target_j, opt, dt) -> list[tuple[float, int, float, str]]:
    """Coupling candidates (score, driver k, duration T, why not) from the passive row at
    rest: with q_c held, M_jj qdd_j + M_jk qdd_k + g_j = 0, so the driver moves by about

        dq_k = -(M_jj (q_j* - q_j) + g_j T^2 / 2) / M_jk,
        |qd_k| <= 1.875 |M_jj (q_j* - q_j) / M_jk| / T + |g_j / M_jk| T;

    the estimate ranks the candidates (the larger of |dq_k| over the room left in the range
    and |qd_k| / vmax, plus 0.1 T); one whose estimate is far outside (past three times the
    room, or four times vmax) gets a reason and is not run."""
    M = arm.mass_matrix(q)
    g = arm.bias(q, np.zeros(arm.n))[j]
    lo, hi = _ranges(arm, opt.margin)
    d = target_j - q[j]
    T0 = max(1.875 * abs(d) / opt.vmax, math.sqrt(5.78 * abs(d) / opt.amax), 0.3)
    out = []
    for k in arm.actuation.active:
        if abs(M[j, k]) < 1e-6 * M[j, j]:
            continue
        for m in opt.couple_durations:
            T = max(1, round(T0 * m / dt)) * dt  # whole control periods
            dk = -(M[j, j] * d + 0.5 * g * T * T) / M[j, k]
            vk = 1.875 * abs(M[j, j] * d / M[j, k]) / T + abs(g / M[j, k]) * T
            end = q[k] + dk
            room = (hi[k] - q[k]) if dk > 0 else (q[k] - lo[k])
            why = ""
            if not lo[k] - 2 * room <= end <= hi[k] + 2 * room:
                why = (f"{arm.joint_names[k]} would move about {dk:+.2f} rad, far past its "
                       "range")
            elif vk > 4 * opt.vmax:
                why = f"{arm.joint_names[k]} would need about {vk:.2f} rad/s"
            out.append((max(abs(dk) / max(room, 1e-9), vk / opt.vmax) + 0.1 * T, int(k),
                        float(T), why))
    out.sort()
    return out


def _predict(arm, q_s, segment, opt, dt, engine) -> tuple[dict, np.ndarray]:
    """Run the executor over one coupling segment on the controller's model from rest at
    q_s, stopped at the first violation of a limit; (check dict, q at its end)."""
    plan = ChainPlan(ChainGoal("joints", q=np.asarray(segment.target, float)),
                     q_s, np.asarray(segment.target), (segment,))
    ctrl = ChainGotoController(arm, plan, opt)
    steps = int(math.ceil((segment.duration + opt.settle) / dt)) + 2
    lo, hi = _ranges(arm, 0.5 * opt.margin)
    vmax, tm = opt.vmax * 1.0 + 1e-9, opt.torque_margin

    def stop(t, q, qd, m):
        return bool(m.done or m.peak > tm or np.any(q < lo) or np.any(q > hi)
                    or np.abs(qd).max() > vmax)

    res = _simulate(engine, arm, ctrl, q0=q_s, duration=steps * dt, dt=dt,
                    locked=_locked_all(arm), until=stop)
    return _judge(arm, res, segment, opt), res.q[-1]


def auto_substeps(arm, q, dt: float, *, limit: int = 40) -> int:
    """Integrator steps per control period that keep RK4 stable on the stiffest viscous
    joint: h max_i(d_i / M_ii(q)) <= 0.5 (d the joint damping, N m s/rad; a light wrist with
    a large damping, the xArm7's joint 7 at 2 N m s/rad on 1.4e-4 kg m^2, needs h <= 70 us)."""
    d = np.asarray(getattr(arm, "damping", np.zeros(arm.n)), float)
    if not np.any(d > 0):
        return 1
    ratio = float(np.max(d / np.diag(arm.mass_matrix(q)))) * dt
    return int(min(limit, max(1, math.ceil(ratio / 0.5))))


def _simulate(engine, arm, ctrl, *, q0, duration, dt, locked, until, meta=None, plant=None,
              substeps=None):
    plant = plant or arm
    if substeps is None:
        substeps = auto_substeps(plant, np.asarray(q0, float), dt)
    if engine == "mujoco":
        from passivearm.sim.mujoco_engine import simulate_mujoco

        return simulate_mujoco(plant, ctrl, q0=q0, duration=duration, dt_control=dt,
                               substeps=substeps, locked=locked, until=until, meta=meta)
    from passivearm.sim import simulate

    return simulate(plant, ctrl, q0=q0, duration=duration, dt_control=dt, locked=locked,
                    substeps=substeps, until=until, meta=meta)


def _judge(arm, res, segment, opt) -> dict:
    """What a predicted coupling run did against the limits."""
    lo, hi = _ranges(arm, 0.5 * opt.margin)
    q, qd = res.q, res.qd
    mem = res.memory
    out = {"joint": arm.joint_names[segment.joint], "driver": arm.joint_names[segment.driver],
           "duration": segment.duration, "ok": False}
    over = np.maximum(lo - q, q - hi).max(axis=0)
    j = segment.joint
    err = abs(q[-1, j] - segment.target[j])
    out.update(peak_torque_ratio=float(mem.peak), max_speed=float(np.abs(qd).max()),
               passive_error=float(err))
    if np.any(over > 0):
        i = int(np.argmax(over))
        k = int(np.argmax(np.maximum(lo[i] - q[:, i], q[:, i] - hi[i])))
        out["why"] = (f"{arm.joint_names[i]} would leave its range at t = {res.t[k]:.2f} s "
                      f"({q[k, i]:.3f} rad)")
    elif out["max_speed"] > opt.vmax:
        i = int(np.argmax(np.abs(qd).max(axis=0)))
        out["why"] = (f"{arm.joint_names[i]} would reach {out['max_speed']:.2f} rad/s > vmax "
                      f"{opt.vmax:g} rad/s")
    elif mem.peak > opt.torque_margin:
        out["why"] = f"the law would ask {100 * mem.peak:.0f} % of a motor's torque limit"
    elif err > 1e-3:
        out["why"] = f"{arm.joint_names[j]} would end {err:.2g} rad from its goal"
    else:
        out["ok"] = True
        out["why"] = ""
    return out


def _unload_posture(arm, q, j, target_j, opt) -> np.ndarray:
    """Active joints (passive kept) that make the gravity torque on joint j small along its
    path q_j -> target_j and keep the posture near q (module doc)."""
    from scipy.optimize import minimize

    A = np.array(arm.actuation.active)
    lo, hi = _ranges(arm, 2 * opt.margin)
    zero = np.zeros(arm.n)
    path = np.linspace(q[j], target_j, 3)
    g0 = max(1e-6, float(np.max(np.abs([arm.bias(q, zero)[j]]))))

    def cost(x):
        qs = q.copy()
        qs[A] = x
        s = 0.0
        for v in path:
            qs[j] = v
            s += (arm.bias(qs, zero)[j] / g0) ** 2
        return s + 1e-3 * float(np.sum((x - q[A]) ** 2))

    bounds = list(zip(np.maximum(lo[A], -2 * math.pi), np.minimum(hi[A], 2 * math.pi),
                      strict=True))
    x0 = np.clip(q[A], [b[0] for b in bounds], [b[1] for b in bounds])
    r = minimize(cost, x0, method="L-BFGS-B", bounds=bounds, options={"maxiter": 60})
    out = q.copy()
    out[A] = r.x
    return out


def plan_chain_goto(arm, q0, goal, *, options: ChainOptions | None = None,
                    dt_control: float = 1e-3, engine: str = "mujoco", rng=None) -> ChainPlan:
    """Plan the move of ``arm`` from rest at q0 (n,) rad to ``goal`` (module doc) and check
    it before anything moves.

    Raises
    ------
    UnreachableError, PlanningError, ActuationError (module doc); ConfigError for a start
    outside the ranges; InputError, UnknownNameError for a malformed goal.
    """
    import time

    t_start = time.perf_counter()
    check_chain_arm(arm)
    opt = effective_options(arm, options or ChainOptions())
    goal = parse_goal(arm, goal)
    q0, _ = arm.check_state(q0)
    lo, hi = _ranges(arm)
    bad = [arm.joint_names[i] for i in range(arm.n) if not lo[i] <= q0[i] <= hi[i]]
    if bad:
        raise ConfigError(f"the start posture is outside the range of {bad}; start inside "
                          "the file's ranges")
    check_friction(arm, q0, dt_control)
    rng = np.random.default_rng(0) if rng is None else rng
    P = list(arm.actuation.passive)
    checks: list[dict] = []
    # 1. the motors alone (every passive joint braked where it is)
    if goal.kind == "joints":
        q_goal = goal.q.copy()
        lock_only = bool(np.all(np.abs(q_goal[P] - q0[P]) <= opt.tol_joint))
    else:
        try:
            q_goal = solve_ik(arm, goal, q0, free=arm.actuation.active, margin=opt.margin,
                              rng=rng, tol_pos=0.2 * opt.tol_pos, tol_rot=0.2 * opt.tol_rot)
            lock_only = True
        except UnreachableError as exc:
            checks.append({"stage": "motors alone", "why": str(exc)})
            goals = solve_ik(arm, goal, q0, margin=opt.margin, rng=rng, every=True)
            lock_only = False
    if lock_only or goal.kind == "joints":
        goals = q_goal[None]
    segments: list[ChainSegment] = []
    times: list[float] = []
    q = q0.copy()
    if not lock_only:
        # the IK solutions nearest first (up to 3): the first whose coupling phases pass
        first = None
        for q_goal in goals[:3]:
            segments, times, q = [], [], q0.copy()
            try:
                for j in P:
                    if abs(q_goal[j] - q[j]) <= opt.tol_joint:
                        continue
                    seg_list, q = _plan_passive(arm, q, j, q_goal, opt, dt_control, engine,
                                                checks)
                    for s, T in seg_list:
                        segments.append(s)
                        times.append(T)
                first = None
                break
            except PlanningError as exc:
                first = first or exc
        if first is not None:
            if len(goals) > 1:
                raise PlanningError(f"{first} (tried {min(3, len(goals))} inverse-kinematics "
                                    "solutions)") from None
            raise first
    # 2. the last lock from the predicted state: the goal with the passive angles reached
    target = final_target(arm, goal, q, opt, rng=rng)
    ref, worst, why = lock_quintic(arm, 0.0, q, np.zeros(arm.n), target[list(
        arm.actuation.active)], opt)
    if why:
        raise PlanningError(f"no plan within the limits: the last lock phase to "
                            f"{goal.describe()}: {why}; relax the limits or choose another goal")
    checks.append({"stage": "last lock", "duration": ref.duration,
                   "peak_torque_ratio": worst, "ok": True})
    segments.append(ChainSegment("lock", tuple(target), final=True, duration=ref.duration))
    times.append(ref.duration + opt.settle)
    plan = ChainPlan(goal, q0, q_goal, tuple(segments), _schedule(arm, segments, times),
                     tuple(checks))
    return ChainPlan(plan.goal, plan.q_start, plan.q_goal, plan.segments, plan.schedule,
                     plan.checks, time.perf_counter() - t_start)


def _plan_passive(arm, q, j, q_goal, opt, dt, engine, checks):
    """Segments [(segment, nominal duration)] that bring passive joint j from q[j] to
    q_goal[j] (module doc), and the predicted posture after them: candidates from the posture
    reached, then from an unloading posture, each screened (:func:`_candidates`) and the
    best ``opt.drivers`` of each run on the model (:func:`_predict`)."""
    target_j = float(q_goal[j])
    tried = []
    for label in ("from the posture reached", "from an unloading posture"):
        pre = None
        q_s = q
        if label != "from the posture reached":
            q_s = _unload_posture(arm, q, j, target_j, opt)
            ref, worst, why = lock_quintic(arm, 0.0, q, np.zeros(arm.n),
                                           q_s[list(arm.actuation.active)], opt)
            if why:
                tried.append(f"{label}: {why}")
                continue
            pre = (ChainSegment("lock", tuple(q_s), duration=ref.duration),
                   ref.duration + opt.settle)
            checks.append({"stage": "unloading lock", "duration": ref.duration,
                           "peak_torque_ratio": worst, "ok": True})
        runs = 0
        for _, k, T, why in _candidates(arm, q_s, j, target_j, opt, dt):
            if why:
                tried.append(f"{label}, driver {arm.joint_names[k]}, {T:.2f} s: {why} "
                             "(estimate)")
                continue
            if runs >= opt.drivers:
                break
            runs += 1
            target = q_s.copy()
            target[j] = target_j
            seg = ChainSegment("couple", tuple(target), joint=j, driver=k, duration=T)
            spent = sum(c.get("duration", 0.0) for c in checks
                        if c.get("stage", "").startswith("couple"))
            if spent + T > opt.predict_budget:
                tried.append(f"the prediction budget of {opt.predict_budget:g} s simulated "
                             "is spent")
                break
            verdict, q_end = _predict(arm, q_s, seg, opt, dt, engine)
            verdict["stage"] = f"couple {label}"
            checks.append(verdict)
            if verdict["ok"]:
                return ([pre] if pre else []) + [(seg, T + opt.settle)], q_end
            tried.append(f"{label}, driver {arm.joint_names[k]}, {T:.2f} s: "
                         f"{verdict['why']}")
    shown = [w for w in tried if "estimate" not in w][:3] or tried[:3]
    raise PlanningError(
        f"no plan within the limits: the free motion of releasing {arm.joint_names[j]} "
        f"({q[j]:.3f} -> {target_j:.3f} rad) cannot be controlled: " + "; ".join(shown)
        + (f"; {len(tried) - len(shown)} more candidates fail" if len(tried) > len(shown)
           else "") + f"; choose a goal reachable with {arm.joint_names[j]} braked, or "
        "relax the limits")
