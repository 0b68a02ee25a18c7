"""The identified URDF arm: realised standard parameters written into Pinocchio inertias
(docs/method.md section 13)."""

from __future__ import annotations

import copy

import numpy as np

from passivearm.errors import ModelError


def urdf_from_standard(arm, pi, names):
    """A copy of the URDF arm ``arm`` with the standard parameters pi (named ``names``:
    10 per body, then armature, damping, friction per joint). :class:`ModelError` if a body's
    parameters are not physical (mass <= 0 or an inertia not positive semi-definite)."""
    import pinocchio as pin

    d = dict(zip(names, map(float, pi), strict=True))
    model = pin.Model(arm._model)
    keys = ("m", "mcx", "mcy", "mcz", "Ixx", "Ixy", "Iyy", "Ixz", "Iyz", "Izz")
    for jn in arm.joint_names:
        v = np.array([d[f"{k}[{jn}]"] for k in keys])
        I = pin.Inertia.FromDynamicParameters(v)
        if not (I.mass > 0 and np.all(np.linalg.eigvalsh(I.inertia) >= -1e-12)):
            raise ModelError(f"the identified body of joint {jn!r} is not physical (mass "
                             f"{I.mass:.3g}, inertia eigenvalues "
                             f"{np.linalg.eigvalsh(I.inertia).round(6).tolist()}); excite "
                             "the arm more or give a prior closer to it")
        model.inertias[model.getJointId(jn)] = I

    def per(blk, base):
        return np.array([max(d.get(f"{blk}[{jn}]", b), 0.0) for jn, b in zip(
            arm.joint_names, base, strict=True)])

    new = copy.copy(arm)
    new.__init__(model, source=arm.source, joint_names=arm.joint_names,
                 nq_per_joint=[2 if u else 1 for u in arm._unbounded],
                 armature=per("J", arm.armature), damping=per("D", arm.damping),
                 friction=per("F", arm.friction), actuation=arm.actuation)
    new.file_torque_limit = arm.file_torque_limit
    new.joint_kinds = arm.joint_kinds
    new._text = getattr(arm, "_text", None)
    return new
