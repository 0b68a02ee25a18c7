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

import math
from collections.abc import Sequence

import numpy as np

from passivearm._checks import (
    F64,
    bool_mask,
    check_reference_output,
    name_list,
    real_array,
    real_number,
)
from passivearm.control.fast import (
    FastPlanarStep,
    chain_fast_step,
    controller_record,
    planar_plan,
)
from passivearm.control.interface import ControllerStep, ControlOutput, PeriodInputs
from passivearm.control.law import (
    OK,
    SingularityPolicy,
    coupling_law_kernel,
    law_error,
    measure_scales,
)
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.errors import ActuationError, ConfigError, InputError, NonFiniteError
from passivearm.kernels.control import (
    TAU_NONFINITE,
    fast_step_kernel,
    terms_law_kernel,
    terms_law_size,
    terms_law_views,
)
from passivearm.kernels.law import NONFINITE
from passivearm.kernels.record import I_FF, I_POLICY, I_REF
from passivearm.kernels.reference import REF_EXTERNAL
from passivearm.kernels.scratch import row, workspace
from passivearm.model.base import CoordinateSet


def check_reachable(arm, names, reference) -> None:
    """A Step or Trapezoid target of a planar arm's tip coordinate x, y or r outside the
    workspace annulus (``arm.reach()``) is :class:`UnreachableError` at once, not a
    divergence later."""
    from passivearm.control.reference import Step, Trapezoid
    from passivearm.errors import UnreachableError

    if not hasattr(arm, "reach") or not isinstance(reference, (Step, Trapezoid)):
        return
    inner, outer = arm.reach()
    target = np.broadcast_to(reference.target, (len(names),))
    for name, v in zip(names, target, strict=True):
        if (name in ("x", "y") and abs(v) > outer) or (name == "r" and not
                                                        inner <= v <= outer):
            lo = inner if name == "r" else -outer
            raise UnreachableError(
                f"the reference target {name} = {v:g} m is outside the arm's workspace "
                f"({lo:g}..{outer:g} m); choose a target inside it")


def check_reference(reference, r: int) -> None:
    """The vectors of a Step, Ramp, ConstantVelocity, Trapezoid or Samples reference must
    have 1 or r components (r controlled coordinates): :class:`ActuationError` if not; any
    other callable is checked at each call (:func:`check_reference_output`)."""
    from passivearm.control.reference import ConstantVelocity, Ramp, Samples, Step, Trapezoid

    if reference is None:
        return
    if not callable(reference):
        raise InputError(f"reference {reference!r} is not callable; give e.g. Step([0.05]) or"
                         " a function t -> (y_d, yd_d, ydd_d)")
    fields = {Step: ("target", "initial"), Ramp: ("start", "speed"),
              ConstantVelocity: ("start", "velocity"), Trapezoid: ("start", "target")}
    if isinstance(reference, Samples):
        k = reference.values.shape[1]
        if k != r:
            raise ActuationError(f"the reference samples have {k} value columns; {r} "
                                 f"controlled coordinate(s) need {r}")
        return
    for cls, names in fields.items():
        if isinstance(reference, cls):
            for name in names:
                v = getattr(reference, name)
                if v is not None and np.size(v) not in (1, r):
                    raise ActuationError(
                        f"{cls.__name__} {name} has {np.size(v)} entries for {r} controlled "
                        f"coordinate(s); give {r} (or one for all)")




class CouplingController:
    """Control r operational coordinates of an arm with r motors (docs/method.md sections 3-4).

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
        r = arm.actuation.r
        names = (list(controlled.names) if isinstance(controlled, CoordinateSet)
                 else name_list("controlled", controlled))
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
        check_reference(reference, r)
        check_reachable(arm, self.controlled, reference)
        self.reference = reference
        if gains is not None and not isinstance(gains, PIDGains):
            raise InputError(f"gains = {gains!r} must be a PIDGains, e.g. "
                             "PIDGains.critically_damped(10.0, r)")
        if policy is not None and not isinstance(policy, SingularityPolicy):
            raise InputError(f"policy = {policy!r} must be a SingularityPolicy, e.g. "
                             "SingularityPolicy('damped')")
        self.gains = (gains or PIDGains.critically_damped(10.0, r)).for_size(r)
        self.policy = policy or SingularityPolicy()
        self.feedforward = feedforward
        self._active = np.array(arm.actuation.active, dtype=np.int64)
        self._passive = np.array(arm.actuation.passive, dtype=np.int64)
        self._tmax = arm.actuation.torque_limit_array
        self._jscale = measure_scales(self.coords)
        n = arm.n
        self._scratch = (np.empty((n, n)), np.empty((n, n)), np.empty(n))
        self._no_lock = np.zeros(n, dtype=np.bool_)
        self._brakes = frozenset(arm.actuation.brakes)
        self._brake_names = [arm.joint_names[i] for i in arm.actuation.brakes]
        # compiled single-state path for planar arms with planar coordinates (same numbers)
        self._plan = planar_plan(arm, self.coords)
        self._ws = workspace(n, r) if self._plan is not None else None
        self._tau_row = row(n, r, "tau") if self._plan is not None else -1
        self._shape = (n,)
        self._rshape = (r,)
        self._record: tuple | None = None  # (gains, policy, feedforward, reference, record,
        # ...): the parameter record of the compiled planar step (control.fast.controller_record)
        # arms that assemble M, b and the coordinates in one pass (UrdfArm, MjcfArm)
        self._terms = None
        if self._plan is None and hasattr(arm, "terms_evaluator"):
            self._terms = arm.terms_evaluator(self.coords)
        self._fused: tuple | None = None  # (gains, policy, reference, feedforward, kind, K, KI)
        if self._terms is not None:  # its scratch W and the views compute reads
            k = len(self.coords.names)
            self._WT = np.zeros(terms_law_size(n, k, r))
            self._M_view, self._Y, self._tau_view = terms_law_views(self._WT, n, k, r)

    @property
    def r(self) -> int:
        """Number of motors = number of controlled coordinates."""
        return self.arm.actuation.r

    def reset(self) -> PIDMemory:
        """Fresh controller memory (integral zero)."""
        return PIDMemory.zeros(self.r)

    @property
    def takes_kinematics(self) -> bool:
        """Whether :meth:`compute` takes the coordinates' kinematics from ``inputs`` (the
        generic path; the planar and engine paths compute them fused with M and b)."""
        return self._plan is None and self._terms is None

    def compute(self, t: float, q, qd, memory: PIDMemory, locked=None,
                saturated: bool = False, *, inputs: PeriodInputs | None = None):
        """One control step: :class:`~passivearm.control.interface.ControlOutput` (tau (r,)
        N m, new memory, singularity measure mu), which unpacks as that 3-tuple.

        Parameters
        ----------
        t : time, s.  q, qd : (n,) measured joint state.  memory : from :meth:`reset` or the
        previous call.  locked : (n,) bool, joints held by a locked brake.
        saturated : the previous torque was clipped (freezes the integral: anti-windup).
        inputs : :class:`~passivearm.control.interface.PeriodInputs`, the reference at t and
            (where :attr:`takes_kinematics`) the coordinates' kinematics at (q, qd),
            evaluated once by the caller for the controller and its record; checked as
            ``reference(t)`` is. None: evaluated here.

        Raises :class:`DynamicSingularityError` under the ``"raise"`` policy near a singularity,
        :class:`NonFiniteError` on a non-finite state.
        """
        t, q, qd, memory, locked = self.check_call(t, q, qd, memory, locked)
        ref_value = None if inputs is None else inputs.ref
        if self._plan is not None and self.reference is not None:
            return self._compute_planar(t, q, qd, memory, locked, saturated, ref_value)
        if self._terms is not None:
            return self._compute_terms(t, q, qd, memory, locked, saturated, ref_value)
        M, b = self.arm.mass_and_bias(q, qd)
        kin = None if inputs is None else inputs.kinematics
        y, Jy, ay = self.coords.evaluate(q, qd) if kin is None else kin
        yd = Jy @ qd
        if self.reference is None:
            raise ConfigError("the controller has no reference; give reference=Step([...])")
        ref = check_reference_output(self.reference(t) if ref_value is None else ref_value,
                                     self.r, t)
        if not self.feedforward:
            ref = (ref[0], ref[1], np.zeros_like(ref[2]))
        ydd, memory = pid_acceleration(self.gains, t, ref, y, yd, memory, saturated)
        lk = locked
        tau, qdd = np.empty(self.r), np.empty(self.arm.n)
        mu, status = coupling_law_kernel(
            M, b, Jy, ay, ydd, self._active, self._passive, lk, self._jscale, self.policy.code,
            self.policy.threshold, self.policy.damping, self._tmax, tau, qdd, *self._scratch)
        if status != OK:
            raise self._law_error(t, status, mu, tau, M)
        return ControlOutput(self._checked(t, tau), memory, float(mu))

    def _checked(self, t, tau):
        """tau if finite; else :class:`NonFiniteError` (no policy returns NaN or inf)."""
        if math.isfinite(sum(tau.tolist())):  # a finite sum proves every entry finite
            return tau
        for v in tau:
            if not math.isfinite(v):
                raise NonFiniteError(
                    f"the coupling law gave a non-finite torque {tau.tolist()} at t={t:g} s "
                    f"controlling {list(self.controlled)}; check the model parameters, the "
                    "gains and the reference")
        return tau

    def check_call(self, t, q, qd, memory, locked):
        """The arguments of :meth:`compute` checked once, before any kernel sees them:
        (t float, q (n,), qd (n,), memory with a finite (r,) integral, locked (n,) bool with
        locks only on braked joints). :class:`InputError` for a wrong type or shape,
        :class:`NonFiniteError` for NaN/inf, :class:`ActuationError` for a lock on a joint
        without a brake."""
        if (type(t) is float and type(q) is np.ndarray and type(qd) is np.ndarray
                and type(memory) is PIDMemory and locked is None and q.dtype is F64
                and qd.dtype is F64 and q.shape == self._shape and qd.shape == self._shape):
            # the common case: native float64 arrays and the PIDMemory of the previous call;
            # a finite sum proves every entry finite (else the checks below say which is not)
            z, tp = memory.integral, memory.t_prev
            if (type(z) is np.ndarray and z.dtype is F64 and z.shape == self._rshape
                    and type(tp) is float and not math.isinf(tp)
                    and math.isfinite(t + sum(q.tolist()) + sum(qd.tolist())
                                      + sum(z.tolist()))):
                return t, q, qd, memory, self._no_lock
        n, r = self.arm.n, self.r
        t = real_number("t", t)
        q = real_array("q", q, (n,), finite=False)
        qd = real_array("qd", qd, (n,), finite=False)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            self._raise_nonfinite(t, q, qd)
        if not isinstance(memory, PIDMemory):
            integral = getattr(memory, "integral", None)
            t_prev = getattr(memory, "t_prev", None)
            if integral is None or t_prev is None:
                raise InputError(f"memory = {memory!r} must be the PIDMemory of reset() or of "
                                 "the previous compute()")
            memory = PIDMemory(integral, t_prev)
        z = real_array("memory.integral", memory.integral, (r,))
        tp = real_number("memory.t_prev", memory.t_prev, allow_nan=True)
        memory = PIDMemory(z, tp)
        if locked is None:
            lk = self._no_lock
        else:
            lk = bool_mask("locked", locked, n)
            bad = [self.arm.joint_names[i] for i in np.flatnonzero(lk)
                   if i not in self._brakes]
            if bad:
                raise ActuationError(f"locked = {lk.tolist()} locks joints {bad}, which have no"
                                     f" brake; brakes are on {self._brake_names}")
        return t, q, qd, memory, lk

    def _planar_record(self):
        """(gains, policy, feedforward, reference, rec, z, Y, i_tprev, i_mu): the parameter
        record of the compiled planar step (:func:`~passivearm.control.fast.controller_record`,
        the reference evaluated here: REF_EXTERNAL), its integral z, its y_d, yd_d, ydd_d rows
        Y (3, r) and where t_prev and mu are in F; made again when the gains, policy,
        reference object or feedforward are replaced."""
        pr = self._record
        if (pr is None or pr[0] is not self.gains or pr[1] is not self.policy
                or pr[2] != bool(self.feedforward) or pr[3] is not self.reference):
            rec = controller_record(self, reference=(REF_EXTERNAL, np.zeros(0)))
            lay, r = rec.lay, self.r
            y0 = lay.fslice("y_d").start
            pr = self._record = (self.gains, self.policy, bool(self.feedforward),
                                 self.reference, rec, rec["z"],
                                 rec.F[y0:y0 + 3 * r].reshape(3, r),
                                 lay.fslice("t_prev").start, lay.fslice("mu").start)
        return pr

    def _terms_params(self):
        """(K, KI) of :func:`~passivearm.kernels.control.terms_law_kernel`: the terms' plan
        (jp, rows, S), then the fields of the controller's parameter record
        (:func:`~passivearm.control.fast.controller_record`): the packed reference R, G (5,
        r): kp, kv, ki, zlim, tau_max, the row scales, the policy; rebuilt when the gains,
        policy or reference object is replaced or feedforward changes. Step, Ramp and
        ConstantVelocity are packed (a snapshot of their arrays); other references are called
        each step."""
        fp = self._fused
        if (fp is None or fp[0] is not self.gains or fp[1] is not self.policy
                or fp[2] is not self.reference or fp[3] != bool(self.feedforward)):
            rec = controller_record(self, planar=False)
            kind = int(rec.I[I_REF])
            G = np.vstack([rec["kp"], rec["kv"], rec["ki"], rec["zlim"], rec["tau_max"]])
            R = rec["R"]
            assert self._terms is not None  # called on the terms path only
            jp, rows, S = self._terms.constants()
            n, k, r = self.arm.n, rows.shape[0], self.r
            K = np.concatenate([np.ravel(jp), np.ravel(S), R, G.ravel(), rec["jscale"],
                                rec["threshold"], rec["damping"]]).astype(float)
            KI = np.concatenate([[n, k, r, kind, rec.I[I_FF], rec.I[I_POLICY], R.size],
                                 np.ravel(rows), rec["active"],
                                 rec["passive"]]).astype(np.int64)
            fp = self._fused = (self.gains, self.policy, self.reference,
                                bool(self.feedforward), kind, K, KI)
        return fp

    def _compute_terms(self, t, q, qd, memory, locked, saturated, ref_value=None):
        """compute() for arms with a terms evaluator (``arm.terms_evaluator``): the engine's
        pass (``terms.engine``), then M, b, y, J_y, Jdot_y qd, reference, eq (9) and the law
        in one compiled call (:func:`~passivearm.kernels.control.terms_law_kernel`); the
        numbers of the generic path."""
        assert self._terms is not None  # compute() checked it
        try:
            Mraw, nle, pos, jac, acc = self._terms.engine(q, qd)
        except NonFiniteError:
            self._raise_nonfinite(t, q, qd)
        _, _, _, _, kind, K, KI = self._terms_params()
        if kind == REF_EXTERNAL:
            Y = self._Y
            Y[0], Y[1], Y[2] = check_reference_output(
                self.reference(t) if ref_value is None else ref_value, self.r, t)
        z = memory.integral.copy()  # check_call: a float64 (r,) array, t and t_prev floats
        mu, status = terms_law_kernel(Mraw, nle, q, qd, pos, jac, acc, K, KI, self._WT, t,
                                      memory.t_prev, bool(saturated), z, locked)
        if status != OK:
            raise self._law_error(t, status, mu, self._tau_view, self._M_view)
        return ControlOutput(self._checked(t, self._tau_view.copy()), PIDMemory(z, t),
                             float(mu))

    def _law_error(self, t, status, mu, tau, M):
        return law_error(status, mu, tau, self._tmax, M, threshold=self.policy.threshold,
                         where=f" at t={t:.4g} s controlling {list(self.controlled)}")

    def _raise_nonfinite(self, t, q, qd):
        raise NonFiniteError(f"state is not finite at t={t:g} s: q={np.asarray(q).tolist()}, "
                             f"qd={np.asarray(qd).tolist()}")

    def _compute_planar(self, t, q, qd, memory, locked, saturated, ref_value=None):
        """compute() through the compiled step on the controller's parameter record
        (kernels.control.fast_step_kernel: eq 9 and the law of planar_control_step), the
        reference evaluated here (or ``ref_value``, evaluated by the caller), the memory
        given."""
        p = self._plan
        assert p is not None  # compute() checked it
        _, _, _, _, rec, z, Y, itp, imu = self._planar_record()
        Y[0], Y[1], Y[2] = check_reference_output(
            self.reference(t) if ref_value is None else ref_value, p.r, t)
        z[:] = memory.integral
        F = rec.F
        F[itp] = memory.t_prev
        ws = self._ws
        assert ws is not None  # made with the plan
        status = fast_step_kernel(float(t), q, qd, F, rec.I, locked, ws, bool(saturated))
        mu = float(F[imu])
        if status != OK and status != TAU_NONFINITE:  # a non-finite torque: _checked's
            if status == NONFINITE:
                self._raise_nonfinite(t, q, qd)
            raise self._law_error(t, status, mu, ws[self._tau_row, :p.r], ws[0:p.n])
        return ControlOutput(self._checked(t, ws[self._tau_row, :p.r].copy()),
                             PIDMemory(z.copy(), t), mu)

    def fast(self, *, locked=None):
        """The stateful stepper of this controller (a
        :class:`~passivearm.control.interface.Stepper`): ``tau = fast.step(t, q, qd)``, the
        memory inside, the numbers of :meth:`compute`. For a planar arm with planar
        coordinates and a reference, a :class:`~passivearm.control.fast.FastPlanarStep`
        (compiled, preallocated); for a URDF or MJCF arm with a reference, a
        :class:`~passivearm.control.fast.FastChainStep` on its generated terms
        (:func:`~passivearm.control.fast.chain_fast_step`: a ControllerStep, with a notice,
        where they do not cover it); for any other, a
        :class:`~passivearm.control.interface.ControllerStep` over :meth:`compute`."""
        if self._plan is not None and self.reference is not None:
            return FastPlanarStep(self, locked=locked)
        if self._terms is not None and self.reference is not None:
            return chain_fast_step(self, locked=locked)
        return ControllerStep(self, locked=locked)

    def compiled_step(self, *, locked=None, backend: str = "auto"):
        """``tau, mu = step(t, q, qd)`` from Python at C speed: a
        :class:`~passivearm.control.compiled.CompiledStep` (planar arms with 2 or 3 joints,
        tip x/y, joint or link-angle coordinates; URDF/MJCF arms in frame-position and joint
        coordinates, C backend only; a Step, Ramp or ConstantVelocity reference); tau a
        tuple of fresh floats. ``backend``: ``"auto"`` (the exported C
        where it can be built, else numba), ``"c"`` or ``"numba"``. :class:`ConfigError`
        otherwise."""
        from passivearm.control.compiled import CompiledStep

        return CompiledStep(self, locked=locked, backend=backend)

    def compiled_law(self, *, locked=None, backend: str = "auto"):
        """``tau, qdd, mu = law(q, qd, ydd)``: the stacked law (eq 8) of this controller from
        Python at C speed (:class:`~passivearm.control.compiled.CompiledLaw`; ``backend``
        as for :meth:`compiled_step`)."""
        from passivearm.control.compiled import CompiledLaw

        return CompiledLaw(self, locked=locked, backend=backend)

    def __repr__(self):
        return (f"CouplingController(controlled={list(self.controlled)}, "
                f"policy={self.policy.mode!r})")


def joint_space_controller(arm, **kwargs) -> CouplingController:
    """The authors' earlier joint-space coupling control: controlled = the passive joints'
    angles (docs/method.md section 7). Needs as many passive joints as motors."""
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
