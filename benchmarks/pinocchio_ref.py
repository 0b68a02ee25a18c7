"""Pinocchio's Python API computing the same quantities for the paper's arm (shipped URDF).

Per control step: ``crba`` (M), ``nonLinearEffects`` (b), ``forwardKinematics(q, v, 0)`` +
``updateFramePlacement`` + ``computeFrameJacobian`` + ``getFrameClassicalAcceleration``
(tip position, J, Jdot qd), then rotor inertia and viscous friction (URDF has no rotor tag),
then eq (9) and the stacked law in numpy, as a user of Pinocchio would write it.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from benchmarks.reference_numpy import NumpyController
from passivearm.data.models import __file__ as _models_init


def urdf_path() -> str:
    import os

    return os.path.join(os.path.dirname(_models_init), "arai_tachi.urdf")


class PinocchioPaperArm:
    #: the links' length, m (the URDF's; the measure's row scale, reference_numpy.row_scale)
    L = 0.3

    def __init__(self):
        self.model = pin.buildModelFromUrdf(urdf_path())
        self.data = self.model.createData()
        self.fid = self.model.getFrameId("tip")
        self.armature = np.array([0.24, 0.0])
        self.damping = np.array([2.2, 0.0])
        self.rf = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        self.a0 = np.zeros(self.model.nv)

    @staticmethod
    def pin_q(q):
        return np.array([np.cos(q[0]), np.sin(q[0]), np.cos(q[1]), np.sin(q[1])])

    def quantities(self, q, qd):
        """(M, b, tip position, J (3, 2), Jdot qd (3,)): Pinocchio's own calls only."""
        m, d = self.model, self.data
        pq = self.pin_q(q)
        M = pin.crba(m, d, pq)
        b = pin.nonLinearEffects(m, d, pq, qd)
        pin.forwardKinematics(m, d, pq, qd, self.a0)
        pin.updateFramePlacement(m, d, self.fid)
        J = pin.computeFrameJacobian(m, d, pq, self.fid, self.rf)
        acc = pin.getFrameClassicalAcceleration(m, d, self.fid, self.rf)
        return M, b, d.oMf[self.fid].translation, J, acc.linear


class PinocchioController(NumpyController):
    """eq (9) + stacked law (the numpy reference's) on Pinocchio's quantities, with the rotor
    inertia and viscous friction the URDF has no tag for (controlled tip y or x)."""

    def terms(self, q, qd):
        M, b, p, J, a = self.arm.quantities(q, qd)
        return M + np.diag(self.arm.armature), b + self.arm.damping * qd, p, J, a
