"""Operational coordinates of planar arms (docs/method.md section 2).

Each component is encoded as (kind, index) so that one compiled kernel,
:func:`passivearm.kernels.planar.planar_coords`, evaluates any combination:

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

import re
from typing import TYPE_CHECKING

import numpy as np

from passivearm.errors import ModelError, UnknownNameError
from passivearm.kernels.planar import (
    BEARING,
    JOINT,
    LINK,
    RADIUS,
    TIP_X,
    TIP_Y,
    planar_coords,
)
from passivearm.model.base import CoordinateSet

if TYPE_CHECKING:  # the arm that builds these coordinates (PlanarArm.coordinates)
    from passivearm.model.planar import PlanarArm

_LINK_RE = re.compile(r"^link(\d+)\.angle$")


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

    arm: PlanarArm

    def __init__(self, arm: PlanarArm, names):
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
