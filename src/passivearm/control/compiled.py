"""The fastest single-state calls from Python: the coupling law and one controller step of a
planar arm on the straight-line kernels generated from the symbolic model
(passivearm.kernels.generated.planar; docs/performance.md).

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
:class:`~passivearm.errors.DynamicSingularityError`, a non-finite state
:class:`~passivearm.errors.NonFiniteError`, from inside the compiled call.

Both objects are :class:`functools.partial` of one compiled function, so a call costs the
numba dispatch of its arguments and the arithmetic, nothing in Python. They cover planar arms
with 2 or 3 joints controlled in tip x/y, joint or link-angle coordinates (the others: use
``controller.fast()``), with a Step, Ramp or ConstantVelocity reference for the step.
One object per thread (each owns its scratch).
"""

from __future__ import annotations

import functools

import numpy as np

from passivearm.control.fast import FastPlanarStep
from passivearm.control.pid import PIDMemory
from passivearm.errors import ConfigError
from passivearm.kernels.scratch import _F_MU, _F_SAT, _F_TPREV, _F_Z
from passivearm.kernels.straight import GENERATED_N, generated_for


def _packed(controller, locked, what):
    from passivearm.kernels.generated import planar as gen

    try:
        fs = FastPlanarStep(controller, locked=locked)
    except ConfigError as e:
        raise ConfigError(f"{what} needs a planar arm, planar coordinates and a reference: "
                          f"{e}") from None
    kinds = controller.coords.kinds
    if not generated_for(fs.n, kinds):
        raise ConfigError(
            f"{what} covers planar arms with {' or '.join(map(str, GENERATED_N))} joints "
            "controlled in tip x/y, joint or link-angle coordinates; use controller.fast() "
            "for this one")
    # one float and one int array (numba's dispatch cost grows with the number of arrays):
    # FastPlanarStep's F then the workspace; its I then the brake states and the offset
    F = np.concatenate([fs.F, fs.ws.ravel()])
    I = np.concatenate([fs.I, fs.locked.astype(np.int64), [fs.F.shape[0]]]).astype(np.int64)
    return fs, gen, F, I


class _Packed:
    """The packed state shared by CompiledStep and CompiledLaw (module doc)."""

    def _init(self, fs, F, I, controller):
        self._fs = fs
        self._F = F
        self._I = I
        self.controller = controller
        self.n, self.r = fs.n, fs.r

    def set_locked(self, locked) -> None:
        """Brake states (n,) bool for the following calls."""
        lk = np.asarray(locked, np.bool_)
        if lk.shape != (self.n,):
            raise ConfigError(f"locked must have shape ({self.n},), got {lk.shape}")
        self._I[-1 - self.n:-1] = lk

    def __reduce__(self):  # partial's pickling would lose the controller
        return (type(self), (self.controller,))


class CompiledStep(_Packed, functools.partial):
    """``tau, mu = step(t, q, qd)``: one step of a planar
    :class:`~passivearm.control.coupling.CouplingController` (module doc); t s, q rad,
    qd rad/s (n,) float arrays; tau a tuple of r floats (N m, after the policy, before any
    torque clipping by the plant), mu the measure. ``step.saturated = True`` freezes the
    integral in the following steps (anti-windup, compute's ``saturated`` keyword) until set
    False. The PID memory lives inside: :meth:`reset`, :attr:`memory`."""

    def __new__(cls, controller, *, locked=None):
        fs, gen, F, I = _packed(controller, locked, "CompiledStep")
        if fs._external:
            raise ConfigError("CompiledStep needs a Step, Ramp or ConstantVelocity reference;"
                              " use controller.fast() for other references")
        self = super().__new__(cls, getattr(gen, f"step_call_n{fs.n}r{fs.r}"), F, I)
        self._init(fs, F, I, controller)
        self.reset()
        return self

    def reset(self, memory: PIDMemory | None = None) -> None:
        """Zero the integral (or load a :class:`~passivearm.control.pid.PIDMemory`)."""
        o, r = self._fs._off, self.r
        z = self._F[o[_F_Z]:o[_F_Z] + r]
        if memory is None:
            z[:] = 0.0
            self._F[o[_F_TPREV]] = np.nan
        else:
            z[:] = memory.integral
            self._F[o[_F_TPREV]] = memory.t_prev
        self._F[o[_F_SAT]] = 0.0

    @property
    def memory(self) -> PIDMemory:
        """The PID memory (a copy)."""
        o = self._fs._off
        return PIDMemory(self._F[o[_F_Z]:o[_F_Z] + self.r].copy(), float(self._F[o[_F_TPREV]]))

    @property
    def saturated(self) -> bool:
        """Anti-windup flag of the following steps (the plant clipped the last torque)."""
        return bool(self._F[self._fs._off[_F_SAT]] != 0.0)

    @saturated.setter
    def saturated(self, value: bool) -> None:
        self._F[self._fs._off[_F_SAT]] = 1.0 if value else 0.0

    @property
    def measure(self) -> float:
        """mu of the last step."""
        return float(self._F[self._fs._off[_F_MU]])

    def __repr__(self):
        return f"CompiledStep({self.controller!r})"


class CompiledLaw(_Packed, functools.partial):
    """``tau, qdd, mu = law(q, qd, ydd)``: the stacked coupling law (docs/method.md eq 8) of
    a planar arm's controller (its coordinates, policy, torque limits, brakes) at the state
    q, qd (n,) for the commanded acceleration ydd (r,) of the controlled coordinates; tau
    (r floats, N m), qdd (n floats, rad/s^2), mu (module doc)."""

    def __new__(cls, controller, *, locked=None):
        fs, gen, F, I = _packed(controller, locked, "CompiledLaw")
        self = super().__new__(cls, getattr(gen, f"law_call_n{fs.n}r{fs.r}"), F, I)
        self._init(fs, F, I, controller)
        return self

    def __repr__(self):
        return f"CompiledLaw({self.controller!r})"


__all__ = ["CompiledLaw", "CompiledStep"]
