"""The fastest single-state calls from Python: the coupling law and one controller step of a
planar arm (docs/performance.md).

    law = CompiledLaw(controller)          # or controller.compiled_law()
    tau, qdd, mu = law(q, qd, ydd)         # eq (8) stacked: tuples of floats, and mu
    step = CompiledStep(controller)        # or controller.compiled_step()
    step.reset()
    tau, mu = step(t, q, qd)               # reference, eq (9), eq (8); the PID memory inside

tau (r,) N m and qdd (n,) rad/s^2 are tuples of fresh Python floats (the next call does not
overwrite them); mu is the singularity measure. The numbers equal
:meth:`CouplingController.compute <passivearm.control.coupling.CouplingController.compute>`
and :func:`~passivearm.control.law.coupling_law` to rounding (tests/control/test_compiled.py,
1e-12). Under policy "raise" a dynamic singularity raises
:class:`~passivearm.errors.DynamicSingularityError` (the torque bound
:class:`~passivearm.errors.UnboundedTorqueError`), a non-finite state
:class:`~passivearm.errors.NonFiniteError`, from inside the compiled call.

Two backends compute the same numbers (``backend=``):

``"c"``
    The controller's C (:mod:`passivearm.csource`, the text :mod:`passivearm.codegen`
    exports: ``<prefix>_law`` and the control period of ``<prefix>_step`` before its motor
    clip) in a small CPython extension (METH_FASTCALL), built once per controller and cached
    under ``~/.cache/passivearm-c`` (:mod:`passivearm.csource.extension`; a cache hit costs
    no CasADi call, :func:`~passivearm.csource.extension.cache_key`): about 0.3 us a call.
    Needs a C compiler, the Python headers and CasADi (the ``codegen`` extra). q, qd, ydd:
    float64 arrays (any stride) or tuples/lists of numbers; anything else raises
    :class:`~passivearm.errors.InputError`. A NaN in ydd raises NonFiniteError; no NaN and
    no torque beyond the stated bound is ever returned.
``"numba"``
    The straight-line kernels generated from the symbolic model
    (passivearm.kernels.generated.planar), called through numba's dispatcher (its
    per-array argument cost dominates: about 0.8 us a call). q, qd, ydd: float64 arrays.
``"auto"`` (default)
    ``"c"`` where it can be built, else ``"numba"`` with a one-line notice on stderr (once
    per process, class and reason; ``PASSIVEARM_COMPILE_NOTICE=0`` silences it).

Both objects are :class:`functools.partial` of one compiled function and its state (the C
backend: ``partial(ext.step, state)`` with the memory in the state buffer; several objects
never share it), so a call costs the argument passing and the arithmetic, nothing in
Python. They cover planar arms with 2 or 3 joints controlled in tip x/y, joint or
link-angle coordinates, and URDF/MJCF arms in the symbolic model's coordinates (frame
positions, joints; the C backend only: about 1.6 us a call for a 7-joint arm, docs/codegen.md),
with a Step, Ramp or ConstantVelocity reference for the step (the others: use
``controller.fast()``). One object per thread (each owns its state).

The C backend is built by :mod:`passivearm.csource` (a layer below control: it takes the
controller as the plain data of :func:`controller_spec`, the one place a CouplingController
becomes C input, and its arm and coordinates).
"""

from __future__ import annotations

import functools
import math

import numpy as np

from passivearm.control.fast import FastPlanarStep, integral_bounds, pack_reference
from passivearm.control.pid import PIDMemory
from passivearm.errors import ConfigError, MissingDependencyError
from passivearm.kernels.record import F_MU, F_SAT, F_TPREV, F_Z
from passivearm.kernels.reference import REF_EXTERNAL
from passivearm.kernels.straight import GENERATED_N, generated_for
from passivearm.safetext import check_names

#: the values of ``backend=``
BACKENDS = ("auto", "c", "numba")

#: the fallback notices already printed in this process
_noticed: set[tuple[str, str]] = set()


def _describe_reference(ref) -> str:
    """A reference as text for the export's comments and README."""
    if ref is None:
        return "none (given at each call)"
    name = type(ref).__name__
    fields = getattr(ref, "__dataclass_fields__", None)
    if fields:
        parts = []
        for k in fields:
            v = getattr(ref, k)
            if isinstance(v, np.ndarray):
                v = v.tolist()
            parts.append(f"{k}={v}")
        return f"{name}({', '.join(parts)})"
    return f"{name} (not compiled: given at each call)"


def controller_spec(controller) -> dict:
    """Everything the C text needs from a CouplingController, as plain values (the keys are
    listed in :mod:`passivearm.csource.render`): the one place a controller becomes the
    input of the C generator (the export, the C backend and its cache key read it)."""
    arm = controller.arm
    r, n = controller.r, arm.n
    g = controller.gains
    if controller.reference is None:
        kind, R = REF_EXTERNAL, np.zeros(0)
    else:
        kind, R = pack_reference(controller.reference, r)
    pol = controller.policy
    return dict(n=n, r=r, active=list(arm.actuation.active),
                passive=list(arm.actuation.passive), kp=g.kp.tolist(), kv=g.kv.tolist(),
                ki=g.ki.tolist(), zlim=integral_bounds(g, r).tolist(),
                tmax=arm.actuation.torque_limit_array.tolist(),
                jscale=np.asarray(controller._jscale, float).tolist(), policy=pol.mode,
                policy_code=pol.code, threshold=float(pol.threshold),
                damping=float(pol.damping), feedforward=bool(controller.feedforward),
                ref_kind=int(kind), ref_packed=np.asarray(R, float).tolist(),
                reference=_describe_reference(controller.reference),
                joints=list(check_names(arm.joint_names, "joint name", "export_c")),
                controlled=list(check_names(controller.controlled, "controlled coordinate",
                                            "export_c")),
                arm=repr(arm))


def _native(controller, backend: str, what: str):
    """The C extension of ``controller``, or None for the numba backend (with a notice when
    ``"auto"`` falls back)."""
    if backend not in BACKENDS:
        raise ConfigError(f"backend {backend!r}: use 'auto', 'c' or 'numba'")
    if backend == "numba":
        return None
    try:
        from passivearm.csource.extension import native_module

        return native_module(controller_spec(controller), controller.arm, controller.coords)
    except (ConfigError, MissingDependencyError) as e:
        if backend == "c":
            raise
        reason = str(e).splitlines()[0] if str(e) else type(e).__name__
        if (what, reason) not in _noticed:
            _noticed.add((what, reason))
            from passivearm.kernels.cache import notice

            notice(f"{what}: no C backend ({reason}); using the numba backend (slower)")
        return None


def _planar(controller, locked, what):
    """The FastPlanarStep of ``controller`` (the coverage check of both backends); for a
    URDF or MJCF arm its shape alone (n, r, locked, _external; the C backend only)."""
    if type(controller.arm).__name__ in ("UrdfArm", "MjcfArm"):
        from types import SimpleNamespace

        n, r = controller.arm.n, controller.r
        lk = np.zeros(n, np.bool_) if locked is None else np.asarray(locked, np.bool_)
        if lk.shape != (n,):
            raise ConfigError(f"locked must have shape ({n},), got {lk.shape}")
        external = (controller.reference is None
                    or pack_reference(controller.reference, r)[0] == REF_EXTERNAL)
        return SimpleNamespace(n=n, r=r, locked=lk, _external=external, chain=True)
    try:
        fs = FastPlanarStep(controller, locked=locked)
    except ConfigError as e:
        raise ConfigError(f"{what} needs a planar arm, planar coordinates and a reference: "
                          f"{e}") from None
    if not generated_for(fs.n, controller.coords.kinds):
        raise ConfigError(
            f"{what} covers planar arms with {' or '.join(map(str, GENERATED_N))} joints "
            "controlled in tip x/y, joint or link-angle coordinates; use controller.fast() "
            "for this one")
    return fs


def _rebuild(cls, controller, backend, locked):
    return cls(controller, backend=backend, locked=locked)


class _Compiled:
    """What CompiledStep and CompiledLaw share: the state of either backend (module doc),
    read and written the same way: ``_st`` the float state, the integral z (r,) at ``_z``,
    t_prev, the anti-windup flag and mu at ``_tp``, ``_sat``, ``_mu``, and ``_lkv`` the
    brake states (n,) (nonzero: locked).

    numba: ``_st`` is ``F`` (floats: FastPlanarStep's record, then the workspace; the
    offsets its layout's), ``_lkv`` a view of ``I`` (ints, the brake states at
    ``I[-1 - n:-1]``). C: ``_st`` is the float64 view of the state buffer (z at 0, then the
    offsets the extension exports), ``_lkv`` its locked slots.
    """

    backend: str
    controller: object
    n: int
    r: int
    _st: np.ndarray
    _lkv: np.ndarray
    _z: int
    _tp: int
    _sat: int
    _mu: int

    @classmethod
    def _make(cls, controller, locked, backend, what, name, external_ok=True):
        fs = _planar(controller, locked, what)
        if not external_ok and fs._external:
            raise ConfigError(f"{what} needs a Step, Ramp or ConstantVelocity reference;"
                              " use controller.fast() for other references")
        n, r = fs.n, fs.r
        chain = getattr(fs, "chain", False)
        if chain and backend == "numba":
            raise ConfigError(f"{what} of a URDF/MJCF arm runs the C backend only; use "
                              "backend 'c' (or 'auto'), or controller.fast()")
        ext = _native(controller, "c" if chain else backend, what)
        if ext is not None:
            if (ext.N, ext.R) != (n, r):
                raise ConfigError(f"the C backend was built for n={ext.N}, r={ext.R}; this "
                                  f"controller has n={n}, r={r} (a builder defect)")
            inherit = getattr(ext, "inherit_vectorcall", None)  # Python < 3.12
            if inherit is not None:  # the call as fast as a plain partial's (~90 ns less)
                inherit(cls)
            buf = bytearray(8 * ext.STATE_SIZE)
            self = functools.partial.__new__(cls, getattr(ext, name), buf)  # type: ignore[type-var]
            self.backend = "c"
            self._st = S = np.frombuffer(buf, np.float64)
            self._z, self._tp, self._sat, self._mu = 0, ext.S_TPREV, ext.S_SAT, ext.S_MU
            S[self._tp] = math.nan
            self._lkv = S[ext.S_LOCKED:ext.S_LOCKED + n]
            self._lkv[:] = fs.locked
        else:
            from passivearm.kernels.straight import call_kernel_for

            # the packs of the generated step (FastPlanarStep._PF, _PI: numba's dispatch
            # cost grows with the number of arrays)
            F, I = fs._PF, fs._PI
            fn = call_kernel_for(name, n, r)
            self = functools.partial.__new__(cls, fn, F, I)  # type: ignore[type-var]
            self.backend = "numba"
            o = fs._off
            self._st, self._lkv = F, I[-1 - n:-1]
            self._z, self._tp, self._sat, self._mu = (int(o[F_Z]), int(o[F_TPREV]),
                                                      int(o[F_SAT]), int(o[F_MU]))
        self.controller = controller
        self.n, self.r = n, r
        return self

    def set_locked(self, locked) -> None:
        """Brake states (n,) bool for the following calls."""
        lk = np.asarray(locked, np.bool_)
        if lk.shape != (self.n,):
            raise ConfigError(f"locked must have shape ({self.n},), got {lk.shape}")
        self._lkv[:] = lk

    @property
    def locked(self) -> np.ndarray:
        """The brake states (n,) bool of the following calls (a copy)."""
        return self._lkv != 0

    def __reduce__(self):  # partial's pickling would lose the controller
        return (_rebuild, (type(self), self.controller, self.backend, self.locked))


class CompiledStep(_Compiled, functools.partial):
    """``tau, mu = step(t, q, qd)``: one step of a planar
    :class:`~passivearm.control.coupling.CouplingController` (module doc): reference y_d(t),
    eq (9) ``ydd = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z``, then the stacked law
    (docs/method.md eq 8). t s; q rad, qd rad/s (n,) float arrays; tau a tuple of r floats
    (N m, after the policy, before any torque clipping by the plant), mu the measure.
    ``step.saturated = True`` freezes the integral in the following steps (anti-windup,
    compute's ``saturated`` keyword) until set False. The PID memory lives inside:
    :meth:`reset`, :attr:`memory`. ``backend``: ``"auto"``, ``"c"`` or ``"numba"``
    (module doc); the attribute ``backend`` says which one runs."""

    def __new__(cls, controller, *, locked=None, backend: str = "auto"):
        self = cls._make(controller, locked, backend, "CompiledStep", "step",
                         external_ok=False)
        self.reset()
        return self

    def reset(self, memory: PIDMemory | None = None) -> None:
        """Zero the integral (or load a :class:`~passivearm.control.pid.PIDMemory`)."""
        r, S = self.r, self._st
        if memory is None:
            S[self._z:self._z + r] = 0.0
            S[self._tp] = math.nan
        else:
            z = np.asarray(memory.integral, float)
            if z.shape != (r,):
                raise ConfigError(f"memory integral has shape {z.shape}; this controller has "
                                  f"{r} motor(s): use reset() or controller.reset()")
            S[self._z:self._z + r] = z
            S[self._tp] = float(memory.t_prev)
        S[self._sat] = 0.0

    @property
    def memory(self) -> PIDMemory:
        """The PID memory (a copy)."""
        S = self._st
        return PIDMemory(S[self._z:self._z + self.r].copy(), float(S[self._tp]))

    @property
    def saturated(self) -> bool:
        """Anti-windup flag of the following steps (the plant clipped the last torque)."""
        return bool(self._st[self._sat] != 0.0)

    @saturated.setter
    def saturated(self, value: bool) -> None:
        self._st[self._sat] = 1.0 if value else 0.0

    @property
    def measure(self) -> float:
        """mu of the last step (also of one that raised DynamicSingularityError)."""
        return float(self._st[self._mu])

    def __repr__(self):
        return f"CompiledStep({self.controller!r}, backend={self.backend!r})"


class CompiledLaw(_Compiled, functools.partial):
    """``tau, qdd, mu = law(q, qd, ydd)``: the stacked coupling law (docs/method.md eq 8)
    ``[M_p; J_y] qdd = [-b_p; ydd - Jdot_y qd]``, ``tau = M_a qdd + b_a`` of a planar arm's
    controller (its coordinates, policy, torque limits, brakes) at the state q rad, qd rad/s
    (n,) for the commanded acceleration ydd (r,) of the controlled coordinates; tau (r
    floats, N m), qdd (n floats, rad/s^2), mu (module doc). ``backend``: ``"auto"``,
    ``"c"`` or ``"numba"`` (module doc)."""

    def __new__(cls, controller, *, locked=None, backend: str = "auto"):
        return cls._make(controller, locked, backend, "CompiledLaw", "law")

    def __repr__(self):
        return f"CompiledLaw({self.controller!r}, backend={self.backend!r})"


__all__ = ["BACKENDS", "CompiledLaw", "CompiledStep", "controller_spec"]
