"""References the motion layer plans from the measured state: quintic blends with coasting.

A :class:`Quintic` joins (y0, v0, a0) at t0 to (y1, v1, 0) at t0 + T with the fifth-order
polynomial

    y(t0 + u) = c0 + c1 u + c2 u^2 + c3 u^3 + c4 u^4 + c5 u^5,   0 <= u <= T

and continues at the constant velocity v1 afterwards (y = y1 + v1 (t - t0 - T); v1 = 0 holds
y1). Starting from the measured position, velocity and acceleration of a coordinate makes the
commanded acceleration of eq (9) continuous when a phase starts or the controlled coordinate
switches (the PID error starts at zero, so ydd* = ydd_d(t0) = a0).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from passivearm.errors import ConfigError, NonFiniteError


def _quintic_coefficients(y0, v0, a0, y1, v1, T):
    """(6, r) coefficients c0..c5 of the quintic with the boundary values (module doc)."""
    h = y1 - y0
    c0, c1, c2 = y0, v0, 0.5 * a0
    # remaining conditions at u = T with a1 = 0
    c3 = (10 * h - (6 * v0 + 4 * v1) * T - 1.5 * a0 * T**2) / T**3
    c4 = (-15 * h + (8 * v0 + 7 * v1) * T + 1.5 * a0 * T**2) / T**4
    c5 = (6 * h - 3 * (v0 + v1) * T - 0.5 * a0 * T**2) / T**5
    return np.array([c0, c1, c2, c3, c4, c5])


@dataclass(frozen=True)
class Quintic:
    """Reference y_d(t), yd_d(t), ydd_d(t), each shape (r,), from (y0, v0, a0) at ``t0`` to
    (y1, v1, 0) at ``t0 + duration``, then constant velocity v1 (module doc).

    Units are those of the coordinate (m or rad) and s. Build with :meth:`fit` to choose the
    shortest duration within velocity and acceleration bounds.
    """

    t0: float
    duration: float
    y0: np.ndarray
    v0: np.ndarray
    a0: np.ndarray
    y1: np.ndarray
    v1: np.ndarray
    #: (6, r) the polynomial's coefficients c0..c5 in u = t - t0 (derived in __post_init__)
    _c: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        for name in ("y0", "v0", "a0", "y1", "v1"):
            v = np.atleast_1d(np.asarray(getattr(self, name), dtype=float))
            if not np.all(np.isfinite(v)):
                raise NonFiniteError(f"quintic {name} is not finite: {v.tolist()}")
            object.__setattr__(self, name, v)
        shape = np.broadcast_shapes(*(getattr(self, k).shape for k in ("y0", "v0", "a0", "y1",
                                                                       "v1")))
        for name in ("y0", "v0", "a0", "y1", "v1"):
            object.__setattr__(self, name, np.broadcast_to(getattr(self, name), shape).copy())
        if not (self.duration > 0 and np.isfinite(self.duration)):
            raise ConfigError(f"quintic duration must be > 0 s, got {self.duration}")
        object.__setattr__(self, "_c", _quintic_coefficients(
            self.y0, self.v0, self.a0, self.y1, self.v1, float(self.duration)))

    @property
    def t_end(self) -> float:
        """t0 + duration, s."""
        return self.t0 + self.duration

    def __call__(self, t):
        u = t - self.t0
        if u <= 0.0:
            return self.y0.copy(), self.v0.copy(), self.a0.copy()
        T = self.duration
        if u >= T:
            return self.y1 + self.v1 * (u - T), self.v1.copy(), np.zeros_like(self.y1)
        c = self._c
        y = c[0] + u * (c[1] + u * (c[2] + u * (c[3] + u * (c[4] + u * c[5]))))
        yd = c[1] + u * (2 * c[2] + u * (3 * c[3] + u * (4 * c[4] + u * 5 * c[5])))
        ydd = 2 * c[2] + u * (6 * c[3] + u * (12 * c[4] + u * 20 * c[5]))
        return y, yd, ydd

    def peaks(self, samples: int = 64) -> tuple[float, float]:
        """(max |yd_d|, max |ydd_d|) over [t0, t0 + duration], sampled."""
        us = np.linspace(0.0, self.duration, samples)
        v = np.array([self(self.t0 + u)[1] for u in us])
        a = np.array([self(self.t0 + u)[2] for u in us])
        return float(np.abs(v).max()), float(np.abs(a).max())

    @classmethod
    def fit(cls, t0, y0, v0, a0, y1, v1=0.0, *, vmax: float, amax: float,
            tmin: float = 0.05) -> Quintic:
        """The quintic of shortest duration (to 5 %) whose peak velocity stays within
        max(vmax, |v0|, |v1|) and peak acceleration within max(amax, |a0|).

        Parameters
        ----------
        t0 : start time, s.  y0, v0, a0 : (r,) start state.  y1, v1 : (r,) end position and
        velocity.  vmax, amax : bounds (units/s, units/s^2), > 0.  tmin : shortest duration, s.
        """
        if not (vmax > 0 and amax > 0):
            raise ConfigError(f"vmax and amax must be > 0, got {vmax}, {amax}")
        y0, v0, a0, y1, v1 = (np.atleast_1d(np.asarray(x, float)) for x in (y0, v0, a0, y1, v1))
        vlim = max(vmax, float(np.abs(v0).max()), float(np.abs(v1).max())) * 1.0001
        alim = max(amax, float(np.abs(a0).max())) * 1.0001
        d = float(np.abs(y1 - y0).max())
        # the rest-to-rest quintic peaks at 1.875 d/T and 5.77 d/T^2
        T = max(tmin, 1.875 * d / vlim, np.sqrt(5.78 * d / alim))
        for _ in range(200):
            q = cls(t0, T, y0, v0, a0, y1, v1)
            pv, pa = q.peaks()
            if pv <= vlim and pa <= alim:
                return q
            T *= 1.05
        return q
