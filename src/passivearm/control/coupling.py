"""The coupling controller: eq (9) outer loop + eq (8) law (stacked form), one call per period.

A controller is called as ``tau, memory, measure = ctrl.compute(t, q, qd, memory, locked)``
with ``memory = ctrl.reset()`` first. The memory (the PID integral and the time of the last
call) is explicit, so the same object runs in the simulator, on MuJoCo's physics and on
hardware, and a test can call it as a pure function.

With every brake of the arm released, the controlled coordinates y (exactly r of them: one
per motor) follow the reference while the compensating ones move as the coupling dictates.
With brakes locked, the locked joints are constraints (see :mod:`passivearm.control.law`), so
the same controller, given r coordinates that the free joints can move (for example the
active joint angles), is the computed-torque controller of the locked phase.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from passivearm.control.law import OK, SingularityPolicy, coupling_law_kernel
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.errors import ActuationError, DynamicSingularityError, NonFiniteError


class CouplingController:
    """Control r operational coordinates of an arm with r motors (METHOD.md sections 3-4).

    Parameters
    ----------
    arm : the :class:`~passivearm.model.Arm`.
    controlled : r coordinate names (e.g. ``["y"]``), one per motor, or a
        :class:`~passivearm.model.CoordinateSet` of r components (e.g. path coordinates).
    reference : callable t -> (y_d, yd_d, ydd_d), each (r,), e.g. :class:`Step`.
    gains : :class:`PIDGains`; default critically damped at 10 rad/s with integral.
    policy : :class:`SingularityPolicy`; default raise below |mu| = 1e-3.
    feedforward : add ydd_d of the reference (eq 9); default True.
    compensating : names of the other n - r coordinates (for logging and the explicit form);
        optional.
    """

    def __init__(self, arm, controlled: Sequence[str], *, reference,
                 gains: PIDGains | None = None, policy: SingularityPolicy | None = None,
                 feedforward: bool = True, compensating: Sequence[str] | None = None):
        from passivearm.model.base import CoordinateSet

        if isinstance(controlled, str):
            controlled = [controlled]
        r = arm.actuation.r
        names = list(controlled.names if isinstance(controlled, CoordinateSet) else controlled)
        if len(names) != r:
            raise ActuationError(
                f"{len(names)} controlled coordinate(s) {names} given, but the "
                f"arm has {r} motor(s): choose exactly {r}")
        self.arm = arm
        self.coords = (controlled if isinstance(controlled, CoordinateSet)
                       else arm.coordinates(names))
        self.controlled = tuple(self.coords.names)
        self.compensating = None if compensating is None else tuple(compensating)
        if self.compensating is not None:
            arm.coordinates(list(self.compensating))  # validates names
            if len(self.compensating) != arm.n - r:
                raise ActuationError(f"{len(self.compensating)} compensating coordinates given;"
                                     f" the arm needs {arm.n - r}")
        self.reference = reference
        self.gains = (gains or PIDGains.critically_damped(10.0, r)).for_size(r)
        self.policy = policy or SingularityPolicy()
        self.feedforward = feedforward
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self._no_lock = np.zeros(n, dtype=np.bool_)

    @property
    def r(self) -> int:
        """Number of motors = number of controlled coordinates."""
        return self.arm.actuation.r

    def reset(self) -> PIDMemory:
        """Fresh controller memory (integral zero)."""
        return PIDMemory.zeros(self.r)

    def compute(self, t: float, q, qd, memory: PIDMemory, locked=None,
                saturated: bool = False):
        """One control step: (tau (r,) N m, new memory, singularity measure mu).

        Parameters
        ----------
        t : time, s.  q, qd : (n,) measured joint state.  memory : from :meth:`reset` or the
        previous call.  locked : (n,) bool, joints held by a locked brake.
        saturated : the previous torque was clipped (freezes the integral: anti-windup).

        Raises :class:`DynamicSingularityError` under the ``"raise"`` policy near a singularity,
        :class:`NonFiniteError` on a non-finite state.
        """
        q = np.asarray(q, dtype=float)
        qd = np.asarray(qd, dtype=float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise NonFiniteError(f"state is not finite at t={t:g} s: q={q.tolist()}, "
                                 f"qd={qd.tolist()}")
        M, b = self.arm.mass_and_bias(q, qd)
        y, Jy, ay = self.coords.evaluate(q, qd)
        yd = Jy @ qd
        ref = self.reference(t)
        if not self.feedforward:
            ref = (ref[0], ref[1], np.zeros_like(ref[2]))
        ydd, memory = pid_acceleration(self.gains, t, ref, y, yd, memory, saturated)
        lk = self._no_lock if locked is None else np.asarray(locked, dtype=np.bool_)
        tau, qdd = np.empty(self.r), np.empty(self.arm.n)
        mu, status = coupling_law_kernel(
            M, b, Jy, ay, ydd, self._active, self._passive, lk, self.policy.code,
            self.policy.threshold, self.policy.damping, self._tmax, tau, qdd, *self._scratch)
        if status != OK:
            raise DynamicSingularityError(
                f"dynamic singularity at t={t:.4g} s controlling {list(self.controlled)}: "
                f"measure {mu:.3g} below {self.policy.threshold:g}; switch the controlled "
                "coordinate, plan around it, or choose policy 'damped'", mu)
        return tau, memory, float(mu)

    def __repr__(self):
        return (f"CouplingController(controlled={list(self.controlled)}, "
                f"policy={self.policy.mode!r})")


def joint_space_controller(arm, **kwargs) -> CouplingController:
    """The authors' earlier joint-space coupling control: controlled = the passive joints'
    angles (METHOD.md section 7). Needs as many passive joints as motors."""
    names = [arm.joint_names[i] for i in arm.actuation.passive]
    return CouplingController(arm, names, **kwargs)


def locked_controller(arm, controlled: Sequence[str] | None = None, **kwargs
                      ) -> CouplingController:
    """Computed-torque control of the locked phase: every brake locked, the r free joints
    fully actuated. ``controlled`` defaults to the active joint angles. Pass
    ``locked`` (all braked joints True) to :meth:`CouplingController.compute`."""
    if controlled is None:
        controlled = [arm.joint_names[i] for i in arm.actuation.active]
    return CouplingController(arm, controlled, **kwargs)
