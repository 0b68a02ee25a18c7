"""The PID outer loop of docs/method.md eq (9), with explicit integral memory and anti-windup.

    ydd* = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z,    dz/dt = y_d - y        (9)

Fed to the coupling law, the tracking error e = y_d - y obeys

    edd + K_v ed + K_p e + K_i z = 0                                                (10)

The integral z is declared state (:class:`PIDMemory`), never hidden in an object, so a
controller is a pure function of (t, state, memory). Anti-windup: |K_i z| is clamped to
``integral_limit`` (an acceleration), and z is frozen while the last torque saturated.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from passivearm.errors import ConfigError
from passivearm.kernels.pid import integral_bounds, pid_kernel


@dataclass(frozen=True)
class PIDGains:
    """Diagonal gains of eq (9), each shape (r,): kp (1/s^2), kv (1/s), ki (1/s^3).

    ``integral_limit`` bounds |K_i z| (units of ydd); inf for no bound.
    """

    kp: np.ndarray
    kv: np.ndarray
    ki: np.ndarray
    integral_limit: float = np.inf

    def __post_init__(self):
        from passivearm._checks import real_array

        for name in ("kp", "kv", "ki"):
            v = np.atleast_1d(real_array(f"gain {name}", getattr(self, name), finite=False))
            if not np.all(np.isfinite(v)) or np.any(v < 0):
                raise ConfigError(f"gain {name} must be finite and >= 0, got {v.tolist()}")
            object.__setattr__(self, name, v)
        if isinstance(self.integral_limit, (str, bytes)) or not (self.integral_limit > 0):
            raise ConfigError(f"integral_limit must be > 0, got {self.integral_limit}")

    @classmethod
    def critically_damped(cls, omega: float = 10.0, r: int = 1, *, integral: bool = True,
                          integral_limit: float = np.inf) -> PIDGains:
        """Gains placing every pole of eq (10) at -omega (rad/s).

        With the integral: s^3 + K_v s^2 + K_p s + K_i = (s + omega)^3, so K_v = 3 omega,
        K_p = 3 omega^2, K_i = omega^3. Without: (s + omega)^2, K_v = 2 omega, K_p = omega^2.
        The default omega = 10 rad/s settles a step (to 2 %) in about 0.66 s with the
        integral, at torques the paper's motor can give.
        """
        from passivearm._checks import real_number

        omega = np.float64(real_number("omega", omega, positive=True))
        one = np.ones(r)
        with np.errstate(over="ignore"):
            gains = ((3 * omega**2 * one, 3 * omega * one, omega**3 * one) if integral
                     else (omega**2 * one, 2 * omega * one, 0 * one))
        if not all(np.all(np.isfinite(g)) for g in gains):
            raise ConfigError(f"omega = {omega:g} rad/s gives gains beyond the float range; "
                              "choose a smaller frequency")
        return cls(*gains, integral_limit)

    def for_size(self, r: int) -> PIDGains:
        """These gains broadcast to r components; :class:`ConfigError` if they do not fit."""
        try:
            kp, kv, ki = (np.broadcast_to(g, (r,)).copy() for g in (self.kp, self.kv,
                                                                    self.ki))
            return PIDGains(kp, kv, ki, self.integral_limit)
        except ValueError:
            raise ConfigError(f"gains have {self.kp.size} entries; {r} are needed") from None


class PIDMemory(NamedTuple):
    """Controller memory: integral z (r,) of y_d - y (unit s), time of last call (s)."""

    integral: np.ndarray
    t_prev: float

    @classmethod
    def zeros(cls, r: int) -> PIDMemory:
        return cls(np.zeros(r), np.nan)


def pid_acceleration(gains: PIDGains, t: float, ref, y, yd, memory: PIDMemory,
                     saturated: bool = False) -> tuple[np.ndarray, PIDMemory]:
    """ydd* of eq (9) and the updated memory (computed by :func:`passivearm.kernels.pid.pid_kernel`,
    the one copy of eq (9) and its anti-windup clamp, which the compiled paths run too).

    Parameters
    ----------
    gains : PIDGains of size r.  t : time, s.
    ref : (y_d, yd_d, ydd_d), each (r,).  y, yd : measured (r,).
    memory : PIDMemory; the integral is advanced by e (t - t_prev) (rectangle rule).
    saturated : the previous torque hit its limit (freezes the integral).
    """
    y_d, yd_d, ydd_d = ref
    parts = (y_d, yd_d, ydd_d, y, yd, memory.integral, gains.kp, gains.kv, gains.ki)
    r0 = np.shape(y)
    if all(type(v) is np.ndarray and v.dtype == np.float64 and v.shape == r0 and v.ndim == 1
           and v.flags.c_contiguous for v in parts):
        # the controllers' call: every part already a contiguous (r,) float vector
        shape, r = r0, r0[0]
    else:
        shape = np.broadcast_shapes(*(np.shape(v) for v in parts))
        r = int(np.prod(shape))

        def vec(v):
            return np.ascontiguousarray(np.broadcast_to(v, shape), dtype=float).reshape(r)

        parts = tuple(vec(v) for v in parts)
    y_d, yd_d, ydd_d, y, yd, z, kp, kv, ki = parts
    z = z.copy()  # the kernel advances z in place; the caller's memory stays as it was
    ydd = np.empty(r)
    pid_kernel(kp, kv, ki, integral_bounds(ki, gains.integral_limit, r), float(t), y_d, yd_d,
               ydd_d, y, yd, z, float(memory.t_prev), bool(saturated), ydd)
    return ydd.reshape(shape), PIDMemory(z.reshape(shape), t)
