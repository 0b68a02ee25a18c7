"""Compiled single-state paths for the planar family: the measure, the law, one control step.

The kernels live in :mod:`passivearm.kernels` (re-exported here under their historical
names); each is a composition of the formula kernels, never a second copy of a formula:

    M, b            planar_mass_bias         (kernels.planar)
    y, J_y, Jdot_y  planar_coords_sc         (kernels.planar; shares the sines)
    ydd* (eq 9)     pid_kernel               (kernels.pid; pid_acceleration runs it too)
    tau, qdd, mu    coupling_law_kernel      (kernels.law)

All scratch lives in one float workspace ``ws`` of shape (ws_rows(n, r), n) laid out by
:func:`ws_rows` (kernels.scratch); the kernels are compiled without the numba runtime (no
allocation, no reference counting), so the cost at n = 2 is the arithmetic. The planar fast
paths need n >= 2 (a one-joint arm has nothing passive and runs the generic path).

:class:`FastPlanarStep` is the documented preallocated entry point for the Python API: one
object per controller, ``step(t, q, qd) -> tau`` in about 1.5 us on any planar arm and
coordinates (:class:`~passivearm.control.compiled.CompiledStep`: about 0.3 us where the
generated kernels cover the controller).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, NamedTuple

import numpy as np

from passivearm._checks import F64, check_reference_output, real_array, real_number
from passivearm.control.law import law_error
from passivearm.control.pid import PIDMemory
from passivearm.control.reference import ConstantVelocity, Ramp, Step
from passivearm.errors import ActuationError, ConfigError, NonFiniteError, PassiveArmError
from passivearm.kernels import pid as _pid
from passivearm.kernels.control import TAU_NONFINITE, fast_step_kernel
from passivearm.kernels.law import NONFINITE, OK
from passivearm.kernels.record import F_SAT, I_REF, I_STATUS, Record, layout
from passivearm.kernels.reference import (
    REF_EXTERNAL,
    pack_constant_velocity,
    pack_ramp,
    pack_step,
)
from passivearm.kernels.scratch import row, workspace
from passivearm.kernels.straight import call_kernel_for, generated_for
from passivearm.model.base import CoordinateSet
from passivearm.model.planar import PlanarArm
from passivearm.model.planar_coords import PlanarCoordinates


class PlanarPlan(NamedTuple):
    """The packed arrays the compiled kernels take for (planar arm, controlled coordinates)."""

    P: np.ndarray
    g: np.ndarray
    kinds: np.ndarray
    idx: np.ndarray
    active: np.ndarray
    passive: np.ndarray
    n: int
    r: int


def _coords(arm, controlled):
    if isinstance(controlled, CoordinateSet):
        return controlled
    if isinstance(controlled, str):
        controlled = [controlled]
    return arm.coordinates(list(controlled))


def planar_plan(arm, controlled) -> PlanarPlan | None:
    """The :class:`PlanarPlan` of ``arm`` and ``controlled`` (names or a CoordinateSet), or
    None if the compiled planar path does not apply (not a PlanarArm, n < 2, other
    coordinates). :class:`ActuationError` if the number of coordinates is not r."""
    coords = _coords(arm, controlled)
    r = arm.actuation.r
    if len(coords.names) != r:
        raise ActuationError(
            f"{len(coords.names)} controlled coordinate(s) {list(coords.names)} given, but "
            f"the arm has {r} motor(s): choose exactly {r}")
    if not (isinstance(arm, PlanarArm) and isinstance(coords, PlanarCoordinates)
            and (coords.arm is arm or (coords.arm.n == arm.n
                                       and np.array_equal(coords.arm.params, arm.params)))):
        return None
    if arm.n < 2:
        return None
    return PlanarPlan(arm.params, arm.gravity, coords.kinds, coords.idx,
                      np.array(arm.actuation.active, dtype=np.int64),
                      np.array(arm.actuation.passive, dtype=np.int64), arm.n, r)


def pack_reference(reference, r: int) -> tuple[int, np.ndarray]:
    """(kind, R) of a :class:`~passivearm.control.reference.Step`, ``Ramp`` or
    ``ConstantVelocity`` with r components (kernels.reference); (REF_EXTERNAL, empty) for
    anything else."""
    if type(reference) is Step:
        return pack_step(reference.target, reference.initial, reference.t0, r)
    if type(reference) is Ramp:
        return pack_ramp(reference.start, reference.speed, reference.rise_time, reference.t0, r)
    if type(reference) is ConstantVelocity:
        return pack_constant_velocity(reference.start, reference.velocity, reference.t0, r)
    return REF_EXTERNAL, np.zeros(0)


def integral_bounds(gains, r: int) -> np.ndarray:
    """zlim (r,): |z| bound of the anti-windup clamp, integral_limit / K_i (inf if none):
    :func:`passivearm.kernels.pid.integral_bounds` of the gains."""
    return _pid.integral_bounds(gains.ki, gains.integral_limit, r)


def controller_record(controller, *, effects=None, reference=None, planar: bool = True,
                      what: str = "the compiled path") -> Record:
    """The parameter record (kernels.record) of a CouplingController: the one place a
    controller becomes kernel input. The arm's table, gravity, the coordinates' kinds and
    joints, the motors, the policy, the torque limits, the gains and the anti-windup bound,
    the packed reference (:func:`pack_reference`; REF_EXTERNAL: none), the measure's row
    scales and feedforward; the memory fields (z, t_prev, saturated, mu) reset.
    ``effects``: the effect tables of :func:`passivearm.sim.hw_rollout.pack_effects` (the
    plant's table and gravity, EJ, EA, the estimator, delay, jitter, has_force), for the
    effects rollout. ``reference``: a packed reference (kind, R) in place of the
    controller's (a batch's rollouts each have their own). ``planar`` False: any arm (URDF,
    MJCF), the planar table P, g and the coordinates' kinds, idx left zero (its terms come
    from its engine or generated code). ConfigError naming ``what`` if ``planar`` and the
    compiled planar path does not apply (not a PlanarArm with n >= 2 and planar
    coordinates)."""
    arm = controller.arm
    plan = planar_plan(arm, controller.coords)
    if plan is None and planar:
        raise ConfigError(f"{what} needs a planar arm (n >= 2) and planar coordinates; use "
                          "passivearm.sim.simulate (or controller.compute) for other arms")
    n, r = arm.n, arm.actuation.r
    kind, R = (pack_reference(controller.reference, r) if reference is None else
               (int(reference[0]), np.asarray(reference[1], float)))
    rec = Record(layout(n, r, R.size, effects is not None))
    g, pol = controller.gains, controller.policy
    for name, value in (("threshold", pol.threshold), ("damping", pol.damping),
                        ("tau_max", arm.actuation.torque_limit_array), ("kp", g.kp),
                        ("kv", g.kv), ("ki", g.ki), ("zlim", integral_bounds(g, r)), ("R", R),
                        ("t_prev", np.nan), ("mu", np.nan), ("jscale", controller._jscale),
                        ("active", arm.actuation.active), ("passive", arm.actuation.passive)):
        rec.set(name, value)
    if plan is not None:
        for name, value in (("P", plan.P), ("g", plan.g), ("kinds", plan.kinds),
                            ("idx", plan.idx)):
            rec.set(name, value)
    rec.scalar("policy", pol.code)
    rec.scalar("ref_kind", kind)
    rec.scalar("feedforward", int(bool(controller.feedforward)))
    if effects is not None:
        for name in ("PP", "gp", "EJ", "EA", "valpha", "jitter"):
            rec.set(name, effects[name])
        for name in ("vmode", "delay", "has_force"):
            rec.scalar(name, int(effects[name]))
    return rec


class _Stepper(ABC):
    """What :class:`FastPlanarStep` and :class:`FastChainStep` share: a memory and brake
    states checked by the controller (``check_call``, as ``compute`` checks them), loaded
    into the subclass's storage by ``_load(z, t_prev)``."""

    controller: Any
    n: int
    locked: np.ndarray

    @abstractmethod
    def _load(self, z, t_prev: float) -> None:
        """Put the integral z (r,) and the last step's time t_prev s (NaN: none yet) into
        the subclass's storage, and clear what a reset clears."""

    def reset(self, memory=None):
        """Zero the integral (or load a :class:`~passivearm.control.pid.PIDMemory`)."""
        if memory is None:
            self._load(0.0, math.nan)
            return
        _, _, _, memory, _ = self.controller.check_call(
            0.0, np.zeros(self.n), np.zeros(self.n), memory, None)
        self._load(memory.integral, float(memory.t_prev))

    def set_locked(self, locked):
        """Brake states (n,) bool for the following steps (locks only on braked joints)."""
        _, _, _, _, lk = self.controller.check_call(
            0.0, np.zeros(self.n), np.zeros(self.n), self.controller.reset(), locked)
        self.locked[:] = lk


# -- the preallocated single-step object (packed layout: kernels.scratch) --------------------
class FastPlanarStep(_Stepper):
    """A compiled, preallocated :class:`~passivearm.control.coupling.CouplingController` for
    a planar arm: ``tau = fast.step(t, q, qd)`` runs reference, eq (9) and the stacked law
    (eq 8) in one compiled call and keeps the PID memory inside.

    >>> fast = controller.fast()      # or FastPlanarStep(controller)
    >>> fast.reset()
    >>> tau = fast.step(t, q, qd)     # (r,) N m, a view overwritten by the next call
    >>> fast.measure                  # mu of the last step

    Same numbers as ``controller.compute`` (to rounding; a test checks 1e-12). The reference
    is compiled when it is a Step, Ramp or ConstantVelocity; any other callable is evaluated
    in Python each step. ``saturated`` (anti-windup) is set with :meth:`step` 's keyword.
    Gains, policy, limits and a compiled reference are a snapshot taken at construction
    (build a new one after changing them). One object per thread: it owns its scratch.

    Parameters
    ----------
    controller : a CouplingController of a PlanarArm (n >= 2) with planar coordinates and a
        reference. locked : (n,) bool brake states (default all released; change with
        :meth:`set_locked`).
    """

    def __init__(self, controller, *, locked=None):
        plan = planar_plan(controller.arm, controller.coords)
        if plan is None or controller.reference is None:
            raise ConfigError("the compiled step needs a planar arm (n >= 2), planar "
                              "coordinates and a reference; use controller.compute instead")
        n, r = plan.n, plan.r
        self.controller = controller
        self.n, self.r = n, r
        rec = controller_record(controller, what="the compiled step")
        self._external = bool(rec.I[I_REF] == REF_EXTERNAL)
        lay = rec.lay
        self._off = lay.fstart  # where each field of F starts (kernels.record's slots)
        F, I = rec.F, rec.I
        ws = workspace(n, r)
        # the record and the workspace are parts of one float array, its I and the brake
        # states of one int array: the packs of the generated step
        # (kernels.straight.call_kernel_for), which runs where it covers the controller
        # (compiled reference, n = 2, 3, tip x/y, joint or link-angle coordinates); the
        # generic kernel takes the parts
        self._PF = np.concatenate([F, ws.ravel()])
        self._PI = np.concatenate([I, np.zeros(n, np.int64), [F.shape[0]]]).astype(np.int64)
        self.F = self._PF[:F.shape[0]]
        self.I = self._PI[:I.shape[0]]
        self.ws = self._PF[F.shape[0]:].reshape(ws.shape)
        self._lk = self._PI[I.shape[0]:I.shape[0] + n]
        self._generated = (not self._external and generated_for(n, rec["kinds"]))
        self._stepper = None  # the generated step, looked up at the first step
        self._sat_state = False  # the flag now in F (written when it changes)
        self.locked = np.zeros(n, np.bool_)
        if locked is not None:
            self.set_locked(locked)
        self.tau = self.ws[row(n, r, "tau"), :r]
        self._shape = (n,)
        self._sat = int(self._off[F_SAT])
        self._z = self.F[lay.fslice("z")]
        self._tp = lay.fslice("t_prev").start
        self._mu = lay.fslice("mu").start
        y0 = lay.fslice("y_d").start
        self._yref = self.F[y0:y0 + 3 * r].reshape(3, r)

    def _load(self, z, t_prev: float) -> None:
        self._z[:] = z
        self.F[self._tp] = t_prev
        self.F[self._sat] = 0.0
        self._sat_state = False

    def set_locked(self, locked):
        """Brake states (n,) bool for the following steps (locks only on braked joints)."""
        super().set_locked(locked)
        self._lk[:] = self.locked  # the generated step's copy

    @property
    def memory(self):
        """The PID memory as a :class:`~passivearm.control.pid.PIDMemory` (a copy)."""
        return PIDMemory(self._z.copy(), float(self.F[self._tp]))

    @property
    def measure(self) -> float:
        """Singularity measure mu of the last step."""
        return float(self.F[self._mu])

    def step(self, t, q, qd, saturated: bool = False):
        """tau (r,) N m for time t (s) and the state q, qd (n,) (see the class doc).

        Raises DynamicSingularityError (policy "raise") and NonFiniteError like compute.
        """
        if not (type(t) is float and math.isfinite(t)):
            t = real_number("t", t)
        shape = self._shape  # (n,); native float64 arrays pass as they are
        if (self._generated and type(q) is np.ndarray and type(qd) is np.ndarray
                and q.dtype is F64 and qd.dtype is F64 and q.shape == shape
                and qd.shape == shape):
            if saturated is not self._sat_state:  # any other object: written again
                self.F[self._sat] = 1.0 if saturated else 0.0
                self._sat_state = saturated
            step = self._stepper
            if step is None:
                step = self._stepper = call_kernel_for("step", self.n, self.r)
            try:
                step(self._PF, self._PI, t, q, qd)
            except PassiveArmError:  # the kernel's stop, raised again with its numbers
                self._fail(t, q, qd)
            return self.tau
        if not (type(q) is np.ndarray and q.dtype is F64 and q.shape == shape):
            q = real_array("q", q, shape, finite=False)
        if not (type(qd) is np.ndarray and qd.dtype is F64 and qd.shape == shape):
            qd = real_array("qd", qd, shape, finite=False)
        if self._external:
            y, yd, ydd = check_reference_output(self.controller.reference(t), self.r, t)
            self._yref[0] = y
            self._yref[1] = yd
            self._yref[2] = ydd
        # the flag, the status and the torques' finiteness are the kernel's (one call)
        self._sat_state = bool(saturated)
        if fast_step_kernel(t, q, qd, self.F, self.I, self.locked, self.ws, self._sat_state):
            self._fail(t, q, qd)
        return self.tau

    def _fail(self, t, q, qd):
        if self.I[I_STATUS] in (TAU_NONFINITE, OK):  # OK: the generated step's refusal
            raise NonFiniteError(f"the coupling law gave a non-finite torque "
                                 f"{self.tau.tolist()} at t={t:g} s: the state is too large "
                                 "for the model's terms; check its units, or bound the "
                                 "velocities")
        if self.I[I_STATUS] == NONFINITE:
            raise NonFiniteError(f"state is not finite at t={t:g} s: q={np.asarray(q).tolist()}"
                                 f", qd={np.asarray(qd).tolist()}")
        n = self.n
        raise law_error(int(self.I[I_STATUS]), self.measure, self.tau,
                        self.controller.arm.actuation.torque_limit_array, self.ws[0:n],
                        threshold=self.controller.policy.threshold,
                        where=f" at t={t:.4g} s controlling {list(self.controller.controlled)}")


# -- URDF and MJCF arms: the generated terms (passivearm.model.symbolic.chain) ---------------
class FastChainStep(_Stepper):
    """The compiled :class:`~passivearm.control.interface.Stepper` of a
    :class:`~passivearm.control.coupling.CouplingController` on a URDF or MJCF arm:
    ``tau = fast.step(t, q, qd)`` runs

        M, b, y, J_y, Jdot_y qd = terms(q, qd)   (generated from the symbolic model)
        yd = J_y qd, then the reference, eq (9) and the stacked law (eq 8)

    in one compiled call (passivearm.kernels.chain.chain_step_kernel, compiled once for every
    arm; the arm's terms a generated cfunc, :func:`passivearm.model.symbolic.chain.chain_terms`)
    and keeps the PID memory inside. tau (r,) N m, a view overwritten by the next call; the
    numbers of ``controller.compute`` to rounding (tests/control/test_fast_chain.py: 1e-12).
    The reference is compiled when it is a Step, Ramp or ConstantVelocity; any other callable
    is evaluated in Python each step. Gains, policy, limits and a compiled reference are a
    snapshot taken at construction. One object per thread. Needs CasADi (the ``codegen``
    extra) and coordinates the symbolic model has (frame positions, joints, link angles):
    :func:`chain_fast_step` falls back to a ControllerStep otherwise.
    """

    def __init__(self, controller, *, locked=None):
        from passivearm.kernels.chain import chain_step_kernel
        from passivearm.kernels.control import terms_law_size, terms_law_views
        from passivearm.model.symbolic.chain import chain_terms

        arm = controller.arm
        if getattr(controller, "_terms", None) is None or controller.reference is None:
            raise ConfigError("FastChainStep needs a CouplingController of a URDF or MJCF arm "
                              "with a reference; use controller.fast()")
        self.controller = controller
        self._fns = chain_terms(arm, controller.coords)  # UnsupportedArmError: not covered
        n, r = arm.n, controller.r
        self.n, self.r = n, r
        _, _, _, _, kind, K, KI = controller._terms_params()
        self._K, self._KI = K, KI
        self._external = kind == REF_EXTERNAL
        k = int(KI[1])
        self._W = np.zeros(terms_law_size(n, k, r))
        self._M, self._yref, self.tau = terms_law_views(self._W, n, k, r)
        self._kernel = chain_step_kernel
        self._fa = self._fns.addresses
        self._z = np.zeros(r)
        self._t_prev = math.nan
        self._mu = math.nan
        self._shape = (n,)
        self.locked = np.zeros(n, np.bool_)
        if locked is not None:
            self.set_locked(locked)

    def _load(self, z, t_prev: float) -> None:
        self._z[:] = z
        self._t_prev = t_prev
        self._mu = math.nan

    @property
    def memory(self):
        """The PID memory as a :class:`~passivearm.control.pid.PIDMemory` (a copy)."""
        return PIDMemory(self._z.copy(), self._t_prev)

    @property
    def measure(self) -> float:
        """Singularity measure mu of the last step (NaN before the first)."""
        return self._mu

    def step(self, t, q, qd, saturated: bool = False):
        """tau (r,) N m for time t (s) and the state q, qd (n,) (see the class doc).

        Raises DynamicSingularityError (policy "raise") and NonFiniteError like compute."""
        if not (type(t) is float and math.isfinite(t)):
            t = real_number("t", t)
        shape = self._shape
        if not (type(q) is np.ndarray and q.dtype is F64 and q.shape == shape
                and q.flags.c_contiguous):
            q = np.ascontiguousarray(real_array("q", q, shape, finite=False))
        if not (type(qd) is np.ndarray and qd.dtype is F64 and qd.shape == shape
                and qd.flags.c_contiguous):
            qd = np.ascontiguousarray(real_array("qd", qd, shape, finite=False))
        if not math.isfinite(sum(q.tolist()) + sum(qd.tolist())):
            self.controller._raise_nonfinite(t, q, qd)
        if self._external:
            self._yref[0], self._yref[1], self._yref[2] = check_reference_output(
                self.controller.reference(t), self.r, t)
        mu, status = self._kernel(self._fa, q, qd, self._K, self._KI, self._W, t,
                                  self._t_prev, bool(saturated), self._z, self.locked)
        self._mu = float(mu)
        if status != OK:
            raise self.controller._law_error(t, status, mu, self.tau, self._M)
        self._t_prev = t
        if not math.isfinite(sum(self.tau.tolist())):
            self.controller._checked(t, self.tau)
        return self.tau


def chain_fast_step(controller, *, locked=None):
    """``controller.fast()`` of a CouplingController on a URDF or MJCF arm: a
    :class:`FastChainStep` where the generated terms cover it (CasADi installed, coordinates
    of the symbolic model, a reference), else a
    :class:`~passivearm.control.interface.ControllerStep` over ``compute`` (the same numbers,
    slower), with a one-line notice saying why (once per process and reason)."""
    from passivearm.control.interface import ControllerStep

    try:
        return FastChainStep(controller, locked=locked)
    except PassiveArmError as e:  # MissingDependencyError, UnsupportedArmError, ConfigError
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        if reason not in _chain_noticed:
            _chain_noticed.add(reason)
            from passivearm.kernels.cache import notice

            notice(f"controller.fast(): no compiled chain step ({reason}); stepping compute()")
        return ControllerStep(controller, locked=locked)


#: the fallback reasons chain_fast_step has printed in this process
_chain_noticed: set[str] = set()


__all__ = ["FastChainStep", "FastPlanarStep", "PlanarPlan", "chain_fast_step",
           "controller_record", "integral_bounds", "pack_reference", "planar_plan"]
