"""Coulomb friction as the models write it: regularised, so that noise on a resting joint's
velocity does not become a full friction torque.

    f_i(qd_i) = F_i tanh(qd_i / v_i)          (N m, or N for slide joints)

with F_i the Coulomb level (URDF ``<dynamics friction>``, MJCF ``frictionloss``) and v_i the
velocity threshold (``friction_velocity``, rad/s or m/s; default
:data:`DEFAULT_FRICTION_VELOCITY` = 0.01 rad/s): below about v_i the torque fades linearly
to 0 (slope F_i / v_i), above 3 v_i it is within 0.5 % of F_i sgn(qd_i). v_i = 0 gives the
bare F_i sgn(qd_i). This is the term in b(q, qd) of URDF and MJCF arms, so the controller's
friction compensation and the built-in plant use this one formula (the closed-form planar
arms' ``coulomb_velocity`` is the same tanh). MuJoCo's own plant simulates ``frictionloss``
as a dry-friction constraint (it holds a resting joint); a stick-slip plant model is
:mod:`passivearm.sim.effects` where available, which may call :func:`coulomb_friction` for
its smoothed form.

A velocity-noise level sigma on a resting joint gives a compensation of about
F_i sigma / v_i instead of F_i: with the default, 1e-6 rad/s of noise gives 1e-4 F_i.
"""

from __future__ import annotations

import numpy as np

from passivearm.errors import ModelError, NonFiniteError, UnknownNameError

#: default velocity threshold of the regularised Coulomb friction, rad/s (m/s)
DEFAULT_FRICTION_VELOCITY = 1e-2


def coulomb_friction(qd, coulomb, velocity) -> np.ndarray:
    """F tanh(qd / v) (module doc), elementwise; v = 0 gives F sgn(qd). Arrays (n,), N m."""
    qd = np.asarray(qd, float)
    v = np.broadcast_to(np.asarray(velocity, float), qd.shape)
    F = np.asarray(coulomb, float)
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.where(v > 0, np.tanh(qd / np.where(v > 0, v, 1.0)), np.sign(qd))
    return F * s


def friction_velocity_array(value, n: int, joint_names, label: str) -> np.ndarray:
    """(n,) velocity thresholds from None (the default), a scalar, (n,) or a mapping."""
    names = list(joint_names)
    out = np.full(n, DEFAULT_FRICTION_VELOCITY)
    if isinstance(value, dict):
        for jn, v in value.items():
            if jn not in names:
                raise UnknownNameError(f"friction_velocity: unknown joint {jn!r} in {label}; "
                                       f"joints are {names}")
            out[names.index(jn)] = float(v)
    elif value is not None:
        out = np.array(np.broadcast_to(np.asarray(value, dtype=float), (n,)))
    if not np.all(np.isfinite(out)):
        raise NonFiniteError(f"friction_velocity must be finite, got {out.tolist()} ({label})")
    if np.any(out < 0):
        raise ModelError(f"friction_velocity must be >= 0 rad/s, got {out.tolist()} ({label})")
    out.flags.writeable = False
    return out
