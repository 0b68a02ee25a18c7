"""Operational coordinates of planar arms (docs/method.md section 2).

Each component is encoded as (kind, index) so that one compiled kernel, ``planar_coords``,
evaluates any combination:

=========  =====================  ==========================================  =========
kind       name                   value                                       unit
=========  =====================  ==========================================  =========
TIP_X      ``"x"``                tip x = sum_a l_a cos theta_a               m
TIP_Y      ``"y"``                tip y = sum_a l_a sin theta_a               m
RADIUS     ``"r"``                r = |p_tip| (distance from joint 1)         m
BEARING    ``"theta"``            atan2(y, x) (tip bearing about joint 1)     rad
JOINT      a joint name           q_i                                         rad
LINK       ``"linkK.angle"``      theta_K = q_1 + ... + q_K (K 1-based)       rad
=========  =====================  ==========================================  =========

For the polar pair, with p the tip, pd = J qd and a = Jdot qd:
r_dd(qdd=0) = (pd.pd + p.a)/r - (p.pd)^2/r^3 and
theta_dd(qdd=0) = (p x a)/r^2 - 2 (p x pd)(p.pd)/r^4.
"""

from __future__ import annotations

import math
import re

import numpy as np
from numba import njit

import passivearm._kernel_cache  # noqa: F401  (must precede the kernels)
from passivearm.errors import ModelError, UnknownNameError
from passivearm.model.base import CoordinateSet
from passivearm.model.planar import planar_tip_sc_n, planar_trig

TIP_X, TIP_Y, RADIUS, BEARING, JOINT, LINK = range(6)
_LINK_RE = re.compile(r"^link(\d+)\.angle$")


@njit(cache=True, _nrt=False, inline="always")
def planar_coords(P, kinds, idx, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """Fill p (k,), J (k, n) and a = Jdot qd (k,) for the coordinates (kinds, idx) (k,).

    tip_p (2,), tip_J (2, n), tip_a (2,) are scratch for the tip kinematics.
    """
    planar_trig(q, tip_J[0], tip_J[1])
    planar_coords_sc(P, kinds, idx, tip_J[0], tip_J[1], q, qd, p, J, a, tip_p, tip_J, tip_a)


@njit(cache=True, _nrt=False, inline="always")
def planar_coords_sc(P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """:func:`planar_coords` given s, c (n,) = sin, cos of the absolute link angles
    (:func:`~passivearm.model.planar.planar_trig`); they may be the rows of tip_J."""
    planar_coords_sc_n(q.shape[0], P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a)


@njit(cache=True, _nrt=False, inline="always")
def planar_coords_sc_n(n, P, kinds, idx, s, c, q, qd, p, J, a, tip_p, tip_J, tip_a):
    """:func:`planar_coords_sc` with n given (a compile-time constant in the specialised
    callers, see passivearm.model.planar)."""
    planar_tip_sc_n(n, P, s, c, qd, tip_p, tip_J, tip_a)
    px = tip_p[0]
    py = tip_p[1]
    vx = 0.0
    vy = 0.0
    for i in range(n):
        vx += tip_J[0, i] * qd[i]
        vy += tip_J[1, i] * qd[i]
    for r in range(kinds.shape[0]):
        kind = kinds[r]
        if kind == 0 or kind == 1:
            p[r] = tip_p[kind]
            a[r] = tip_a[kind]
            for i in range(n):
                J[r, i] = tip_J[kind, i]
        elif kind == 2:
            rr = math.sqrt(px * px + py * py)
            pv = px * vx + py * vy
            p[r] = rr
            a[r] = (vx * vx + vy * vy + px * tip_a[0] + py * tip_a[1]) / rr - pv * pv / rr**3
            for i in range(n):
                J[r, i] = (px * tip_J[0, i] + py * tip_J[1, i]) / rr
        elif kind == 3:
            r2 = px * px + py * py
            pv = px * vx + py * vy
            cr = px * vy - py * vx
            p[r] = math.atan2(py, px)
            a[r] = (px * tip_a[1] - py * tip_a[0]) / r2 - 2.0 * cr * pv / (r2 * r2)
            for i in range(n):
                J[r, i] = (px * tip_J[1, i] - py * tip_J[0, i]) / r2
        elif kind == 4:
            j = idx[r]
            p[r] = q[j]
            a[r] = 0.0
            for i in range(n):
                J[r, i] = 0.0
            J[r, j] = 1.0
        else:
            k = idx[r]
            th = 0.0
            for i in range(n):
                if i <= k:
                    th += q[i]
                    J[r, i] = 1.0
                else:
                    J[r, i] = 0.0
            p[r] = th
            a[r] = 0.0


def parse_planar_name(arm, name: str) -> tuple[int, int]:
    """(kind, index) of a coordinate name on ``arm``; :class:`UnknownNameError` if unknown."""
    fixed = {"x": TIP_X, "y": TIP_Y, "r": RADIUS, "theta": BEARING}
    if name in arm.joint_names:
        return JOINT, arm.joint_names.index(name)
    if name in fixed:
        return fixed[name], 0
    m = _LINK_RE.match(name) if isinstance(name, str) else None
    if m and 1 <= int(m.group(1)) <= arm.n:
        return LINK, int(m.group(1)) - 1
    raise UnknownNameError(
        f"unknown coordinate {name!r}; planar arms have 'x', 'y', 'r', 'theta', joint angles "
        f"{list(arm.joint_names)} and 'link1.angle'..'link{arm.n}.angle'")


class PlanarCoordinates(CoordinateSet):
    """A set of named operational coordinates of a :class:`~passivearm.model.PlanarArm`."""

    def __init__(self, arm, names):
        if isinstance(names, str):
            names = [names]
        names = tuple(names)
        if not names:
            raise ModelError("at least one coordinate name is needed")
        if len(set(names)) != len(names):
            raise ModelError(f"coordinate names repeat: {list(names)}")
        codes = [parse_planar_name(arm, nm) for nm in names]
        self.arm = arm
        self.names = names
        self.kinds = np.array([c[0] for c in codes], dtype=np.int64)
        self.idx = np.array([c[1] for c in codes], dtype=np.int64)
        self._scratch = (np.empty(2), np.empty((2, arm.n)), np.empty(2))

    def evaluate(self, q, qd):
        """(p (k,), J (k, n), Jdot qd (k,)) at (q, qd); units per component (module doc)."""
        q, qd = self.arm.check_state(q, qd)
        k, n = len(self.names), self.arm.n
        p, J, a = np.empty(k), np.empty((k, n)), np.empty(k)
        planar_coords(self.arm.params, self.kinds, self.idx, q, qd, p, J, a, *self._scratch)
        return p, J, a

    def __repr__(self):
        return f"PlanarCoordinates({list(self.names)})"
