"""The sample-and-hold simulator (docs/design.md principle 5).

The controller is called once per control period dt_control (default 1 ms) on the sensed
state; its torque, clipped to the motors' limits, is held while the integrator (RK4 by
default) takes ``substeps`` steps of dt_control / substeps. It is never called inside RK
stages. Brakes change state only at control instants: from a schedule of
:class:`BrakeEvent`, or from the controller itself if it has a method
``brake_command(t, q, qd, memory, locked) -> locked`` (the brake sequencers do). Engaging a
brake on a moving joint applies the impact of :func:`passivearm.sim.dynamics.brake_impact`.

The plant simulated is the arm given to :func:`simulate`; the controller may hold a different
(believed) model, so model error is simulated by passing two arms.

Limits, checked before anything is allocated or run (:class:`~passivearm.errors.RunSizeError`
or :class:`~passivearm.errors.ConfigError`, one line each):

* the control period is at least :data:`MIN_DT` (1e-7 s) and the integrator step at least
  :data:`MIN_STEP` (1e-9 s), with at most :data:`MAX_SUBSTEPS` (1e5) steps per period, so one
  held period never runs long enough to delay Ctrl-C;
* the duration is any positive finite time: a run of T s is ``ceil(T / dt_control)`` control
  periods (:func:`control_plan`), the controller called at t_k = k dt_control and at t = T,
  every torque held for dt_control except the last, held for what remains
  (``T - (steps - 1) dt_control``, recorded as ``result.meta["last_period"]``), so
  ``result.t[-1] == T``; a duration within 1e-9 (relative) of a whole number of periods is
  that number of whole periods;
* the recorded samples fit ``memory_budget`` bytes (default :data:`MEMORY_BUDGET`, 1 GiB);
  ``record_every=k`` keeps every k-th sample (and the last), for long runs; the run's
  statistics over every sample (peak torque, smallest |measure|, largest joint speed) are in
  ``result.meta["stats"]`` whatever is recorded.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from passivearm._checks import real_array, real_number
from passivearm.control.interface import ControlOutput, control_period
from passivearm.errors import (
    ActuationError,
    ConfigError,
    InputError,
    NonFiniteError,
    PassiveArmError,
    RunSizeError,
)
from passivearm.model.planar import PlanarArm
from passivearm.sim.dynamics import (
    brake_impact,
    planar_hold_step,
    planar_rk4_step,
    planar_workspace,
    rk4_step,
    stop_crossings_n,
    stop_hold_n,
)
from passivearm.sim.effects import Effects, Sensor
from passivearm.sim.engine import (
    EngineBase,
    checked_delay,
    checked_hold,
    new_stops,
    stop_hits,
)
from passivearm.sim.pipeline import EffectsPipeline, merge_sensor
from passivearm.sim.plant import EffectPlant
from passivearm.sim.result import SimResult
from passivearm.sim.status import assess, default_settle_time

#: smallest control period, s
MIN_DT = 1e-7
#: smallest integrator step, s
MIN_STEP = 1e-9
#: largest number of integrator steps per control period
MAX_SUBSTEPS = 100_000
#: default bound on the memory of a run's record, bytes (1 GiB)
MEMORY_BUDGET = float(2**30)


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


def control_timing(dt_control: float, substeps: int = 1, dt: float | None = None
                   ) -> tuple[float, int]:
    """(dt_control, substeps) checked: dt_control > 0 s and a whole number of integrator steps
    per period (given as ``substeps``, or as the step ``dt`` in s, which must divide it)."""
    dt_control = real_number("dt_control", dt_control, positive=True)
    if dt_control < MIN_DT:
        raise ConfigError(f"dt_control = {dt_control:g} s is below {MIN_DT:g} s; no controller "
                          "samples faster: choose a longer control period")
    if dt is not None:
        dt = real_number("dt", dt, positive=True)
        ratio = dt_control / dt
        if not (np.isfinite(ratio) and abs(ratio - round(ratio)) < 1e-9 and ratio >= 1):
            raise ConfigError(
                f"the control period {dt_control:g} s is not a whole number of integrator "
                f"steps of {dt:g} s; choose dt = dt_control / k for an integer k")
        substeps = int(round(ratio))
    if (isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer, float))
            or int(substeps) != substeps or substeps < 1):
        raise ConfigError(
            f"the control period must be a whole number of integrator steps; got "
            f"substeps={substeps!r}: give an integer >= 1")
    if substeps > MAX_SUBSTEPS or dt_control / substeps < MIN_STEP:
        raise RunSizeError(
            f"{int(substeps)} integrator steps per control period of {dt_control:g} s is beyond "
            f"the limits ({MAX_SUBSTEPS} steps, step >= {MIN_STEP:g} s): choose fewer substeps")
    return float(dt_control), int(substeps)


def control_plan(duration, dt_control: float, *, name: str = "duration") -> tuple[int, float]:
    """(steps, last) of a run of ``duration`` s (any positive finite time) at the control
    period ``dt_control`` s (module doc):

        steps = ceil(duration / dt_control),   last = duration - (steps - 1) dt_control,

    0 < last <= dt_control s: the controller runs at t_k = k dt_control (k < steps) and at
    t = duration; every hold lasts dt_control but the last, which lasts ``last``. A duration
    within 1e-9 (relative) of a whole number of periods is that many whole periods (last =
    dt_control). :class:`ConfigError` for a duration that is not a positive finite time."""
    duration = real_number(name, duration, positive=True)
    ratio = duration / dt_control
    steps = round(ratio)
    if steps >= 1 and abs(ratio - steps) <= 1e-9 * max(1.0, ratio):
        return int(steps), float(dt_control)
    steps = max(1, math.ceil(ratio))
    return int(steps), float(duration - (steps - 1) * dt_control)


def control_steps(duration, dt_control: float, *, name: str = "duration") -> int:
    """Number of control periods of a run of ``duration`` s (any positive finite time; the
    last may be shortened): ``control_plan(duration, dt_control)[0]``."""
    return control_plan(duration, dt_control, name=name)[0]


def whole_steps(duration, dt_control: float, *, name: str = "duration") -> int:
    """Number of whole control periods in ``duration`` s, floor(duration / dt_control) (to
    1e-9 relative), >= 0: the length of the compiled rollouts, which run whole periods
    only and end at the last control instant at or before ``duration``
    (:func:`whole_period_note`)."""
    steps, last = control_plan(duration, dt_control, name=name)
    return steps if last == dt_control else steps - 1


def whole_period_note(duration: float, dt_control: float, steps: int) -> dict:
    """What a compiled rollout of ``steps`` whole periods records in its meta when the
    ``duration`` asked is not a whole number of periods (empty when it is): ``t_end``, the
    time it ran to (s), and ``note``, one line saying so."""
    t_end = steps * dt_control
    if control_plan(duration, dt_control)[1] == dt_control:
        return {}
    return {"t_end": float(t_end),
            "note": (f"ran to t = {t_end:.12g} s, the last whole control period of "
                     f"{dt_control:g} s within duration = {float(duration):.12g} s (compiled "
                     "rollouts run whole periods; passivearm.sim.simulate runs the last "
                     "period shortened, to t = duration)")}


def record_plan(steps: int, record_every: int, bytes_per_sample: int,
                memory_budget: float | None, *, advice: str | None = None,
                bytes_per_step: int = 0) -> int:
    """Number of recorded samples of a run of ``steps`` periods keeping every
    ``record_every``-th (and the last); :class:`RunSizeError` if they, plus
    ``bytes_per_step`` held for every period whatever is recorded (the pre-drawn noise of
    the hardware effects), exceed the budget."""
    if (isinstance(record_every, bool) or not isinstance(record_every, (int, np.integer))
            or record_every < 1):
        raise ConfigError(f"record_every = {record_every!r} must be an integer >= 1")
    budget = MEMORY_BUDGET if memory_budget is None else real_number(
        "memory_budget", memory_budget, positive=True, finite=False)
    N = steps // record_every + 1 + (1 if steps % record_every else 0)
    fixed = float(steps + 1) * bytes_per_step
    need = float(N) * bytes_per_sample + fixed
    if need > budget:
        if fixed >= budget:
            raise RunSizeError(
                f"the run's hardware effects draw {fixed / 2**30:.3g} GiB of noise ("
                f"{steps + 1} periods of {bytes_per_step} B), beyond the budget of "
                f"{budget / 2**30:.3g} GiB: shorten the run, lengthen the control period or "
                "raise memory_budget")
        every = math.ceil(float(steps) * bytes_per_sample / (budget - fixed)) + 1
        raise RunSizeError(
            f"the run's record would take {need / 2**30:.3g} GiB ({steps + 1} samples of "
            f"{bytes_per_sample + bytes_per_step} B), beyond the budget of "
            f"{budget / 2**30:.3g} GiB: "
            + (advice or f"record every k-th sample (record_every >= {every}), shorten the "
               "run or raise memory_budget"))
    return int(N)


def _diverged(t: float) -> str:
    return (f"simulation diverged at t={t:g} s (the state is no longer finite): check that "
            "the reference is reachable, then reduce the gains or the time step")


class Simulator(EngineBase):
    """Step an arm one control period at a time with a held torque.

    >>> sim = Simulator(arm, dt_control=1e-3, substeps=1)
    >>> sim.reset(q0)
    >>> sim.step(tau)        # tau (r,) N m held for dt_control; returns (q, qd)

    Parameters
    ----------
    arm : the plant.  dt_control : control period, s.  substeps : integrator steps per
    period (a whole number).  dt : the integrator step, s, instead of ``substeps``; must
    divide dt_control.
    limits : model the joints' stops at the file's ranges (``arm.joint_limits``, URDF and
        MJCF arms; default True): the inelastic stop of passivearm.kernels.dynamics, the hard
        form of MuJoCo's limit (a joint crossing its stop in an integrator step is put back on
        it, its velocity into the stop removed by the impact M_ff qd_f+ = (M qd-)_f; held
        there while pushed into it). Hits are recorded (:meth:`meta`,
        ``result.meta["joint_stops"]``). Not under plant-side effects (there the stops are
        judged from the arrays only). A joint that starts beyond its range is held there
        while pushed outward, not moved onto it.
    """

    def __init__(self, arm, *, dt_control: float = 1e-3, substeps: int = 1,
                 dt: float | None = None, effects: Effects | None = None,
                 limits: bool = True):
        dt_control, substeps = control_timing(dt_control, substeps, dt)
        self._plant = None
        self._effects = effects
        if effects is not None and effects.plant_side:
            effects.check(arm, dt_control)
            self._plant = EffectPlant(arm, effects)
        self.arm = arm
        self.dt_control = float(dt_control)
        self.substeps = int(substeps)
        self._planar = isinstance(arm, PlanarArm)
        n = arm.n
        self._ws = planar_workspace(n) if self._planar else None
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._tau_full = np.zeros(n)
        self._tmax = arm.actuation.torque_limit_array
        self._rshape = (self._active.size,)
        self._h = self.dt_control / self.substeps
        if self._planar:
            self._P, self._g = arm.params, arm.gravity
        lim = getattr(arm, "joint_limits", None) if limits else None
        self._stops = bool(lim is not None and not self._planar and self._plant is None
                           and np.isfinite(np.asarray(lim, float)).any())
        if self._stops:
            L = np.asarray(lim, float)
            self._lo, self._hi = np.ascontiguousarray(L[:, 0]), np.ascontiguousarray(L[:, 1])
            self._held = np.zeros(n, np.bool_)
            self._qdd = np.empty(n)
            self._A = np.empty((n, n))
        #: (4, n) per joint: first time of a stop hit (s, NaN: none), |qd| at it, largest
        #: |qd| at any hit (rad/s or m/s), side of the first (-1 lower, +1 upper); cleared by
        #: :meth:`reset`
        self.stops = new_stops(n)
        self.t = 0.0
        self.q = np.zeros(n)
        self.qd = np.zeros(n)
        self.locked = np.zeros(n, np.bool_)

    def reset(self, q0, qd0=None, locked=None, t0: float = 0.0):
        """Set the state; locked (n,) bool or joint names/indices to lock."""
        q, qd = self.arm.check_state(q0, qd0)
        self.q, self.qd, self.t = q.copy(), qd.copy(), float(t0)
        self.locked = self._lock_mask(locked)
        bad = [self.arm.joint_names[i] for i in np.flatnonzero(self.locked)
               if i not in self.arm.actuation.brakes]
        if bad:
            raise ActuationError(f"joints {bad} have no brake to lock")
        self._u_prev = np.zeros(self._active.size)
        self.stops = new_stops(self.arm.n)
        if self._plant is not None:
            p = self._plant
            p.reset_state(self.q, self.qd, self.locked)
            self.q, self.qd = p.q, p.qd
            return self.q, self.qd
        if self.locked.any():
            self.qd = brake_impact(self.arm, self.q, self.qd, self.locked)
        return self.q, self.qd

    def set_brakes(self, locked):
        """Change brake states (n,) bool; newly engaged brakes apply the impact."""
        new = self._lock_mask(locked)
        if self._plant is not None:
            self._plant.command_brakes(self.t, new)
            self.locked = self._plant.engaged.copy()
            self.qd = self._plant.qd
            return
        for i in np.flatnonzero(new & ~self.locked):
            if i not in self.arm.actuation.brakes:
                raise ActuationError(f"joint {self.arm.joint_names[i]!r} has no brake to lock")
        if np.any(new & ~self.locked):
            self.qd = brake_impact(self.arm, self.q, self.qd, new)
        self.locked = new

    @property
    def commanded(self) -> np.ndarray:
        """The brake states last commanded (n,) bool; with brake delays, ``locked`` (the
        engaged states) follows after the delay."""
        return self._plant.commanded.copy() if self._plant is not None else self.locked.copy()

    @property
    def stuck(self) -> np.ndarray:
        """Joints held by static friction or a finite brake (n,) bool (effects only)."""
        return self._plant.stuck.copy() if self._plant is not None else np.zeros(self.arm.n,
                                                                                 bool)

    @property
    def plant_effects(self) -> Effects | None:
        """The plant-side effects this engine integrates (None: the bare arm)."""
        return self._effects if self._plant is not None else None

    def advance_brakes(self, t: float):
        """Apply the delayed brake transitions due at or before t."""
        if self._plant is not None:
            self._plant.apply_pending(t)
            self.locked = self._plant.engaged.copy()
            self.qd = self._plant.qd

    def step(self, tau, *, hold: float | None = None, delay: float = 0.0):
        """Hold motor torques tau (r,) N m (clipped) for one control period; (q, qd) after.

        ``hold`` (s, 0 < hold <= dt_control; default dt_control): how long this period lasts,
        for the shortened last period of a run (:func:`control_plan`); the ``substeps``
        integrator steps are then hold / substeps long. With plant-side effects, tau is the
        actuator's input u; ``delay`` (s, < dt_control) keeps the previous input for that
        long first (sampling jitter; all of a shorter hold at most)."""
        tau = np.asarray(tau, dtype=float)
        period = self.dt_control if hold is None else checked_hold(hold, self.dt_control)
        if self._plant is not None:
            return self._step_effects(tau, float(delay), period)
        if delay:
            raise ConfigError("sampling jitter needs the plant-side effects path; pass "
                              "effects=Effects(jitter=...) to the Simulator")
        h = self._h if hold is None else period / self.substeps
        if self._planar and tau.shape == self._rshape:
            # one compiled call: finite check, clip, RK4, divergence check (no allocation)
            st = planar_hold_step(self._P, self._g, self.q, self.qd, tau, self._active,
                                  self._tmax, self._tau_full, self.locked, h,
                                  self.substeps, self._ws)
            if st == 1:
                raise NonFiniteError(f"torque is not finite at t={self.t:g} s: {tau.tolist()}")
            self.t += period
            if st == 2:
                raise NonFiniteError(_diverged(self.t))
            return self.q, self.qd
        tau = self.checked_torque(tau)
        self._tau_full[:] = 0.0
        self._tau_full[self._active] = tau
        if self._planar:
            planar_rk4_step(self.arm.params, self.arm.gravity, self.q, self.qd,
                            self._tau_full, self.locked, h, self.substeps, self._ws)
        elif self._stops:
            self._step_stops(h)
        else:
            self.q, self.qd = rk4_step(self.arm, self.q, self.qd, self._tau_full,
                                       self.locked, h, self.substeps)
        self.t += period
        if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))):
            raise NonFiniteError(_diverged(self.t))
        return self.q, self.qd

    def _step_stops(self, h: float):
        """The substeps of one period with the joint stops (class doc): per step of h s, the
        stops that push are held with the brakes (kernels.dynamics.stop_hold_n), RK4, and the
        joints that crossed a stop are put on it with the impact (stop_crossings_n)."""
        arm, n, held = self.arm, self.arm.n, self._held
        q, qd = self.q, self.qd
        for s in range(self.substeps):
            M, b = arm.mass_and_bias(q, qd)
            if stop_hold_n(n, M, b, self._tau_full, self.locked, self._lo, self._hi, q, qd,
                           held, self._qdd, self._A) and np.any(qd[held & ~self.locked]):
                qd = brake_impact(arm, q, qd, held)  # started on a stop, moving into it
            q_old = q.copy()
            q, qd = rk4_step(arm, q, qd, self._tau_full, held, h, 1)
            if stop_crossings_n(n, self._lo, self._hi, q_old, q, qd, held,
                                self.t + (s + 1) * h, self.stops):
                qd = brake_impact(arm, q, qd, held)
        self.q, self.qd = q, qd

    def meta(self) -> dict:
        """What the result records about this engine: ``joint_stops``, the stop hits (joint,
        side, stop, first time s, speed at it, largest speed at any hit; rad or m), when the
        engine models stops."""
        if not self._stops:
            return {}
        return {"joint_stops": stop_hits(self.arm, self.stops, self._lo, self._hi,
                                         "the built-in engine's inelastic stop")}

    def _step_effects(self, tau, delay, period):
        tau = self.checked_torque(tau)
        p = self._plant
        delay = min(checked_delay(delay, self.dt_control), period)
        p.q, p.qd = self.q, self.qd
        if delay > 0.0:
            p.integrate(self._u_prev, delay, 1, self.t)
        if period > delay:
            p.integrate(tau, (period - delay) / self.substeps, self.substeps, self.t)
        self._u_prev = tau.copy()
        self.q, self.qd = p.q, p.qd
        self.t += period
        return self.q, self.qd


def simulate(arm, controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
             substeps: int = 1, dt: float | None = None, locked=None,
             brake_schedule: Sequence[BrakeEvent] = (),
             log: Sequence[str] | None = None, sensor: Sensor | None = None, rng=None,
             meta: dict | None = None, effects: Effects | None = None,
             until=None, record_every: int = 1,
             memory_budget: float | None = None, limits: bool = True) -> SimResult:
    """Simulate ``arm`` under ``controller`` with sample and hold (module doc).

    ``limits`` (default True): the joints' stops at the file's ranges, as
    :class:`Simulator` models them (URDF and MJCF arms; MuJoCo's ``limits`` likewise).

    Parameters
    ----------
    arm : the plant.  controller : an object with ``reset()`` and ``compute(t, q, qd, memory,
        locked, saturated) -> (tau, memory, measure)``, or a function ``f(t, q, qd) -> tau``.
    q0, qd0 : (n,) initial state (rad, rad/s; qd0 default zero).  duration : s, any
        positive finite time (the last period is shortened to end at it: module doc).
    dt_control : control period, s.  substeps : RK4 steps per period (or ``dt``, the RK4
        step in s, which must divide dt_control).
    locked : joints locked at t = 0.  brake_schedule : :class:`BrakeEvent` list.
    log : coordinate names to record (default: the tip x, y of a planar arm, else the
        controller's coordinates).  sensor : :class:`~passivearm.sim.effects.Sensor` (the
        same as ``effects=Effects(sensor=...)``).  rng : numpy Generator, the run's only
        source of random numbers (:meth:`~passivearm.sim.effects.Effects.draws`).
    meta : extra configuration stored with the result.
    effects : :class:`~passivearm.sim.effects.Effects`, the hardware effects (plant, sensor,
        computation); default none. The controller sees only the sensor's output.
    until : optional ``until(t, q, qd, memory) -> bool``, asked at every control instant
        after the controller (on the sensed state and the new memory); True ends the run
        with that sample as the last, before ``duration`` (which is then the longest run).

    Returns
    -------
    SimResult
        Its ``memory`` is the controller's memory after the last sample (so a run can be
        continued, or a supervisor's record read, without wrapping the controller).
    record_every : keep every k-th sample (and the last); the statistics over all samples are
        in ``result.meta["stats"]``.  memory_budget : bytes the record may take (default
        :data:`MEMORY_BUDGET`); a longer run is refused before it starts (RunSizeError).

    Raises whatever the controller raises (for example
    :class:`~passivearm.errors.DynamicSingularityError`), with the run so far attached as the
    exception's ``result`` attribute.
    """
    effects = merge_sensor(effects, sensor)
    sim = Simulator(arm, dt_control=dt_control, substeps=substeps, dt=dt, effects=effects,
                    limits=limits)
    return run_loop(sim, controller, q0=q0, qd0=qd0, duration=duration, locked=locked,
                    brake_schedule=brake_schedule, log=log, rng=rng, meta=meta,
                    effects=effects, until=until, record_every=record_every,
                    memory_budget=memory_budget)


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
            tau, memory, mu, _, saturated = control_period(
                controller, t, qs, qds, memory, sim.commanded, saturated, clip=sim.clip,
                set_brakes=set_brakes)
            tau, u, clipped, effects_memory = pipe.apply(k, tau, effects_memory)
            saturated = saturated or clipped
            stop = until is not None and bool(until(t, qs, qds, memory))
            rec.record(k, t, sim, tau, mu, qs, qds, u, keep=k == steps or stop)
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

    def record(self, k: int, t: float, sim, tau, mu, qs, qds, u, *, keep: bool = False):
        """The k-th control instant (t s): the statistics, and the sample if it is kept
        (every ``record_every``-th, or ``keep``): the engine's state and brakes, the torque
        tau (r,), the measure mu, what the controller saw (qs, qds) and the actuator input
        u (r,) (with effects), the logged coordinates and the reference."""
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
        if self.coords is not None:
            out["p"][j] = self.coords.value(q)
        if self.reference is not None and self.controlled:
            out["ref"][j] = self.reference(t)[0]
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
        st = dict(self.stats)
        if not math.isfinite(st["min_abs_measure"]):
            st["min_abs_measure"] = None
        res = SimResult(**{key: v[:upto] for key, v in self.out.items()},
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
