"""Path coordinates of a planar arm's tip (the 1993 journal version's path tracking).

For a path in the plane and the tip p (m), the coordinates are

    s(p) : arc length along the path of the tip's closest point, m
    d(p) : signed normal distance of the tip from the path, m (positive to the left of the
           direction of travel)

With the tip kinematics pd = J_p qd and pdd = J_p qdd + a_p (a_p = Jdot_p qd), the chain rule
gives for c in {s, d}

    J_c = grad c(p)^T J_p,        Jdot_c qd = grad c(p)^T a_p + pd^T (Hess c)(p) pd

Paths:

* :class:`Line` through p0 with unit tangent t and left normal n = (-t_y, t_x):
  s = (p - p0) . t, d = (p - p0) . n (linear: zero Hessian).
* :class:`Circle` of centre c and radius R, travelled counter-clockwise from the angle
  ``start``: with w = p - c, rho = |w|, theta = atan2(w_y, w_x),
  s = R wrap(theta - start) (wrap to [-pi, pi)), d = R - rho (positive inside);
  grad rho = w / rho, Hess rho = (I - w w^T / rho^2) / rho,
  grad theta = (-w_y, w_x) / rho^2,
  Hess theta = [[2 w_x w_y, w_y^2 - w_x^2], [w_y^2 - w_x^2, -2 w_x w_y]] / rho^4.
* :class:`Polyline` through points P_0..P_m: the coordinates of the line of the nearest
  segment, s offset by the length of the segments before it (the first and last segments
  extend beyond the ends). Each piece is linear, so the Hessian is zero; J jumps where the
  nearest segment changes (at the bisectors of the corners).

Controlling d = 0 (one motor, ``names=("d",)``) keeps the tip on the path while s moves as
the coupling dictates; with two motors (s, d) both are controlled.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from passivearm.errors import ConfigError, ModelError, NonFiniteError, UnknownNameError
from passivearm.kernels.planar import planar_tip
from passivearm.model.base import CoordinateSet
from passivearm.model.planar import PlanarArm

_NAMES = ("s", "d")


def _point(name, v):
    a = np.asarray(v, dtype=float).reshape(-1)
    if a.shape != (2,):
        raise ConfigError(f"path {name} must be a point (x, y) in m, got {v!r}")
    if not np.all(np.isfinite(a)):
        raise NonFiniteError(f"path {name} is not finite: {a.tolist()}")
    return a


class Path(ABC):
    """A planar path: :meth:`local` gives (s, d), their gradients (2, 2) and Hessians
    (2, 2, 2) at a point p (2,), m."""

    @abstractmethod
    def local(self, p: np.ndarray):
        """(s, d), gradients (2, 2) and Hessians (2, 2, 2) of the path coordinates at p."""


@dataclass(frozen=True)
class Line(Path):
    """The straight line through ``start`` towards ``end`` (points in m, distinct)."""

    start: Sequence[float]
    end: Sequence[float]
    _t: np.ndarray = field(init=False, repr=False, compare=False)  # unit tangent (2,)
    _n: np.ndarray = field(init=False, repr=False, compare=False)  # unit normal (2,)

    def __post_init__(self):
        a, b = _point("start", self.start), _point("end", self.end)
        L = float(np.hypot(*(b - a)))
        if not L > 0:
            raise ConfigError("line start and end coincide; give two distinct points")
        object.__setattr__(self, "start", a)
        object.__setattr__(self, "end", b)
        t = (b - a) / L
        object.__setattr__(self, "_t", t)
        object.__setattr__(self, "_n", np.array([-t[1], t[0]]))

    def local(self, p):
        w = p - self.start
        grad = np.array([self._t, self._n])
        return np.array([w @ self._t, w @ self._n]), grad, np.zeros((2, 2, 2))


@dataclass(frozen=True)
class Circle(Path):
    """The circle of ``centre`` (m) and ``radius`` (m), counter-clockwise from the angle
    ``start`` (rad) where s = 0."""

    centre: Sequence[float]
    radius: float
    start: float = 0.0

    def __post_init__(self):
        object.__setattr__(self, "centre", _point("centre", self.centre))
        if not (self.radius > 0 and np.isfinite(self.radius)):
            raise ConfigError(f"circle radius must be positive, got {self.radius}")

    def local(self, p):
        w = p - self.centre
        rho2 = float(w @ w)
        if rho2 < 1e-24:
            raise ModelError("the tip is at the circle's centre, where s is undefined; "
                             "choose a path that avoids its centre")
        rho = math.sqrt(rho2)
        th = math.atan2(w[1], w[0])
        u = (th - self.start + math.pi) % (2 * math.pi) - math.pi
        R = self.radius
        g_rho = w / rho
        g_th = np.array([-w[1], w[0]]) / rho2
        H_rho = (np.eye(2) - np.outer(w, w) / rho2) / rho
        xy, dd = w[0] * w[1], w[1] ** 2 - w[0] ** 2
        H_th = np.array([[2 * xy, dd], [dd, -2 * xy]]) / rho2**2
        return (np.array([R * u, R - rho]), np.array([R * g_th, -g_rho]),
                np.array([R * H_th, -H_rho]))


@dataclass(frozen=True)
class Polyline(Path):
    """The polyline through ``points`` ((m, 2), m >= 2, consecutive points distinct)."""

    points: Sequence[Sequence[float]]
    _t: np.ndarray = field(init=False, repr=False, compare=False)  # (m - 1, 2) unit tangents
    _L: np.ndarray = field(init=False, repr=False, compare=False)  # (m - 1,) lengths, m
    _s0: np.ndarray = field(init=False, repr=False, compare=False)  # (m - 1,) start arc, m

    def __post_init__(self):
        P = np.asarray(self.points, dtype=float)
        if P.ndim != 2 or P.shape[1] != 2 or P.shape[0] < 2:
            raise ConfigError(f"a polyline needs at least two points (x, y), got shape "
                              f"{P.shape}")
        if not np.all(np.isfinite(P)):
            raise NonFiniteError("polyline points are not finite")
        seg = np.diff(P, axis=0)
        L = np.hypot(seg[:, 0], seg[:, 1])
        if np.any(L <= 0):
            raise ConfigError("consecutive polyline points coincide; remove the repeats")
        object.__setattr__(self, "points", P)
        object.__setattr__(self, "_t", seg / L[:, None])
        object.__setattr__(self, "_L", L)
        object.__setattr__(self, "_s0", np.concatenate([[0.0], np.cumsum(L)[:-1]]))

    @property
    def length(self) -> float:
        """Total length, m."""
        return float(self._L.sum())

    def segment(self, p) -> int:
        """Index of the segment nearest p."""
        P, t, L = self.points, self._t, self._L
        w = p - P[:-1]
        u = np.einsum("ij,ij->i", w, t)
        lo = np.where(np.arange(len(L)) == 0, -np.inf, 0.0)
        hi = np.where(np.arange(len(L)) == len(L) - 1, np.inf, L)
        uc = np.clip(u, lo, hi)
        near = P[:-1] + uc[:, None] * t
        return int(np.argmin(np.hypot(*(p - near).T)))

    def local(self, p):
        k = self.segment(p)
        t = self._t[k]
        n = np.array([-t[1], t[0]])
        w = p - self.points[k]
        return (np.array([self._s0[k] + w @ t, w @ n]), np.array([t, n]),
                np.zeros((2, 2, 2)))


class PathCoordinates(CoordinateSet):
    """Path coordinates (s, d) of a planar arm's tip along ``path`` (module doc).

    Parameters
    ----------
    arm : a :class:`~passivearm.model.PlanarArm`.
    path : :class:`Line`, :class:`Circle` or :class:`Polyline`.
    names : which components, in order: ``("s", "d")`` (default), ``("d",)`` to control the
        normal distance alone with one motor, ``("s",)``, ``("d", "s")``.

    ``evaluate(q, qd)`` returns p (k,) m, J (k, n) m/rad and Jdot qd (k,) m/s^2.
    """

    arm: PlanarArm

    def __init__(self, arm, path: Path, *, names: Sequence[str] = _NAMES):
        if not isinstance(arm, PlanarArm):
            raise ModelError(f"path coordinates need a planar arm, got {arm!r}")
        if not isinstance(path, Path):
            raise ConfigError(f"path must be a Line, Circle or Polyline, got {path!r}")
        names = (names,) if isinstance(names, str) else tuple(names)
        bad = [nm for nm in names if nm not in _NAMES]
        if bad or not names or len(set(names)) != len(names):
            raise UnknownNameError(
                f"path coordinates are 's' and 'd' (each at most once), got {list(names)}")
        self.arm = arm
        self.path = path
        self.names = names
        self._rows = np.array([_NAMES.index(nm) for nm in names])
        n = arm.n
        self._tip = (np.empty(2), np.empty((2, n)), np.empty(2))

    def evaluate(self, q, qd):
        """(p (k,), J (k, n), Jdot qd (k,)) at (q rad, qd rad/s); module doc."""
        q, qd = self.arm.check_state(q, qd)
        pos, Jp, ap = self._tip
        planar_tip(self.arm.params, q, qd, pos, Jp, ap)
        val, grad, hess = self.path.local(pos.copy())
        v = Jp @ qd
        rows = self._rows
        J = grad[rows] @ Jp
        a = grad[rows] @ ap + np.einsum("i,kij,j->k", v, hess[rows], v)
        return val[rows].copy(), J, a

    def subset(self, names):
        """The components ``names`` of the same path as a new set."""
        return PathCoordinates(self.arm, self.path, names=names)

    def __repr__(self):
        return f"PathCoordinates({self.path!r}, names={list(self.names)})"
