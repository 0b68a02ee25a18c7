"""The declared engine interface: what the sample-and-hold loop needs from a plant.

:func:`passivearm.sim.loop.run_loop` drives any :class:`Engine`: the built-in
:class:`~passivearm.sim.simulator.Simulator` (RK4 on the arm's own M and b) and
:class:`~passivearm.sim.mujoco_engine.MujocoSimulator` (MuJoCo's integrator) are two. At each
control instant t_k the loop sets ``t``, calls :meth:`~Engine.advance_brakes` (delayed brake
transitions due by t_k), applies the brake events (:meth:`~Engine.set_brakes` on
:attr:`~Engine.commanded`), reads ``q``, ``qd``, runs the control period
(:func:`passivearm.control.interface.control_period`, which may call :meth:`set_brakes`
and calls :meth:`clip`), records ``q``, ``qd``, ``locked``, :attr:`~Engine.stuck`, and holds
the torque with :meth:`step` (docs/design.md principle 5); the result takes
:meth:`~Engine.meta`, :attr:`~Engine.torque_limit` and :attr:`~Engine.limits_first`.
Every member the loop uses is declared here; :class:`EngineBase` holds what every engine
shares (brake masks, the clip, the stop record) and the defaults of an engine without
delayed brakes, friction or limit constraints.
"""

from __future__ import annotations

import inspect
from typing import Any, Protocol, runtime_checkable

import numpy as np

from passivearm._checks import real_number
from passivearm.errors import ActuationError, ConfigError, InputError, NonFiniteError
from passivearm.kernels.limits import clip_torque


@runtime_checkable
class Engine(Protocol):
    """A plant stepped one control period at a time with a held torque (module doc).

    Attributes: ``arm`` (the plant's :class:`~passivearm.model.Arm`), ``dt_control`` (s),
    ``substeps`` (integrator steps per period), ``t`` (s, settable), ``q``, ``qd`` (n,) the
    state, ``locked`` (n,) bool the brake states engaged now, ``commanded`` (n,) bool the
    brake states last commanded (``locked`` after a brake delay), ``stuck`` (n,) bool the
    joints held by static friction or a finite brake, ``torque_limit`` (r,) the motors'
    limits (N m or N; inf: none), ``plant_effects`` the plant-side
    :class:`~passivearm.sim.effects.Effects` the engine integrates (None: none),
    ``holds_shorter`` whether :meth:`step` takes ``hold=``, ``limits_first`` {joint index:
    first time s} of the engine's limit constraints (None: the engine has none).
    """

    arm: Any
    dt_control: float
    substeps: int
    t: float
    q: np.ndarray
    qd: np.ndarray
    locked: np.ndarray

    @property
    def commanded(self) -> np.ndarray: ...

    @property
    def stuck(self) -> np.ndarray: ...

    @property
    def torque_limit(self) -> np.ndarray: ...

    @property
    def plant_effects(self) -> Any: ...

    @property
    def holds_shorter(self) -> bool: ...

    @property
    def limits_first(self) -> dict[int, float] | None: ...

    def reset(self, q0, qd0=None, locked=None, t0: float = 0.0) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        """Set the state (locking at reset is an impact); returns (q, qd)."""
        ...

    def set_brakes(self, locked) -> None:
        """Change the brake states; a newly engaged brake applies the impact."""
        ...

    def advance_brakes(self, t: float) -> None:
        """Apply the delayed brake transitions due at or before t (s)."""
        ...

    def clip(self, tau) -> tuple[np.ndarray, bool]:
        """tau clipped to the motors' limits, and whether it was."""
        ...

    def step(self, tau, *, hold: float | None = None, delay: float = 0.0
             ) -> tuple[np.ndarray, np.ndarray]:
        """Hold tau (r,) for one control period (``hold`` s instead, 0 < hold <= dt_control:
        the shortened last period of a run whose duration is not a whole number of
        periods; ``delay`` s, 0 <= delay < dt_control: the previous torque held that long
        first, sampling jitter); (q, qd) after. An engine whose step has no ``hold`` runs
        whole periods only (``holds_shorter`` False: ``run_loop`` then refuses such a
        duration)."""
        ...

    def meta(self) -> dict:
        """What the result records about the engine (``result.meta``)."""
        ...


class EngineBase:
    """What every engine shares: brake masks from names, indices or booleans, clipping to
    the motors' torque limits, and the defaults of the :class:`Engine` members an engine
    without delayed brakes, friction, plant-side effects or limit constraints has.
    Subclasses set ``arm`` and ``_tmax`` (r,) N m."""

    arm: Any
    _tmax: np.ndarray
    t: float
    locked: np.ndarray
    #: {joint index: first time s} of the engine's limit constraints (None: it has none)
    limits_first: dict[int, float] | None = None

    @property
    def commanded(self) -> np.ndarray:
        """The brake states last commanded (n,) bool: the engaged ones (``locked``) on an
        engine without brake delays. The loop gives them to the controller and to a velocity
        estimator (which must know which joints are held)."""
        return self.locked.copy()

    @property
    def stuck(self) -> np.ndarray:
        """Joints held by static friction or a finite brake (n,) bool: none here."""
        return np.zeros(self.arm.n, np.bool_)

    @property
    def torque_limit(self) -> np.ndarray:
        """The motors' torque limits (r,), N m or N (inf: none); a copy."""
        return np.array(self._tmax, dtype=float)

    @property
    def plant_effects(self):
        """The plant-side :class:`~passivearm.sim.effects.Effects` the engine integrates
        (friction, lag, finite or delayed brakes, disturbances, jitter): None here."""
        return None

    @property
    def holds_shorter(self) -> bool:
        """Whether :meth:`step` takes ``hold=`` (a shortened period), from its signature."""
        try:
            params = inspect.signature(self.step).parameters  # type: ignore[attr-defined]
        except (TypeError, ValueError):
            return False
        return "hold" in params or any(p.kind is p.VAR_KEYWORD for p in params.values())

    def advance_brakes(self, t: float) -> None:
        """Apply the delayed brake transitions due at or before t: none without delays."""

    def meta(self) -> dict:
        """What the result records about this engine: nothing here."""
        return {}

    def _lock_mask(self, locked) -> np.ndarray:
        n = self.arm.n
        if locked is None:
            return np.zeros(n, np.bool_)
        if isinstance(locked, (str, int, np.integer)) and not isinstance(locked, bool):
            locked = [locked]
        arr = np.asarray(locked)
        if arr.dtype == np.bool_:
            if arr.shape != (n,):
                raise InputError(f"brake states have shape {arr.shape}; give {n} booleans or "
                                 "joint names")
            return arr.copy()
        mask = np.zeros(n, np.bool_)
        for j in locked:
            mask[self.arm.joint_index(j)] = True
        return mask

    def _brake_mask(self, locked) -> np.ndarray:
        """:meth:`_lock_mask`; :class:`ActuationError` if it locks a joint without a brake."""
        mask = self._lock_mask(locked)
        names, brakes = self.arm.joint_names, self.arm.actuation.brakes
        bad = [names[i] for i in np.flatnonzero(mask) if i not in brakes]
        if bad:
            raise ActuationError(f"joints {bad} have no brake to lock; brakes are on "
                                 f"{[names[i] for i in brakes]}")
        return mask

    def clip(self, tau) -> tuple[np.ndarray, bool]:
        """tau (r,) N m clipped to the torque limits, and whether it was (the compiled
        rollouts' clip, :func:`passivearm.kernels.limits.clip_torque`)."""
        return clip_torques(tau, self._tmax)

    def checked_torque(self, tau) -> np.ndarray:
        """tau (r,) N m as every engine's step holds it: :class:`ActuationError` for another
        shape, :class:`NonFiniteError` for NaN/inf, then clipped (:meth:`clip`)."""
        tau = np.asarray(tau, dtype=float)
        if tau.shape != self._tmax.shape:
            raise ActuationError(f"torque has shape {tau.shape}; the arm has "
                                 f"{self._tmax.size} motors")
        if not np.all(np.isfinite(tau)):
            raise NonFiniteError(f"torque is not finite at t={self.t:g} s: {tau.tolist()}")
        return self.clip(tau)[0]


def clip_torques(tau, tau_max) -> tuple[np.ndarray, bool]:
    """(tau clipped to +-tau_max, whether any torque changed): tau (r,) N m, tau_max (r,)
    N m (inf: no limit; a scalar on either side is taken for every motor).
    :class:`ActuationError` if the lengths differ. The one clip
    (:func:`passivearm.kernels.limits.clip_torque`)."""
    tau_max = np.asarray(tau_max, dtype=float)
    tau = np.asarray(tau, dtype=float)
    if tau_max.ndim == 0:
        tau_max = np.full(tau.shape if tau.ndim else (1,), float(tau_max))
    if tau.ndim == 0:
        tau = np.full(tau_max.shape, float(tau))
    if tau.shape != tau_max.shape:
        raise ActuationError(f"torque has shape {tau.shape}; the arm has {tau_max.size} "
                             "motors")
    out = np.empty(tau_max.shape)
    saturated = clip_torque(tau, tau_max, np.arange(tau_max.size), out)
    return out, bool(saturated)


def checked_hold(hold, dt_control: float) -> float:
    """``hold`` (s) checked: 0 < hold <= dt_control (an engine's shortened period)."""
    hold = real_number("hold", hold, positive=True)
    if hold > dt_control * (1.0 + 1e-12):
        raise ConfigError(f"hold = {hold:g} s is longer than the control period "
                          f"{dt_control:g} s; a period is held at most dt_control")
    return min(float(hold), float(dt_control))


def checked_delay(delay, dt_control: float) -> float:
    """The jitter ``delay`` (s) checked: 0 <= delay < dt_control."""
    delay = float(delay)
    if not (0.0 <= delay < dt_control):
        raise ConfigError(f"jitter delay {delay:g} s must lie in [0, dt_control)")
    return delay


def new_stops(n: int) -> np.ndarray:
    """An empty record of stop hits (4, n): per joint the first time of a hit (s, NaN:
    none), |qd| at it, the largest |qd| at any hit (rad/s or m/s), the side of the first
    (-1 lower, +1 upper)."""
    return np.vstack([np.full((1, n), np.nan), np.zeros((3, n))])


def stop_hits(arm, stops, lo, hi, how: str = "the engine's stop engaged") -> list[dict]:
    """The stop hits an engine recorded, stops (4, n) (:func:`new_stops`), as the result's
    ``meta["joint_stops"]``: one dict per joint hit (joint, side, stop, t, speed,
    max_speed, how)."""
    out = []
    for j in np.flatnonzero(np.isfinite(stops[0])):
        side = "lower" if stops[3, j] < 0 else "upper"
        out.append({"joint": arm.joint_names[j], "side": side,
                    "stop": float(lo[j] if side == "lower" else hi[j]),
                    "t": float(stops[0, j]), "speed": float(stops[1, j]),
                    "max_speed": float(stops[2, j]), "how": how})
    return out
