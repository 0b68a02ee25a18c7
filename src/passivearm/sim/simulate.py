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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from passivearm.control.interface import ControlOutput, control_period
from passivearm.errors import ActuationError, ConfigError, NonFiniteError, PassiveArmError
from passivearm.model.planar import PlanarArm
from passivearm.sim.dynamics import (
    brake_impact,
    planar_hold_step,
    planar_rk4_step,
    planar_workspace,
    rk4_step,
)
from passivearm.sim.engine import Engine, EngineBase  # noqa: F401  (Engine: old path)
from passivearm.sim.result import SimResult
from passivearm.sim.status import assess, default_settle_time


@dataclass(frozen=True)
class BrakeEvent:
    """At time ``t`` (s) lock (``locked=True``) or release the brake of ``joint`` (name or
    index). Applied at the first control instant at or after t."""

    t: float
    joint: str | int
    locked: bool


@dataclass(frozen=True)
class Sensor:
    """What the controller sees: encoder quantisation ``resolution`` (rad per count, 0 for
    none) and Gaussian noise of std ``noise`` (rad) and ``velocity_noise`` (rad/s)."""

    resolution: float = 0.0
    noise: float = 0.0
    velocity_noise: float = 0.0

    def read(self, q, qd, rng):
        q = q.copy()
        qd = qd.copy()
        if self.noise or self.velocity_noise:
            if rng is None:
                raise ConfigError("a noisy sensor needs rng=numpy.random.default_rng(seed)")
            q += self.noise * rng.standard_normal(q.shape)
            qd += self.velocity_noise * rng.standard_normal(qd.shape)
        if self.resolution > 0:
            q = np.round(q / self.resolution) * self.resolution
        return q, qd


class FunctionController:
    """Adapts a plain function ``f(t, q, qd) -> tau (r,)`` to the controller interface."""

    def __init__(self, f):
        self.f = f

    def reset(self):
        return None

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        return ControlOutput(np.asarray(self.f(t, q, qd), dtype=float), memory, np.nan)


def control_timing(dt_control: float, substeps: int = 1, dt: float | None = None
                   ) -> tuple[float, int]:
    """(dt_control, substeps) checked: dt_control > 0 s and a whole number of integrator steps
    per period (given as ``substeps``, or as the step ``dt`` in s, which must divide it)."""
    if not (np.isfinite(dt_control) and dt_control > 0):
        raise ConfigError(f"dt_control must be a positive time in s, got {dt_control}")
    if dt is not None:
        ratio = dt_control / dt if (np.isfinite(dt) and dt > 0) else np.nan
        if not (np.isfinite(ratio) and abs(ratio - round(ratio)) < 1e-9 and ratio >= 1):
            raise ConfigError(
                f"the control period {dt_control:g} s is not a whole number of integrator "
                f"steps of {dt:g} s; choose dt = dt_control / k for an integer k")
        substeps = int(round(ratio))
    if int(substeps) != substeps or substeps < 1:
        raise ConfigError(
            f"the control period must be a whole number of integrator steps; got "
            f"substeps={substeps}: give an integer >= 1")
    return float(dt_control), int(substeps)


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
    """

    def __init__(self, arm, *, dt_control: float = 1e-3, substeps: int = 1,
                 dt: float | None = None):
        dt_control, substeps = control_timing(dt_control, substeps, dt)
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
        if self.locked.any():
            self.qd = brake_impact(self.arm, self.q, self.qd, self.locked)
        return self.q, self.qd

    def set_brakes(self, locked):
        """Change brake states (n,) bool; newly engaged brakes apply the impact."""
        new = self._lock_mask(locked)
        for i in np.flatnonzero(new & ~self.locked):
            if i not in self.arm.actuation.brakes:
                raise ActuationError(f"joint {self.arm.joint_names[i]!r} has no brake to lock")
        if np.any(new & ~self.locked):
            self.qd = brake_impact(self.arm, self.q, self.qd, new)
        self.locked = new

    def step(self, tau):
        """Hold motor torques tau (r,) N m (clipped) for one control period; (q, qd) after."""
        tau = np.asarray(tau, dtype=float)
        if self._planar and tau.shape == self._rshape:
            # one compiled call: finite check, clip, RK4, divergence check (no allocation)
            st = planar_hold_step(self._P, self._g, self.q, self.qd, tau, self._active,
                                  self._tmax, self._tau_full, self.locked, self._h,
                                  self.substeps, self._ws)
            if st == 1:
                raise NonFiniteError(f"torque is not finite at t={self.t:g} s: {tau.tolist()}")
            self.t += self.dt_control
            if st == 2:
                raise NonFiniteError(f"simulation diverged at t={self.t:g} s: reduce the time "
                                     "step or the gains")
            return self.q, self.qd
        if tau.shape != (self._active.size,):
            raise ActuationError(f"torque has shape {tau.shape}; the arm has "
                                 f"{self._active.size} motors")
        if not np.all(np.isfinite(tau)):
            raise NonFiniteError(f"torque is not finite at t={self.t:g} s: {tau.tolist()}")
        tau, _ = self.clip(tau)
        self._tau_full[:] = 0.0
        self._tau_full[self._active] = tau
        h = self.dt_control / self.substeps
        if self._planar:
            planar_rk4_step(self.arm.params, self.arm.gravity, self.q, self.qd,
                            self._tau_full, self.locked, h, self.substeps, self._ws)
        else:
            self.q, self.qd = rk4_step(self.arm, self.q, self.qd, self._tau_full,
                                       self.locked, h, self.substeps)
        self.t += self.dt_control
        if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))):
            raise NonFiniteError(f"simulation diverged at t={self.t:g} s: reduce the time step "
                                 "or the gains")
        return self.q, self.qd


def simulate(arm, controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
             substeps: int = 1, dt: float | None = None, locked=None,
             brake_schedule: Sequence[BrakeEvent] = (),
             log: Sequence[str] | None = None, sensor: Sensor | None = None, rng=None,
             meta: dict | None = None, until=None) -> SimResult:
    """Simulate ``arm`` under ``controller`` with sample and hold (module doc).

    Parameters
    ----------
    arm : the plant.  controller : an object with ``reset()`` and ``compute(t, q, qd, memory,
        locked, saturated) -> (tau, memory, measure)``, or a function ``f(t, q, qd) -> tau``.
    q0, qd0 : (n,) initial state (rad, rad/s; qd0 default zero).  duration : s.
    dt_control : control period, s.  substeps : RK4 steps per period (or ``dt``, the RK4
        step in s, which must divide dt_control).
    locked : joints locked at t = 0.  brake_schedule : :class:`BrakeEvent` list.
    log : coordinate names to record (default: the tip x, y of a planar arm, else the
        controller's coordinates).  sensor : :class:`Sensor`.  rng : numpy Generator.
    meta : extra configuration stored with the result.
    until : optional ``until(t, q, qd, memory) -> bool``, asked at every control instant
        after the controller (on the sensed state and the new memory); True ends the run
        with that sample as the last, before ``duration`` (which is then the longest run).

    Returns
    -------
    SimResult
        Its ``memory`` is the controller's memory after the last sample (so a run can be
        continued, or a supervisor's record read, without wrapping the controller).

    Raises whatever the controller raises (for example
    :class:`~passivearm.errors.DynamicSingularityError`), with the run so far attached as the
    exception's ``result`` attribute.
    """
    sim = Simulator(arm, dt_control=dt_control, substeps=substeps, dt=dt)
    return run_loop(sim, controller, q0=q0, qd0=qd0, duration=duration, locked=locked,
                    brake_schedule=brake_schedule, log=log, sensor=sensor, rng=rng, meta=meta,
                    until=until)


def _has_coordinate(arm, name: str) -> bool:
    try:
        arm.coordinates([name])
    except PassiveArmError:
        return False
    return True


def run_loop(sim, controller, *, q0, qd0=None, duration: float, locked=None,
             brake_schedule: Sequence[BrakeEvent] = (), log: Sequence[str] | None = None,
             sensor: Sensor | None = None, rng=None, meta: dict | None = None,
             until=None) -> SimResult:
    """The sample-and-hold loop over any engine ``sim`` (module doc).

    ``sim`` is an :class:`~passivearm.sim.engine.Engine`: a :class:`Simulator`,
    :class:`passivearm.sim.mujoco_engine.MujocoSimulator`, or another object with that
    interface. At each control instant t_k = k dt_control: brake events apply, then the
    control period (:func:`~passivearm.control.interface.control_period`: the controller's
    ``brake_command`` and ``compute`` on one sensed state, as on hardware a brake engaged now
    shows in the next sample, not in this torque; the clip); the torque is logged and held
    for one period. Other arguments as for :func:`simulate`.
    """
    arm = sim.arm
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be a positive time in s, got {duration}")
    if not hasattr(controller, "compute"):
        controller = FunctionController(controller)
    carm = getattr(controller, "arm", None)
    if carm is not None and carm is not arm and (
            carm.n != arm.n or tuple(carm.actuation.active) != tuple(arm.actuation.active)):
        raise ActuationError(
            f"the controller's arm (joints {list(carm.joint_names)}, active "
            f"{list(carm.actuation.active)}) does not match the plant (joints "
            f"{list(arm.joint_names)}, active {list(arm.actuation.active)})")
    sim.reset(q0, qd0, locked)
    dt_control = sim.dt_control
    steps = int(round(duration / dt_control))
    controlled = tuple(getattr(controller, "controlled", ()))
    if log is None:
        log = ["x", "y"] if isinstance(arm, PlanarArm) else [
            c for c in controlled if _has_coordinate(arm, c)]
    log = list(log)
    coords = arm.coordinates(log) if log else None
    reference = getattr(controller, "reference", None)
    events = sorted(brake_schedule, key=lambda e: e.t)
    n, r = arm.n, arm.actuation.r
    N = steps + 1
    out = dict(t=np.empty(N), q=np.empty((N, n)), qd=np.empty((N, n)), tau=np.empty((N, r)),
               locked=np.empty((N, n), bool), measure=np.full(N, np.nan),
               p=np.empty((N, len(log))), ref=np.full((N, len(controlled)), np.nan))
    from passivearm.model.describe import describe_arm

    spec = describe_arm(arm)
    memory = controller.reset()
    saturated = False
    ev = 0

    def set_brakes(cmd):
        sim.set_brakes(cmd)
        return sim.locked.copy()

    tau = np.zeros(r)
    k = 0

    t_settle = default_settle_time(controller, duration)

    def result(upto, error=None):
        engine = sim.meta() if hasattr(sim, "meta") else {}
        res = SimResult(**{key: v[:upto] for key, v in out.items()}, arm_spec=spec,
                        joint_names=tuple(arm.joint_names), coord_names=tuple(log),
                        controlled=controlled, joint_kinds=tuple(arm.joint_kinds),
                        active=tuple(int(i) for i in arm.actuation.active), memory=memory,
                        meta={
                            "arm": getattr(arm, "name", type(arm).__name__),
                            "controller": repr(controller), "dt_control": dt_control,
                            "substeps": sim.substeps, "duration": duration,
                            "q0": np.asarray(q0).tolist(), "t_settle": t_settle,
                            "torque_limit": sim._tmax.tolist(),
                            "active_joints": [arm.joint_names[i] for i in arm.actuation.active],
                            **engine, **(meta or {})})
        res.status = assess_run(res, arm, controller, error=error,
                                limits_engaged=getattr(sim, "limits_first", None))
        return res

    try:
        for k in range(N):
            t = k * dt_control
            sim.t = t
            while ev < len(events) and events[ev].t <= t + 1e-12:
                mask = sim.locked.copy()
                mask[arm.joint_index(events[ev].joint)] = events[ev].locked
                sim.set_brakes(mask)
                ev += 1
            q, qd = sim.q, sim.qd
            qs, qds = (sensor.read(q, qd, rng) if sensor else (q, qd))
            tau, memory, mu, _, saturated = control_period(
                controller, t, qs, qds, memory, sim.locked, saturated, clip=sim.clip,
                set_brakes=set_brakes)
            out["t"][k] = t
            out["q"][k] = sim.q
            out["qd"][k] = sim.qd
            out["tau"][k] = tau
            out["locked"][k] = sim.locked
            out["measure"][k] = mu
            if coords is not None:
                out["p"][k] = coords.value(q)
            if reference is not None and controlled:
                out["ref"][k] = reference(t)[0]
            if until is not None and until(t, qs, qds, memory):
                return result(k + 1)
            if k < N - 1:
                sim.step(tau)
    except PassiveArmError as e:
        e.result = result(k, e)
        raise
    return result(N)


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
