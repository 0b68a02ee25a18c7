"""The declared controller interface, its output type, and the one control period.

Every controller passivearm runs (in :func:`passivearm.simulate`, on MuJoCo, on hardware
through :class:`passivearm.hardware.ControlLoop`) is a :class:`Controller`: a fresh memory
from ``reset()``, then once per control period

    tau, memory, mu = controller.compute(t, q, qd, memory, locked, saturated)

returning a :class:`ControlOutput` (it unpacks as that 3-tuple). A controller that also
commands brakes (the brake sequencers: :class:`~passivearm.motion.ptp.PTPController`) is a
:class:`BrakeCommander` too. :func:`control_period` is the period itself, written once:
brake command, compute, clip to the motors' limits, saturation flag for the next period's
anti-windup (docs/design.md principles 4 and 5). A :class:`Stepper` is the stateful form for
a kilohertz loop (``CouplingController.fast()``).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, NamedTuple, Protocol, runtime_checkable

import numpy as np

from passivearm.errors import NonFiniteError


class ControlOutput(NamedTuple):
    """What one control step returns: tau (r,) generalized forces (N m on hinges, N on
    slides), the controller's new memory, and the singularity measure mu (dimensionless,
    docs/method.md section 5; NaN when the controller has none)."""

    tau: np.ndarray
    memory: Any
    mu: float


@runtime_checkable
class Controller(Protocol):
    """A controller (module doc): memory is explicit, so ``compute`` is a pure step.

    ``compute(t, q, qd, memory, locked=None, saturated=False) -> ControlOutput``: t in s,
    q, qd (n,) the measured joint state, locked (n,) bool brake states, saturated: the
    previous torque was clipped (freeze the integral).
    """

    def reset(self) -> Any:
        """A fresh memory for the first call of :meth:`compute`."""
        ...

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, memory: Any,
                locked: np.ndarray | None = None, saturated: bool = False) -> ControlOutput:
        """One control step (class doc)."""
        ...


@runtime_checkable
class BrakeCommander(Protocol):
    """The optional brake part of a controller: called before :meth:`Controller.compute` in
    every period; returns the brake states (n,) bool to apply now, or None to leave them."""

    def brake_command(self, t: float, q: np.ndarray, qd: np.ndarray, memory: Any,
                      locked: np.ndarray) -> np.ndarray | None:
        """Brake states to apply at t (class doc)."""
        ...


@runtime_checkable
class Stepper(Protocol):
    """A controller with its memory inside, for a fixed-rate loop: ``tau = s.step(t, q,
    qd)`` (r,), overwritten by the next call. ``CouplingController.fast()`` gives one for
    every arm type (compiled for planar arms)."""

    def reset(self, memory: Any = None) -> None:
        """Fresh memory (or load ``memory``)."""
        ...

    def set_locked(self, locked: np.ndarray) -> None:
        """Brake states (n,) bool for the following steps."""
        ...

    def step(self, t: float, q: np.ndarray, qd: np.ndarray,
             saturated: bool = False) -> np.ndarray:
        """tau (r,) at time t for the state q, qd."""
        ...

    @property
    def memory(self) -> Any:
        """The memory after the last step."""
        ...

    @property
    def measure(self) -> float:
        """Singularity measure of the last step."""
        ...


class PeriodInputs(NamedTuple):
    """What the loop evaluates once per control period and hands to both the controller and
    the record: ``ref`` the reference at t, (y_d, yd_d, ydd_d) each (r,) in the controlled
    coordinates' units (None: not evaluated), ``kinematics`` (y (k,), J_y (k, n),
    Jdot_y qd (k,)) of the controller's coordinates at the sensed state (None: the
    controller evaluates them itself, fused with M and b in one compiled pass)."""

    ref: tuple | None
    kinematics: tuple | None


@runtime_checkable
class Tracker(Protocol):
    """The optional tracking part of a controller (:class:`~passivearm.control.coupling.
    CouplingController`): its ``reference`` (t -> (y_d, yd_d, ydd_d)) and ``coords`` (the
    controlled :class:`~passivearm.model.CoordinateSet`), whether it takes the coordinates'
    kinematics from the caller (``takes_kinematics``), and ``compute(..., inputs=
    PeriodInputs)`` using them instead of evaluating its own (the same numbers)."""

    reference: Any
    coords: Any

    @property
    def takes_kinematics(self) -> bool:
        """Whether ``inputs.kinematics`` is used (else the controller's pass computes it)."""
        ...

    def compute(self, t: float, q: np.ndarray, qd: np.ndarray, memory: Any,
                locked: np.ndarray | None = None, saturated: bool = False, *,
                inputs: PeriodInputs | None = None) -> ControlOutput:
        """One control step on the period's inputs (class doc)."""
        ...


def period_state(t: float, q, qd, n: int, locked=None) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """(q (n,), qd (n,) float arrays, locked (n,) bool: all released for None) of one control
    period's inputs, the check every ``compute`` opens with: NonFiniteError when q or qd
    holds a NaN or an infinity."""
    q = np.asarray(q, float)
    qd = np.asarray(qd, float)
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        raise NonFiniteError(f"state is not finite at t={t:g} s")
    lk = np.zeros(n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
    return q, qd, lk


class Period(NamedTuple):
    """One control period's outcome (:func:`control_period`): tau (r,) after the clip,
    memory, mu, locked (n,) bool the brake states the torque was computed for, saturated
    (the clip changed tau)."""

    tau: np.ndarray
    memory: Any
    mu: float
    locked: np.ndarray | None
    saturated: bool


def control_period(controller, t: float, q, qd, memory, locked, saturated: bool, *,
                   clip: Callable[[np.ndarray], tuple[np.ndarray, bool]] | None = None,
                   set_brakes: Callable[[np.ndarray], np.ndarray] | None = None,
                   inputs: PeriodInputs | None = None) -> Period:
    """The control period, once for the simulator, MuJoCo and hardware (module doc).

        locked <- brake_command(t, q, qd, memory, locked)     (if the controller has one)
        tau, memory, mu = compute(t, q, qd, memory, locked, saturated)
        tau_c = clip(tau),  saturated = (tau_c != tau)

    Parameters
    ----------
    controller : a :class:`Controller` (and maybe :class:`BrakeCommander`).
    t : s.  q, qd : (n,) the sensed state.  memory : from ``reset()`` or the last period.
    locked : (n,) bool brake states now (None: unknown, passed on as None).
    saturated : the last period's torque was clipped.
    clip : tau -> (tau clipped, whether it changed); None: no limit (never saturated).
    set_brakes : applies a brake command to the plant and returns the brake states that
        hold afterwards (the simulator's impact happens there); None: the command is taken
        as the new states.
    inputs : the period's reference and kinematics, evaluated once by the caller, for a
        :class:`Tracker` (``compute(..., inputs=inputs)``); None: the controller evaluates
        its own.

    Returns
    -------
    Period
        As on hardware, a brake engaged now shows in the next sample, not in this torque's
        state: the torque is computed for the commanded brake states on the sensed q, qd.
    """
    lk = None if locked is None else np.array(locked, dtype=bool)
    if hasattr(controller, "brake_command"):
        cmd = controller.brake_command(t, q, qd, memory, None if lk is None else lk.copy())
        if cmd is not None:
            lk = np.array(set_brakes(cmd) if set_brakes is not None else cmd, dtype=bool)
    lk_c = None if lk is None else lk.copy()
    if inputs is None:
        tau, memory, mu = controller.compute(t, q, qd, memory, lk_c, saturated)
    else:
        tau, memory, mu = controller.compute(t, q, qd, memory, lk_c, saturated, inputs=inputs)
    if clip is None:
        return Period(np.asarray(tau), memory, mu, lk, False)
    tau, saturated = clip(tau)
    return Period(tau, memory, mu, lk, saturated)


class ControllerStep:
    """The :class:`Stepper` of any :class:`Controller` (for arms without a compiled step:
    URDF and MJCF arms, or any controller): holds the memory and the brake states and calls
    ``compute`` once per :meth:`step`; the numbers of ``compute``.

    >>> s = ControllerStep(controller)      # or controller.fast() for a CouplingController
    >>> tau = s.step(t, q, qd)              # (r,)
    >>> s.memory, s.measure
    """

    def __init__(self, controller, *, locked=None):
        self.controller = controller
        arm = getattr(controller, "arm", None)
        n = arm.n if arm is not None else (0 if locked is None else len(locked))
        self.locked = (np.zeros(n, np.bool_) if locked is None
                       else np.array(locked, dtype=np.bool_))
        self._memory = controller.reset()
        self._mu = float("nan")
        self.tau = np.zeros(getattr(getattr(arm, "actuation", None), "r", 0))

    def reset(self, memory=None) -> None:
        """Fresh memory (``controller.reset()``), or load ``memory``."""
        self._memory = self.controller.reset() if memory is None else memory
        self._mu = float("nan")

    def set_locked(self, locked) -> None:
        """Brake states (n,) bool for the following steps."""
        self.locked = np.array(locked, dtype=np.bool_)

    @property
    def memory(self):
        """The controller's memory after the last step."""
        return self._memory

    @property
    def measure(self) -> float:
        """Singularity measure of the last step (NaN before the first)."""
        return self._mu

    def step(self, t, q, qd, saturated: bool = False) -> np.ndarray:
        """tau (r,) for time t (s) and the state q, qd (n,); raises what compute raises."""
        tau, self._memory, mu = self.controller.compute(t, q, qd, self._memory,
                                                        self.locked, saturated)
        self._mu = float(mu)
        self.tau = np.asarray(tau)
        return self.tau
