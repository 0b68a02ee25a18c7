"""The built-in engine: RK4 on the arm's own M and b, one control period at a time with a
held torque (docs/design.md principle 5).

:class:`Simulator` is an :class:`~passivearm.sim.engine.Engine`: the planar arms step in one
compiled call per period (finite check, clip, RK4, divergence check), other arms through
:func:`passivearm.sim.dynamics.rk4_step`, with the joints' stops of a loaded arm, or through
:class:`~passivearm.sim.plant.EffectPlant` under plant-side hardware effects (friction,
lag, finite and delayed brakes, disturbances, jitter). Engaging a brake on a moving joint
applies the impact of :func:`passivearm.sim.dynamics.brake_impact` (principle 6).
"""

from __future__ import annotations

import numpy as np

from passivearm.errors import (
    ConfigError,
    NonFiniteError,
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
from passivearm.sim.effects import Effects
from passivearm.sim.engine import (
    EngineBase,
    checked_delay,
    checked_hold,
    new_stops,
    stop_hits,
)
from passivearm.sim.plant import EffectPlant
from passivearm.sim.timing import control_timing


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
        self.locked = self._brake_mask(locked)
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
        new = self._brake_mask(locked)
        if self._plant is not None:
            self._plant.command_brakes(self.t, new)
            self.locked = self._plant.engaged.copy()
            self.qd = self._plant.qd
            return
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
        assert p is not None  # step() comes here only with the effect plant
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
