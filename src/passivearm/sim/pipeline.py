"""The hardware effects outside the plant, once per control period (docs/method.md section 12).

What the controller sees and what reaches the plant's motors, around the control period of
:func:`passivearm.sim.loop.run_loop`::

    measure:  q_s = res round((q + bias + noise w_q) / res),  qd_s = qd + bias + noise w_qd
              (or qd_s from a velocity estimator on q_s and the torque known to be sent)
    apply:    tau_k = clip(tau_k, actuator torque_limit)                 (saturation too)
              u_k = rate_limit(tau_{k - delay}, u_{k-1}, rate_limit dt) + noise_std w_k
              jitter: u_k takes effect U(0, J) after t_k

(models in :mod:`passivearm.sim.effects`; the formulas are the kernels of
:mod:`passivearm.kernels.effects` on the packed actuator table: ``sense``,
``difference_step``, ``kalman_step``, ``actuator_clip``, ``actuator_input``).
:class:`EffectsPipeline` holds the run's configuration and its random numbers (drawn once,
:meth:`~passivearm.sim.effects.Effects.draws`); its memory between periods is explicit
(:class:`PipelineMemory`, docs/design.md principle 4), so ``measure`` and ``apply`` are pure
steps of (k, inputs, memory). Without effects both are the identity. The plant-side effects
(friction, lag, brakes, disturbances) are the engine's (:class:`~passivearm.sim.plant.EffectPlant`);
the compiled form of this pipeline is :mod:`passivearm.kernels.hw`.
"""

from __future__ import annotations

import copy
import dataclasses
from typing import Any, NamedTuple

import numpy as np

from passivearm.control.estimation import FiniteDifference, ModelKalman
from passivearm.errors import ConfigError, InputError
from passivearm.kernels.effects import actuator_clip, actuator_input
from passivearm.sim.effects import EffectDraws, Effects, Sensor
from passivearm.sim.plant import effect_tables


class PipelineMemory(NamedTuple):
    """The effects' memory between control periods: ``estimator`` the velocity estimator's
    memory (None before the first reading), ``pending`` the torques (r,) computed and not yet
    applied (``Effects.delay`` of them, oldest first), ``u_prev`` (r,) the last actuator input
    before its noise (the rate limit's start), ``tau_known`` (r,) the last torque sent (what
    the estimator knows of the input), N m."""

    estimator: Any
    pending: tuple
    u_prev: np.ndarray
    tau_known: np.ndarray


class Applied(NamedTuple):
    """One period's command path (:meth:`EffectsPipeline.apply`): ``tau`` (r,) the torque
    after the actuator's clip (recorded as the controller's torque), ``u`` (r,) the actuator
    input held over the period, ``saturated`` whether the actuator's clip changed tau,
    ``memory`` the pipeline's new memory."""

    tau: np.ndarray
    u: np.ndarray
    saturated: bool
    memory: PipelineMemory


class EffectsPipeline:
    """Sensor, velocity estimator, computation delay and actuator command path of one run
    (module doc).

    Parameters
    ----------
    effects : :class:`~passivearm.sim.effects.Effects` or None (identity).
    arm : the plant (sizes).  model : the controller's arm (a Kalman estimator's model).
    dt_control : s.  rng : numpy Generator (the run's noise and jitter).
    periods : control instants of the run (one draw each, recorded or not).
    """

    def __init__(self, effects: Effects | None, arm, model, dt_control: float, rng,
                 periods: int):
        self.effects = effects
        self.n, self.r = n, r = arm.n, arm.actuation.r
        self.sensor = self.estimator = self.EA = None
        self.delay, self.jitter = 0, 0.0
        self.draws = EffectDraws(np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, r)),
                                 np.zeros(0))
        if effects is None:
            return
        self.draws = effects.draws(rng, periods, n, r)
        self.sensor = effects.sensor
        self.estimator = velocity_estimator(effects, arm, model, dt_control)
        if effects.actuator is not None:  # the packed actuator table (kernels.effects)
            self.EA = effect_tables(arm, effects, dt_control)[1]
        self.delay, self.jitter = effects.delay, effects.jitter

    @property
    def jitters(self) -> bool:
        """Whether the torques take effect after a random delay (``Effects.jitter`` > 0)."""
        return self.jitter > 0

    def reset(self) -> PipelineMemory:
        """The memory before the first period: no estimate yet, ``delay`` zero torques
        pending, zero previous input."""
        z = np.zeros(self.r)
        return PipelineMemory(None, tuple(z.copy() for _ in range(self.delay)), z, z)

    def measure(self, k: int, q, qd, commanded, memory: PipelineMemory,
                period: float | None = None):
        """(q_s, qd_s, memory): what the controller sees at the k-th control instant of the
        true state q, qd (n,) (rad, rad/s): the sensor's reading (noise draw k), the
        velocity replaced by the estimator's (zero at the first reading); ``commanded`` (n,)
        bool the brake states the estimator is told, ``period`` the time since the previous
        reading when it is not dt_control (the run's shortened last period). Without effects
        (q, qd, memory), the same arrays."""
        if self.effects is None:
            return q, qd, memory
        s = self.sensor
        qs, qds = (s.measure(q, qd, self.draws.zq[k], self.draws.zqd[k]) if s is not None
                   else (q.copy(), qd.copy()))
        est = self.estimator
        if est is None:
            return qs, qds, memory
        if period is not None:
            est = estimator_for_period(est, period)
        if memory.estimator is None:
            return qs, np.zeros(self.n), memory._replace(estimator=est.reset(qs))
        qds, em = est.step(memory.estimator, qs, memory.tau_known, commanded)
        return qs, qds, memory._replace(estimator=em)

    def apply(self, k: int, tau, memory: PipelineMemory) -> Applied:
        """The command path of the k-th period (module doc) for the torque ``tau`` (r,) N m
        the control period gave (already clipped to the engine's limits): the actuator's
        clip, the delay line, the rate limit and the noise (draw k). Without effects
        ``Applied(tau, tau, False, memory)``."""
        if self.effects is None:
            return Applied(tau, tau, False, memory)
        saturated = False
        if self.EA is not None:
            tau = np.array(tau, float)
            saturated = bool(actuator_clip(self.EA, tau))
        pending = memory.pending
        if self.delay:
            line = pending + (tau,)
            u, pending = line[0], line[1:]
        else:
            u = tau
        u_prev = memory.u_prev
        if self.EA is not None:
            u, u_prev = np.array(u, float), np.array(u_prev, float)
            actuator_input(self.EA, u_prev, np.ascontiguousarray(self.draws.ztau[k]), u)
        else:
            u_prev = u
        return Applied(tau, u, saturated, PipelineMemory(memory.estimator, pending, u_prev,
                                                         tau))

    def hold_delay(self, k: int) -> float:
        """The k-th period's jitter: the torque takes effect this long after t_k, s."""
        return self.jitter * float(self.draws.ujit[k]) if self.jitters else 0.0


def merge_sensor(effects: Effects | None, sensor: Sensor | None) -> Effects | None:
    """The run's effects with a ``sensor=`` argument folded in (the same as
    ``effects=Effects(sensor=...)``); InputError for the wrong types, ConfigError for two
    different sensors."""
    if effects is not None and not isinstance(effects, Effects):
        raise InputError(f"effects = {effects!r} must be a passivearm.sim.effects.Effects")
    if sensor is None:
        return effects
    if not isinstance(sensor, Sensor):
        raise InputError(f"sensor = {sensor!r} must be a passivearm.sim.effects.Sensor")
    if effects is not None and effects.sensor is not None and effects.sensor != sensor:
        raise ConfigError("give the sensor as sensor= or as effects.sensor, not both")
    return dataclasses.replace(effects or Effects(), sensor=sensor)


def velocity_estimator(effects: Effects | None, arm, model, dt_control: float):
    """The velocity estimator the effects ask for (None: the sensor's velocity is used):
    ``effects.estimator`` if given, else the one named by ``effects.sensor.velocity``
    (the Kalman filter runs on the controller's ``model`` arm)."""
    if effects is None:
        return None
    if effects.estimator is not None:
        return effects.estimator
    s = effects.sensor
    if s is None or s.velocity == "measured":
        return None
    if s.velocity == "difference":
        return FiniteDifference(dt_control, cutoff=s.cutoff)
    a = s.arrays(arm.n)
    std = np.sqrt(a["noise"] ** 2 + a["resolution"] ** 2 / 12.0)
    return ModelKalman(model, dt_control, position_std=std,
                       acceleration_std=s.acceleration_std)


def estimator_for_period(estimator, hold: float):
    """The velocity estimator for one period of ``hold`` s instead of its own (the run's
    shortened last period): a :class:`FiniteDifference` over hold (its low-pass for that
    step), any other with a ``dt`` attribute a copy with dt = hold (:class:`ModelKalman`
    predicts over hold, with its gain kept); one without, itself."""
    if isinstance(estimator, FiniteDifference):
        return FiniteDifference(hold, cutoff=estimator.cutoff)
    if hasattr(estimator, "dt"):
        other = copy.copy(estimator)
        other.dt = float(hold)
        return other
    return estimator
