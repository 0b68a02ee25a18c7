"""The sample-and-hold loop over any engine (docs/design.md principle 5).

:func:`run_loop` calls the controller once per control period dt_control on the sensed
state; its torque, clipped to the motors' limits, is held while the engine (an
:class:`~passivearm.sim.engine.Engine`) integrates the period. It is never called inside
the integrator's stages. Brakes change state only at control instants: from a schedule of
:class:`BrakeEvent`, or from the controller itself if it has a method
``brake_command(t, q, qd, memory, locked) -> locked`` (the brake sequencers do). The
effects outside the plant are :class:`~passivearm.sim.pipeline.EffectsPipeline`, the record
:class:`Recorder`, the timing :mod:`passivearm.sim.timing`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from passivearm._checks import real_array, real_number
from passivearm.control.interface import ControlOutput, PeriodInputs, Tracker, control_period
from passivearm.errors import (
    ActuationError,
    ConfigError,
    InputError,
    PassiveArmError,
)
from passivearm.model.planar import PlanarArm
from passivearm.sim.effects import Effects, Sensor
from passivearm.sim.pipeline import EffectsPipeline, merge_sensor
from passivearm.sim.result import SimResult
from passivearm.sim.status import assess, default_settle_time
from passivearm.sim.timing import control_plan, record_plan


@dataclass(frozen=True)
class BrakeEvent:
    """At time ``t`` (s) lock (``locked=True``) or release the brake of ``joint`` (name or
    index). Applied at the first control instant at or after t."""

    t: float
    joint: str | int
    locked: bool

    def __post_init__(self):
        object.__setattr__(self, "t", real_number("BrakeEvent t", self.t, nonneg=True))
        if isinstance(self.joint, bool) or not isinstance(self.joint, (str, int, np.integer)):
            raise InputError(f"BrakeEvent joint = {self.joint!r} must be a joint name or index")
        if not isinstance(self.locked, (bool, np.bool_)):
            raise InputError(f"BrakeEvent locked = {self.locked!r} must be True or False")


class FunctionController:
    """Adapts a plain function ``f(t, q, qd) -> tau (r,)`` to the controller interface."""

    def __init__(self, f, r: int | None = None):
        if not callable(f):
            raise InputError(f"controller {f!r} is neither a controller (with compute) nor a "
                             "function f(t, q, qd) -> tau")
        self.f = f
        self.r = r

    def reset(self):
        return None

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        name = getattr(self.f, "__name__", "controller function")
        tau = real_array(f"torque of {name} at t={t:g} s", self.f(t, q, qd),
                         None if self.r is None else (self.r,), allow_scalar=(self.r == 1))
        return ControlOutput(tau, memory, np.nan)


def _has_coordinate(arm, name: str) -> bool:
    try:
        arm.coordinates([name])
    except PassiveArmError:
        return False
    return True


def run_loop(sim, controller, *, q0, qd0=None, duration: float, locked=None,
             brake_schedule: Sequence[BrakeEvent] = (), log: Sequence[str] | None = None,
             sensor: Sensor | None = None, rng=None, meta: dict | None = None,
             effects: Effects | None = None, until=None, record_every: int = 1,
             memory_budget: float | None = None) -> SimResult:
    """The sample-and-hold loop over any engine ``sim`` (module doc).

    ``sim`` is an :class:`~passivearm.sim.engine.Engine`: a
    :class:`~passivearm.sim.simulator.Simulator`,
    :class:`passivearm.sim.mujoco_engine.MujocoSimulator`, or another object with that
    interface. At each control instant t_k = k dt_control: the brakes due apply (delayed
    transitions, then the events of ``brake_schedule``); then, in this order,

        measure:  q_s, qd_s = the effects' reading of the engine's q, qd
        inputs:   the reference r(t) and the controlled coordinates' (y, J_y, Jdot_y qd) at
                  q_s, qd_s, evaluated once for a Tracker controller (:func:`period_inputs`),
                  shared by the controller and the record
        control:  the control period (:func:`~passivearm.control.interface.control_period`:
                  the controller's ``brake_command`` and ``compute`` on q_s, qd_s, as on
                  hardware a brake engaged now shows in the next sample, not in this
                  torque; the clip to the engine's limits)
        apply:    the effects' command path (actuator clip, delay, rate limit, noise)
        record:   the sample (every ``record_every``-th and the last) and the statistics
        advance:  the engine holds the actuator input for one period

    (:class:`~passivearm.sim.pipeline.EffectsPipeline` is measure and apply). When
    ``duration`` is not a whole number of periods the last instant is t = duration and the
    hold before it is shortened (:func:`~passivearm.sim.timing.control_plan`; the engine's
    ``step(tau, hold=s)``).

    With ``effects`` (docs/method.md section 12): the controller sees the sensor's reading and
    the estimated velocity; its torque, clipped, goes through the computation delay, the
    actuator's rate limit and torque noise into the engine (which must have been built with
    the same effects for the plant-side ones). The result then also holds ``signals``:
    ``q_meas``, ``qd_meas`` (N, n) what the controller saw, ``tau_applied`` (N, r) the
    actuator input over each period, ``stuck`` (N, n) joints held by friction or a finite
    brake; recorded at the same samples as the rest (``record_every``). Other arguments as
    for :func:`~passivearm.sim.simulate.simulate`.
    """
    arm = sim.arm
    dt_control = sim.dt_control
    steps, last = control_plan(duration, dt_control)
    if last != dt_control and not sim.holds_shorter:
        raise ConfigError(
            f"duration = {float(duration):.12g} s is not a whole number of control periods of "
            f"{dt_control:g} s and the engine {type(sim).__name__} cannot hold a shorter last "
            "period (its step has no hold= argument); give "
            f"{(steps - 1) * dt_control:.12g} s or {steps * dt_control:.12g} s")
    t_last = float(duration) if last != dt_control else steps * dt_control
    if not hasattr(controller, "compute"):
        controller = FunctionController(controller, arm.actuation.r)
    events = checked_events(brake_schedule, arm)
    carm = getattr(controller, "arm", None)
    check_controller_arm(carm, arm)
    effects = merge_sensor(effects, sensor)
    if effects is not None:
        effects.check(arm, dt_control)
        if effects.plant_side and sim.plant_effects is None:
            raise ConfigError(
                f"the engine {type(sim).__name__} was not built with these plant-side effects "
                "(friction, actuator lag/ripple/rotor inertia, finite or delayed brakes, "
                "disturbances, jitter); pass effects= when building it, or use the built-in "
                "simulator (docs/models.md lists what MuJoCo can express)")
    rec = Recorder(arm, controller, log, steps, record_every, memory_budget, effects)
    tracker = controller if isinstance(controller, Tracker) else None
    sim.reset(q0, qd0, locked)
    pipe = EffectsPipeline(effects, arm, carm if carm is not None else arm, dt_control, rng,
                           steps + 1)
    effects_memory = pipe.reset()
    memory = controller.reset()
    saturated = False
    ev = 0

    def set_brakes(cmd):
        sim.set_brakes(cmd)
        return sim.commanded

    t_settle = default_settle_time(controller, duration)

    def result(error=None):
        return rec.result(
            sim, controller, memory, error=error,
            meta={"arm": getattr(arm, "name", type(arm).__name__),
                  "controller": repr(controller), "dt_control": dt_control,
                  "substeps": sim.substeps, "duration": duration,
                  **({"last_period": last} if last != dt_control else {}),
                  "q0": np.asarray(q0).tolist(), "t_settle": t_settle,
                  "torque_limit": sim.torque_limit.tolist(),
                  "active_joints": [arm.joint_names[i] for i in arm.actuation.active],
                  **sim.meta(),
                  **({"effects": repr(effects)} if effects is not None else {})},
            extra=meta)

    try:
        for k in range(steps + 1):
            t = k * dt_control if k < steps else t_last
            sim.t = t
            sim.advance_brakes(t)
            ev = apply_events(sim, events, ev, t)
            qs, qds, effects_memory = pipe.measure(
                k, sim.q, sim.qd, sim.commanded, effects_memory,
                period=last if k == steps and last != dt_control else None)
            inputs = period_inputs(tracker, t, qs, qds)
            tau, memory, mu, _, saturated = control_period(
                controller, t, qs, qds, memory, sim.commanded, saturated, clip=sim.clip,
                set_brakes=set_brakes, inputs=inputs)
            tau, u, clipped, effects_memory = pipe.apply(k, tau, effects_memory)
            saturated = saturated or clipped
            stop = until is not None and bool(until(t, qs, qds, memory))
            rec.record(k, t, sim, tau, mu, qs, qds, u, keep=k == steps or stop, inputs=inputs)
            if stop:
                return result()
            if k < steps:
                hold = {} if k < steps - 1 or last == dt_control else {"hold": last}
                if pipe.jitters:
                    hold["delay"] = pipe.hold_delay(k)
                sim.step(u, **hold)
    except PassiveArmError as e:
        e.result = result(e)
        raise
    return result()


def period_inputs(tracker, t: float, qs, qds) -> PeriodInputs | None:
    """The period's reference and kinematics, evaluated once for the controller and the
    record (:class:`~passivearm.control.interface.PeriodInputs`): r(t) = (y_d, yd_d, ydd_d)
    of a :class:`~passivearm.control.interface.Tracker`'s reference, and (y, J_y, Jdot_y qd)
    of its coordinates at the sensed state (qs rad, qds rad/s) when it takes them and the
    state is finite (else the controller's own checks speak). None for other controllers."""
    if tracker is None or tracker.reference is None:
        return None
    kin = None
    if tracker.takes_kinematics and np.isfinite(qs).all() and np.isfinite(qds).all():
        kin = tracker.coords.evaluate(qs, qds)
    return PeriodInputs(tracker.reference(t), kin)


def checked_events(brake_schedule, arm) -> list[BrakeEvent]:
    """The brake events sorted by time, each checked (a :class:`BrakeEvent` on a joint of
    ``arm``; InputError, UnknownNameError)."""
    events = list(brake_schedule)
    for e in events:
        if not isinstance(e, BrakeEvent):
            raise InputError(f"brake_schedule entry {e!r} must be a BrakeEvent")
        arm.joint_index(e.joint)
    return sorted(events, key=lambda e: e.t)


def apply_events(sim, events: Sequence[BrakeEvent], ev: int, t: float) -> int:
    """Apply the events from index ``ev`` due at or before t (s) to the engine's commanded
    brakes; the index of the first event not applied."""
    while ev < len(events) and events[ev].t <= t + 1e-12:
        mask = sim.commanded
        mask[sim.arm.joint_index(events[ev].joint)] = events[ev].locked
        sim.set_brakes(mask)
        ev += 1
    return ev


def check_controller_arm(carm, arm) -> None:
    """ActuationError if the controller's arm ``carm`` (None: it has none) does not have
    the plant's joints and active joints."""
    if carm is not None and carm is not arm and (
            carm.n != arm.n or tuple(carm.actuation.active) != tuple(arm.actuation.active)):
        raise ActuationError(
            f"the controller's arm (joints {list(carm.joint_names)}, active "
            f"{list(carm.actuation.active)}) does not match the plant (joints "
            f"{list(arm.joint_names)}, active {list(arm.actuation.active)})")


class Recorder:
    """The record of one run: the samples kept (every ``record_every``-th control instant
    and the last), the effects' signals, and the statistics over every sample (module doc).
    Allocated before the run (its size checked against ``memory_budget``, RunSizeError)."""

    def __init__(self, arm, controller, log, steps: int, record_every: int,
                 memory_budget, effects):
        controlled = tuple(getattr(controller, "controlled", ()))
        if log is None:
            log = ["x", "y"] if isinstance(arm, PlanarArm) else [
                c for c in controlled if _has_coordinate(arm, c)]
        if isinstance(log, str):
            log = [log]
        log = list(log)
        # orientation components are logged on the controller's branch (FrameCoordinates.about)
        about = getattr(getattr(controller, "coords", None), "about", None)
        self.coords = None if not log else (
            arm.coordinates(log, about=about) if about is not None
            and hasattr(arm, "frame_motion") else arm.coordinates(log))
        n, r = arm.n, arm.actuation.r
        per_sample = 8 * (1 + 2 * n + r + 1 + len(log) + len(controlled)) + n
        per_step = 0
        if effects is not None:  # signals (thinned like the rest) and the noise of every period
            per_sample += 8 * (2 * n + r) + n
            per_step = 8 * (2 * n + r + 1)
        N = record_plan(steps, record_every, per_sample, memory_budget, bytes_per_step=per_step)
        self.arm, self.log, self.controlled = arm, tuple(log), controlled
        # the log is the controller's coordinates on the plant itself, read at the true state
        # (no effects): the period's kinematics give it (PeriodInputs), not a second pass
        self.log_is_kinematics = bool(
            effects is None and log and tuple(log) == controlled
            and getattr(controller, "arm", None) is arm
            and type(getattr(controller, "coords", None)) is type(self.coords))
        self.reference = getattr(controller, "reference", None)
        from passivearm.model.describe import describe_arm

        self.spec = describe_arm(arm)
        self.every = int(record_every)
        self.effects = effects is not None
        self.out = dict(t=np.empty(N), q=np.empty((N, n)), qd=np.empty((N, n)),
                        tau=np.empty((N, r)), locked=np.empty((N, n), bool),
                        measure=np.full(N, np.nan), p=np.empty((N, len(log))),
                        ref=np.full((N, len(controlled)), np.nan))
        self.sig = {} if effects is None else dict(
            q_meas=np.empty((N, n)), qd_meas=np.empty((N, n)), tau_applied=np.empty((N, r)),
            stuck=np.zeros((N, n), bool))
        self.j = 0  # samples recorded
        self.stats = {"steps": 0, "record_every": int(record_every), "peak_torque": 0.0,
                      "min_abs_measure": math.inf, "max_joint_speed": 0.0}

    def record(self, k: int, t: float, sim, tau, mu, qs, qds, u, *, keep: bool = False,
               inputs: PeriodInputs | None = None):
        """The k-th control instant (t s): the statistics, and the sample if it is kept
        (every ``record_every``-th, or ``keep``): the engine's state and brakes, the torque
        tau (r,), the measure mu, what the controller saw (qs, qds) and the actuator input
        u (r,) (with effects), the logged coordinates and the reference (from ``inputs``,
        the period's evaluation, where it holds them)."""
        st = self.stats
        st["steps"] = k + 1
        a = float(np.max(np.abs(tau))) if tau.size else 0.0
        if a > st["peak_torque"]:
            st["peak_torque"] = a
        if abs(mu) < st["min_abs_measure"]:
            st["min_abs_measure"] = abs(float(mu))
        q, qd = sim.q, sim.qd
        v = float(np.max(np.abs(qd)))
        if v > st["max_joint_speed"]:
            st["max_joint_speed"] = v
        if not (keep or k % self.every == 0):
            return
        out, j = self.out, self.j
        out["t"][j] = t
        out["q"][j] = q
        out["qd"][j] = qd
        out["tau"][j] = tau
        out["locked"][j] = sim.locked
        out["measure"][j] = mu
        kin = None if inputs is None else inputs.kinematics
        if kin is not None and self.log_is_kinematics:
            out["p"][j] = kin[0]
        elif self.coords is not None:
            out["p"][j] = self.coords.value(q)
        if self.reference is not None and self.controlled:
            ref = inputs.ref if inputs is not None and inputs.ref is not None else None
            out["ref"][j] = (self.reference(t) if ref is None else ref)[0]
        if self.effects:
            sig = self.sig
            sig["q_meas"][j] = qs
            sig["qd_meas"][j] = qds
            sig["tau_applied"][j] = u
            sig["stuck"][j] = sim.stuck
        self.j = j + 1

    def result(self, sim, controller, memory, *, error=None, meta: dict,
               extra: dict | None = None) -> SimResult:
        """The run so far as a :class:`SimResult` (its status assessed): the samples
        recorded, ``meta`` then the statistics then ``extra`` (the caller's) in its meta."""
        upto, arm = self.j, self.arm
        st: dict[str, Any] = dict(self.stats)
        if not math.isfinite(st["min_abs_measure"]):
            st["min_abs_measure"] = None
        rows: dict[str, Any] = {key: v[:upto] for key, v in self.out.items()}
        res = SimResult(**rows,
                        arm_spec=self.spec, joint_names=tuple(arm.joint_names),
                        coord_names=self.log, controlled=self.controlled,
                        joint_kinds=tuple(arm.joint_kinds),
                        active=tuple(int(i) for i in arm.actuation.active), memory=memory,
                        meta={**meta, "stats": st, **(extra or {})},
                        signals={key: v[:upto] for key, v in self.sig.items()})
        res.status = assess_run(res, arm, controller, error=error,
                                limits_engaged=sim.limits_first)
        return res


def assess_run(res: SimResult, arm, controller, *, error=None, limits_engaged=None):
    """:func:`passivearm.sim.status.assess` of a run of ``controller`` on ``arm``: the motors'
    limits, the file's joint ranges (``arm.joint_limits``, loaded arms) and the controlled
    coordinates' values (from the log, or recomputed on the controller's coordinates)."""
    Y = None
    ctrl = res.controlled
    if ctrl and res.t.size and not all(c in res.coord_names for c in ctrl):
        cs = getattr(controller, "coords", None)
        if cs is not None:
            Y = np.array([cs.value(q) for q in res.q])
    return assess(res, torque_limit=arm.actuation.torque_limit_array,
                  joint_limits=getattr(arm, "joint_limits", None), error=error,
                  controlled_values=Y, limits_engaged=limits_engaged)
