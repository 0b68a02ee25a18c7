"""Exceptions raised by passivearm.

Every error a user can cause has its own class, and every message is one line that says what
is wrong and what to do. All derive from :class:`PassiveArmError`, so ``except
PassiveArmError`` catches them all; each also derives from the builtin that fits (mostly
``ValueError``) so generic handlers keep working.
"""

from __future__ import annotations

from typing import Any


class PassiveArmError(Exception):
    """Base class of every passivearm error.

    Attributes
    ----------
    result : SimResult or None
        The run up to the failure, where a simulation or a rollout stopped on this error and
        attached it (``simulate``, ``rollout``: a NonFiniteError or DynamicSingularityError);
        None otherwise.
    """

    result: Any = None


class ModelError(PassiveArmError, ValueError):
    """Invalid arm parameters: non-positive mass or length, non-finite values, bad shapes."""


class ModelFileError(ModelError):
    """A URDF or MJCF file that is missing, malformed, or describes an unsupported arm."""


class UnknownNameError(PassiveArmError, ValueError):
    """A joint, frame or coordinate name that the arm does not have."""


class ActuationError(PassiveArmError, ValueError):
    """Inconsistent actuation: wrong number of controlled coordinates for the motors, a brake
    on an active joint, a torque on a passive joint."""


class InputError(PassiveArmError, ValueError, TypeError):
    """A value of the wrong type or shape given to the API: a string where numbers are
    expected, a complex number, None, an array of the wrong length. The message names the
    argument and the shape it must have. Derives from both ValueError and TypeError."""


class NonFiniteError(PassiveArmError, ValueError):
    """NaN or infinity in a state, a parameter or a reference."""


class DynamicSingularityError(PassiveArmError, ArithmeticError):
    """The coupling law's matrix [M_p; J_y] (docs/method.md section 5) is singular or too
    close to it.

    Attributes
    ----------
    measure : float
        The signed singularity measure at the failing state (see
        :func:`passivearm.control.law.coupling_law`).
    """

    def __init__(self, message: str, measure: float = 0.0):
        super().__init__(message)
        self.measure = float(measure)


class KinematicSingularityError(PassiveArmError, ArithmeticError):
    """The operational Jacobian J is singular where the explicit form (eq 8) needs J^-1."""


class UnreachableError(PassiveArmError, ValueError):
    """A target outside the arm's workspace."""


class ConfigError(PassiveArmError, ValueError):
    """An invalid simulation, controller or scenario setting (the message names the key)."""


class NotAtRestError(ConfigError):
    """A motion that must start at rest (a brake point-to-point move) was given a moving start
    state."""


class NotAnEquilibriumError(ConfigError):
    """A posture that the arm cannot hold at rest: a free passive joint (no motor, brake
    released) needs a torque there (passivearm.model.symbolic.linearise)."""


class UnsafeNameError(ConfigError):
    """A name (joint, link, frame, body, coordinate, scenario, arm) that holds a character
    passivearm refuses (control characters, quotes, backslashes, ``<``, ``>``, ``/*``,
    ``*/``: :mod:`passivearm.safetext`); the message names the character, the name and the
    file or argument it came from."""


class RunSizeError(ConfigError):
    """A run whose results would not fit the memory budget, or whose step count is beyond
    the stated limits (see :mod:`passivearm.sim.simulate`): thin the record
    (``record_every``), shorten the run or raise the budget."""


class UnboundedTorqueError(DynamicSingularityError):
    """The coupling law would demand a torque beyond the stated bound (or a non-finite one)
    under the ``"raise"`` policy. Attributes ``measure`` (as for the base class), ``torque``
    (N m, the demanded torques) and ``bound`` (N m)."""

    def __init__(self, message: str, measure: float = 0.0, torque=None, bound=None):
        super().__init__(message, measure)
        self.torque = torque
        self.bound = bound


class PlanningError(PassiveArmError, RuntimeError):
    """A motion planner could not find a feasible phase schedule."""


class OptimisationError(PlanningError):
    """The trajectory optimiser (:mod:`passivearm.optimal`) did not converge; the message
    says how IPOPT ended and what to try."""


class MissingDependencyError(PassiveArmError, ImportError):
    """An optional dependency (an extra of passivearm) is not installed; the message names
    the extra and the command that installs it (:func:`passivearm._optional.require`).

    Attributes
    ----------
    module : the import name that failed.  extra : the passivearm extra that provides it.
    """

    def __init__(self, message: str, *, module: str = "", extra: str = ""):
        super().__init__(message)
        self.module = module
        self.extra = extra


class UnsupportedArmError(ModelError):
    """An arm (or a model feature, or a coordinate) that the symbolic model and the code
    generated from it do not support (passivearm.model.symbolic, passivearm.codegen)."""
