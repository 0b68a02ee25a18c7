"""The exported C controller called from Python through cffi, with the interface of
:class:`~passivearm.control.CouplingController` (so :func:`passivearm.sim.simulate`,
:func:`passivearm.sim.mujoco_engine.simulate_mujoco` and the hardware loop run it).

    ctrl = CController(export_dir)                 # or CController(coupling_controller)
    memory = ctrl.reset()
    tau, memory, mu = ctrl.compute(t, q, qd, memory, locked, saturated)

The C step clips tau to the motor limits and remembers that it did (``memory.saturated``,
which freezes the integral at the next call as ``saturated=True`` does for the Python
controller), so in a loop that clips as the simulator does both give the same torques.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path
from typing import NamedTuple

import numpy as np

from passivearm._files import read_json
from passivearm.errors import (
    ConfigError,
    DynamicSingularityError,
    NonFiniteError,
    UnboundedTorqueError,
)


class CMemory(NamedTuple):
    """Memory of the C controller: integral z (r,), time of the last call (NaN before the
    first), and whether the last torque was clipped."""

    integral: np.ndarray
    t_prev: float
    saturated: bool = False


def _cdef(prefix: str, real: str, n: int, r: int) -> str:
    return f"""
typedef {real} {prefix}_real;
typedef struct {{ {prefix}_real z[{r}]; double t_prev; int started; int saturated; }}
    {prefix}_memory;
void {prefix}_reset({prefix}_memory *mem);
int {prefix}_step(double t, const {prefix}_real q[{n}], const {prefix}_real qd[{n}],
                  const unsigned char *locked, const {prefix}_real *ref, {prefix}_memory *mem,
                  {prefix}_real tau[{r}], {prefix}_real *mu);
int {prefix}_law(const {prefix}_real q[{n}], const {prefix}_real qd[{n}],
                 const unsigned char *locked, const {prefix}_real ydd[{r}],
                 {prefix}_real tau[{r}], {prefix}_real qdd[{n}], {prefix}_real *mu);
void {prefix}_model(const {prefix}_real q[{n}], const {prefix}_real qd[{n}], {prefix}_real *M,
                    {prefix}_real *b, {prefix}_real *y);
"""


class CController:
    """An exported controller (docs/codegen.md) compiled and loaded with cffi.

    Parameters
    ----------
    source : an export directory (:func:`~passivearm.codegen.export_c`), or a
        CouplingController (exported to a temporary directory first).
    precision : ``"double"`` or ``"float"`` (the export must contain it).
    reference : callable t -> (y_d, yd_d, ydd_d) passed to the C at every call; default the
        C's built-in reference (required when the export has none).

    Raises :class:`~passivearm.csource.build.CompilerError` without a C compiler.
    """

    def __init__(self, source, precision: str = "double", *, reference=None):
        from passivearm._optional import require
        from passivearm.csource.build import shared_library

        cffi = require("cffi", "codegen", "calling the exported C from Python (CController)")
        from passivearm.control.coupling import CouplingController

        self.controller = None
        if isinstance(source, CouplingController):
            from passivearm.codegen.export import export_c

            self.controller = source
            self._tmp = tempfile.TemporaryDirectory(prefix="passivearm-c-")
            source = export_c(source, Path(self._tmp.name) / "export",
                              precision="both", compile_check=False)
        d = Path(source)
        try:
            man = read_json(d / "manifest.json", "C export manifest")
        except (OSError, ValueError):
            raise ConfigError(f"{d} is not a passivearm C export (no readable manifest.json); "
                              "create one with passivearm export-c") from None
        if precision not in ("double", "float"):
            raise ConfigError(f"precision {precision!r}: use 'double' or 'float'")
        from passivearm.codegen.export import _check_prefix

        _check_prefix(man.get("prefix") if isinstance(man, dict) else None)
        prefix = man["prefix"] if precision == "double" else man["prefix"] + "_f32"
        if not (d / f"{prefix}.c").is_file():
            raise ConfigError(f"{d} has no {precision} controller ({prefix}.c); export with "
                              f"precision='{precision}' or 'both'")
        self.manifest = man
        self.n, self.r = int(man["n"]), int(man["r"])
        self.controlled = tuple(man["controlled"])
        self.precision = precision
        self.reference = reference if reference is not None else (
            self.controller.reference if self.controller is not None else None)
        self._external = reference is not None
        if man["ref_kind"] == 0 and reference is None:
            if self.controller is not None and self.controller.reference is not None:
                self._external = True
            else:
                raise ConfigError("this export has no built-in reference: pass "
                                  "reference=callable(t) -> (y_d, yd_d, ydd_d)")
        real = "double" if precision == "double" else "float"
        self._dtype = np.float64 if precision == "double" else np.float32
        ffi = self.ffi = cffi.FFI()
        ffi.cdef(_cdef(prefix, real, self.n, self.r))
        self.library = shared_library(d, f"{prefix}.c")
        self.lib = ffi.dlopen(str(self.library))
        self._step = getattr(self.lib, f"{prefix}_step")
        self._model = getattr(self.lib, f"{prefix}_model")
        self._law = getattr(self.lib, f"{prefix}_law")
        self._mem = ffi.new(f"{prefix}_memory *")
        n, r = self.n, self.r
        self._bufs = {k: ffi.new(f"{real}[{m}]") for k, m in
                      (("q", n), ("qd", n), ("tau", r), ("mu", 1), ("ref", 3 * r),
                       ("M", n * n), ("b", n), ("y", r), ("ydd", r), ("qdd", n))}
        self._np = {k: np.frombuffer(ffi.buffer(v), dtype=self._dtype)
                    for k, v in self._bufs.items()}
        self._locked = ffi.new(f"unsigned char[{n}]")
        self._locked_np = np.frombuffer(ffi.buffer(self._locked), dtype=np.uint8)
        self._z = np.frombuffer(ffi.buffer(self._mem.z), dtype=self._dtype)

    def reset(self) -> CMemory:
        """Fresh memory (integral zero, no previous call)."""
        return CMemory(np.zeros(self.r), math.nan, False)

    def _check(self, q, qd, memory, locked):
        """Every shape entering the C, checked here (the C reads fixed-size arrays)."""
        from passivearm.errors import ActuationError

        n, r = self.n, self.r
        if np.shape(q) != (n,) or np.shape(qd) != (n,):
            raise NonFiniteError(f"state must have {n} joint positions and velocities, got "
                                 f"shapes {np.shape(q)} and {np.shape(qd)}")
        if np.shape(memory.integral) != (r,):
            raise ConfigError(f"memory integral has shape {np.shape(memory.integral)}; this "
                              f"controller has {r} motor(s): use reset()")
        if locked is not None and np.shape(locked) != (n,):
            raise ActuationError(f"locked must have {n} entries (one per joint), got shape "
                                 f"{np.shape(locked)}")

    def _load(self, q, qd, locked=None):
        """q, qd into the C's buffers; the brake states' pointer (NULL: none given)."""
        self._np["q"][:] = q
        self._np["qd"][:] = qd
        if locked is None:
            return self.ffi.NULL
        self._locked_np[:] = np.asarray(locked, dtype=bool)
        return self._locked

    def step_raw(self, t, q, qd, memory: CMemory, locked=None):
        """(status, tau (r,), new memory, mu) without raising: the C call as it is."""
        self._check(q, qd, memory, locked)
        B, Z = self._np, self._z
        lk = self._load(q, qd, locked)
        Z[:] = memory.integral
        mem = self._mem
        mem.started = 0 if math.isnan(memory.t_prev) else 1
        mem.t_prev = 0.0 if math.isnan(memory.t_prev) else float(memory.t_prev)
        mem.saturated = 1 if memory.saturated else 0
        ref = self.ffi.NULL
        if self._external:
            assert self.reference is not None  # _external: given, or the controller's own
            yr = self.reference(t)
            for i in range(3):
                v = np.asarray(yr[i], float)
                if v.shape not in ((self.r,), ()):
                    raise ConfigError(f"the reference returned shape {v.shape}; it must give "
                                      f"{self.r} value(s) per component")
                B["ref"][i * self.r:(i + 1) * self.r] = v
            ref = self._bufs["ref"]
        status = self._step(float(t), self._bufs["q"], self._bufs["qd"], lk, ref, mem,
                            self._bufs["tau"], self._bufs["mu"])
        new = CMemory(Z.astype(float), float(t) if mem.started else memory.t_prev,
                      bool(mem.saturated))
        return int(status), B["tau"].astype(float), new, float(B["mu"][0])

    def compute(self, t, q, qd, memory, locked=None, saturated: bool = False):
        """:class:`~passivearm.control.interface.ControlOutput` (tau (r,), new memory, mu) as
        :meth:`CouplingController.compute` (a :class:`~passivearm.control.Controller`); raises
        DynamicSingularityError (status SINGULAR), UnboundedTorqueError (status TORQUE) and
        NonFiniteError (status NONFINITE)."""
        if not isinstance(memory, CMemory):
            memory = CMemory(np.asarray(memory.integral, float), float(memory.t_prev), False)
        if saturated and not memory.saturated:
            memory = memory._replace(saturated=True)
        status, tau, new, mu = self.step_raw(t, q, qd, memory, locked)
        if status == 1:
            raise DynamicSingularityError(
                f"dynamic singularity at t={t:.4g} s controlling {list(self.controlled)}: "
                f"measure {mu:.3g} below {self.manifest['threshold']:g} (exported C "
                "controller); switch the controlled coordinate or choose policy 'damped'", mu)
        if status == 3:
            raise UnboundedTorqueError(
                f"the coupling law would demand a torque beyond the stated bound at t={t:.4g} s "
                f"controlling {list(self.controlled)} (measure {mu:.3g}; exported C controller);"
                " switch the controlled coordinate, plan around it, or choose policy 'damped'",
                mu)
        if status == 4:
            raise ConfigError("the exported controller has no built-in reference and none "
                              "was given: pass reference=callable(t) -> (y_d, yd_d, ydd_d)")
        if status == 2:
            raise NonFiniteError(f"state or reference is not finite at t={t:g} s: "
                                 f"q={np.asarray(q).tolist()}, qd={np.asarray(qd).tolist()}")
        from passivearm.control.interface import ControlOutput

        return ControlOutput(tau, new, mu)

    def law_raw(self, q, qd, ydd, locked=None):
        """(status, tau (r,), qdd (n,), mu) of ``<prefix>_law``: the stacked law (docs/method.md
        eq 8) at q, qd (n,) for the commanded acceleration ydd (r,), without raising (status
        0 OK, 1 SINGULAR, 2 NONFINITE, 3 TORQUE; tau and qdd zero unless OK)."""
        self._check(q, qd, self.reset(), locked)
        if np.shape(ydd) != (self.r,):
            raise ConfigError(f"ydd must have shape ({self.r},), got {np.shape(ydd)}")
        B = self._np
        lk = self._load(q, qd, locked)
        B["ydd"][:] = ydd
        status = self._law(self._bufs["q"], self._bufs["qd"], lk, self._bufs["ydd"],
                           self._bufs["tau"], self._bufs["qdd"], self._bufs["mu"])
        return (int(status), B["tau"].astype(float), B["qdd"].astype(float),
                float(B["mu"][0]))

    def model(self, q, qd):
        """(M (n, n), b (n,), y (r,)) of the exported model at (q, qd)."""
        B = self._np
        self._load(q, qd)
        self._model(self._bufs["q"], self._bufs["qd"], self._bufs["M"], self._bufs["b"],
                    self._bufs["y"])
        return (B["M"].astype(float).reshape(self.n, self.n), B["b"].astype(float),
                B["y"].astype(float))

    def __repr__(self):
        return f"CController({self.library.name}, controlled={list(self.controlled)})"
