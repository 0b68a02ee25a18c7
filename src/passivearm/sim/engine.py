"""The declared engine interface: what the sample-and-hold loop needs from a plant.

:func:`passivearm.sim.simulate.run_loop` drives any :class:`Engine`: the built-in
:class:`~passivearm.sim.simulate.Simulator` (RK4 on the arm's own M and b) and
:class:`~passivearm.sim.mujoco_engine.MujocoSimulator` (MuJoCo's integrator) are two. At each
control instant the loop reads ``q``, ``qd``, ``locked``, runs the control period
(:func:`passivearm.control.interface.control_period`, which may call :meth:`set_brakes`
and calls :meth:`clip`) and holds the torque with :meth:`step` (docs/design.md principle 5).
:class:`EngineBase` holds what every engine shares (brake masks, the clip).
"""

from __future__ import annotations

from typing import Any, Protocol, runtime_checkable

import numpy as np

from passivearm.errors import ActuationError, InputError, NonFiniteError
from passivearm.kernels.limits import clip_torque


@runtime_checkable
class Engine(Protocol):
    """A plant stepped one control period at a time with a held torque (module doc).

    Attributes: ``arm`` (the plant's :class:`~passivearm.model.Arm`), ``dt_control`` (s),
    ``substeps`` (integrator steps per period), ``t`` (s, settable), ``q``, ``qd`` (n,) the
    state, ``locked`` (n,) bool the brake states. Optionally ``meta() -> dict`` describing
    the engine for the result.
    """

    arm: Any
    dt_control: float
    substeps: int
    t: float
    q: np.ndarray
    qd: np.ndarray
    locked: np.ndarray

    def reset(self, q0, qd0=None, locked=None, t0: float = 0.0) -> tuple[np.ndarray,
                                                                          np.ndarray]:
        """Set the state (locking at reset is an impact); returns (q, qd)."""
        ...

    def set_brakes(self, locked) -> None:
        """Change the brake states; a newly engaged brake applies the impact."""
        ...

    def clip(self, tau) -> tuple[np.ndarray, bool]:
        """tau clipped to the motors' limits, and whether it was."""
        ...

    def step(self, tau, *, hold: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Hold tau (r,) for one control period (``hold`` s instead, 0 < hold <= dt_control:
        the shortened last period of a run whose duration is not a whole number of
        periods); (q, qd) after. An engine whose step has no ``hold`` runs whole periods
        only (``run_loop`` then refuses such a duration)."""
        ...


class EngineBase:
    """What every engine shares: brake masks from names, indices or booleans, and clipping
    to the motors' torque limits. Subclasses set ``arm`` and ``_tmax`` (r,) N m."""

    arm: Any
    _tmax: np.ndarray
    t: float
    locked: np.ndarray

    @property
    def commanded(self) -> np.ndarray:
        """The brake states last commanded (n,) bool: the engaged ones (``locked``) on an
        engine without brake delays. The loop gives them to the controller and to a velocity
        estimator (which must know which joints are held)."""
        return self.locked.copy()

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
