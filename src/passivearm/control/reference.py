"""References for the controlled coordinates: y_d(t), yd_d(t), ydd_d(t).

Every reference is a callable ``ref(t) -> (y, yd, ydd)``, each of shape (r,), in the units of
the coordinates. :class:`Step`, :class:`Ramp` (up at constant velocity, then back down, as in
the paper's Fig. 5), :class:`ConstantVelocity` (Fig. 6), :class:`Trapezoid` (rest to rest with
bounded acceleration), :class:`Samples` (tabulated, e.g. from CSV).

Step, Ramp and ConstantVelocity are evaluated by the compiled
:func:`passivearm.kernels.reference.reference_kernel` (the one copy of their formulas, which
the compiled control steps and rollouts run too), from the packed vector made once at
construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from passivearm.errors import ConfigError, NonFiniteError
from passivearm.kernels.reference import (
    evaluate_reference,
    pack_constant_velocity,
    pack_ramp,
    pack_step,
)
from passivearm.safetext import read_csv_row

#: (kind, R, r) of a compiled reference: its kind code, packed vector, component count
_Pack = tuple[int, np.ndarray, int]


def _pack_field():
    return field(init=False, repr=False, compare=False)


def _packed(obj, pack, *args):
    """Store (kind, R, r) of a reference on the frozen dataclass ``obj``."""
    try:
        r = int(np.prod(np.broadcast_shapes(*(np.shape(a) for a in args[:2]))))
        kind, R = pack(*args, r)
    except ValueError:
        raise ConfigError(f"{type(obj).__name__}: the vectors {[np.shape(a) for a in args[:2]]}"
                          " must have the same size (or size 1)") from None
    object.__setattr__(obj, "_pack", (kind, R, r))


class _PackedReference:
    """What Step, Ramp and ConstantVelocity share: ``ref(t)`` is the compiled
    :func:`~passivearm.kernels.reference.evaluate_reference` of their packed vector."""

    _pack: _Pack

    def __call__(self, t):
        return evaluate_reference(*self._pack[:2], t, self._pack[2])


def _vec(name, v):
    a = np.atleast_1d(np.asarray(v, dtype=float))
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"reference {name} is not finite: {a.tolist()}")
    return a


@dataclass(frozen=True)
class Step(_PackedReference):
    """y_d = target for t >= t0 (``initial`` before), yd_d = ydd_d = 0."""

    target: np.ndarray
    initial: np.ndarray | None = None
    t0: float = 0.0
    _pack: _Pack = _pack_field()

    def __init__(self, target: ArrayLike, initial: ArrayLike | None = None, t0: float = 0.0):
        tv = _vec("target", target)
        iv = None if initial is None else _vec("initial", initial)
        object.__setattr__(self, "target", tv)
        object.__setattr__(self, "initial", iv)
        object.__setattr__(self, "t0", t0)
        try:
            kind, R = pack_step(tv, iv, t0, tv.size)
        except ValueError:
            given = None if iv is None else iv.tolist()
            raise ConfigError(f"step initial {given} does not fit the target "
                              f"{tv.tolist()}; give one value per component") from None
        object.__setattr__(self, "_pack", (kind, R, tv.size))


@dataclass(frozen=True)
class ConstantVelocity(_PackedReference):
    """y_d = start + velocity (t - t0) for t >= t0 (start before), ydd_d = 0."""

    start: np.ndarray
    velocity: np.ndarray
    t0: float = 0.0
    _pack: _Pack = _pack_field()

    def __init__(self, start: ArrayLike, velocity: ArrayLike, t0: float = 0.0):
        object.__setattr__(self, "start", _vec("start", start))
        object.__setattr__(self, "velocity", _vec("velocity", velocity))
        object.__setattr__(self, "t0", t0)
        _packed(self, pack_constant_velocity, self.start, self.velocity, self.t0)


@dataclass(frozen=True)
class Ramp(_PackedReference):
    """Up and back: y_d rises from ``start`` at ``speed`` for ``rise_time`` s after t0, then
    returns at the same speed, then holds. The velocity jumps at t0, at the reversal
    (t0 + rise_time) and at the end (t0 + 2 rise_time): the paper's Fig. 5 reference.
    """

    start: np.ndarray
    speed: np.ndarray
    rise_time: float
    t0: float = 0.0
    _pack: _Pack = _pack_field()

    def __init__(self, start: ArrayLike, speed: ArrayLike, rise_time: float, t0: float = 0.0):
        object.__setattr__(self, "start", _vec("start", start))
        object.__setattr__(self, "speed", _vec("speed", speed))
        object.__setattr__(self, "rise_time", rise_time)
        object.__setattr__(self, "t0", t0)
        if not self.rise_time > 0:
            raise ConfigError(f"ramp rise_time must be > 0, got {self.rise_time}")
        _packed(self, pack_ramp, self.start, self.speed, self.rise_time, self.t0)

    @property
    def events(self) -> tuple[float, float, float]:
        """(start, reversal, end) times, s."""
        return self.t0, self.t0 + self.rise_time, self.t0 + 2 * self.rise_time


@dataclass(frozen=True)
class Trapezoid:
    """Rest-to-rest motion from ``start`` to ``target`` with a trapezoidal velocity profile
    (peak velocity ``vmax``, acceleration ``amax``; a triangle if the distance is short),
    beginning at t0. Components move in sync (same duration)."""

    start: np.ndarray
    target: np.ndarray
    vmax: float
    amax: float
    t0: float = 0.0

    def __init__(self, start: ArrayLike, target: ArrayLike, vmax: float, amax: float,
                 t0: float = 0.0):
        object.__setattr__(self, "start", _vec("start", start))
        object.__setattr__(self, "target", _vec("target", target))
        object.__setattr__(self, "vmax", vmax)
        object.__setattr__(self, "amax", amax)
        object.__setattr__(self, "t0", t0)
        if not (self.vmax > 0 and self.amax > 0):
            raise ConfigError(f"trapezoid vmax and amax must be > 0, got {self.vmax}, "
                              f"{self.amax}")

    def _profile(self):
        d = float(np.max(np.abs(self.target - self.start)))
        ta = self.vmax / self.amax
        if d <= self.vmax * ta:  # triangle
            ta = np.sqrt(d / self.amax)
            return d, ta, 0.0, self.amax * ta
        return d, ta, d / self.vmax - ta, self.vmax

    @property
    def duration(self) -> float:
        d, ta, tc, _ = self._profile()
        return 2 * ta + tc

    def __call__(self, t):
        d, ta, tc, v = self._profile()
        z = np.zeros_like(self.start)
        if d == 0.0 or t <= self.t0:
            return self.start.copy(), z, z
        a = v / ta
        u = t - self.t0
        if u < ta:
            s, sd, sdd = 0.5 * a * u * u, a * u, a
        elif u < ta + tc:
            s, sd, sdd = 0.5 * a * ta * ta + v * (u - ta), v, 0.0
        elif u < 2 * ta + tc:
            w = 2 * ta + tc - u
            s, sd, sdd = d - 0.5 * a * w * w, a * w, -a
        else:
            s, sd, sdd = d, 0.0, 0.0
        unit = (self.target - self.start) / d
        return self.start + unit * s, unit * sd, unit * sdd


class Samples:
    """Tabulated reference: times (N,) s and values (N, r); velocity and acceleration from a
    cubic spline (scipy), held constant outside the table."""

    def __init__(self, times, values):
        from scipy.interpolate import CubicSpline

        t = _vec("times", times)
        v = np.asarray(values, dtype=float)
        if v.ndim == 1:
            v = v[:, None]
        if v.shape[0] != t.size or t.size < 2:
            raise ConfigError(f"reference samples need >= 2 rows of times and values, got "
                              f"{t.size} times and {v.shape[0]} rows")
        if np.any(np.diff(t) <= 0):
            raise ConfigError("reference sample times must increase strictly")
        if not np.all(np.isfinite(v)):
            raise NonFiniteError("reference sample values are not finite")
        self.times, self.values = t, v
        self._spline = CubicSpline(t, v, bc_type="clamped")

    @classmethod
    def from_csv(cls, path) -> Samples:
        """Read a CSV with a header: first column time (s), the others one per coordinate.
        :class:`ConfigError` (one line) unless it is a regular file of at most
        ``passivearm._files.LIMITS["reference"]`` bytes of UTF-8 numbers (a device or a
        FIFO is refused without a read)."""
        import io
        import warnings

        from passivearm._files import read_text

        text = read_text(path, "reference CSV", "reference")
        try:
            f = io.StringIO(text)
            read_csv_row(f)  # the header (a quoted cell may span lines)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # an empty table is refused below
                data = np.loadtxt(f, delimiter=",", ndmin=2)
        except (ValueError, MemoryError) as e:
            why = " ".join(str(e).split())[:120]
            raise ConfigError(f"cannot read reference CSV {path}: {why}") from None
        if data.size == 0:
            raise ConfigError(f"reference CSV {path} has no rows after its header; give rows "
                              "of time (s) and values")
        if data.shape[1] < 2:
            raise ConfigError(f"reference CSV {path} needs a time column and at least one "
                              f"value column; it has {data.shape[1]}")
        return cls(data[:, 0], data[:, 1:])

    def __call__(self, t):
        tt = min(max(t, self.times[0]), self.times[-1])
        y = self._spline(tt)
        if t < self.times[0] or t > self.times[-1]:
            z = np.zeros_like(y)
            return y, z, z
        return y, self._spline(tt, 1), self._spline(tt, 2)
