"""Regularised Coulomb friction, the one compiled copy of the formula of
:mod:`passivearm.model.friction`::

    f(qd) = F tanh(qd / v)     (v > 0),     F sgn(qd)     (v = 0)
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)


@njit(cache=True, _nrt=False, inline="always")
def coulomb_friction_scalar(qd, coulomb, velocity):
    """F tanh(qd / v) of one joint (N m); the bare F sgn(qd) for v = 0."""
    if velocity > 0.0:
        return coulomb * math.tanh(qd / velocity)
    return coulomb * (1.0 if qd > 0.0 else (-1.0 if qd < 0.0 else 0.0))
