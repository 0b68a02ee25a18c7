"""Coordinates on the frames of a model-file arm: defined in :mod:`passivearm.model.frames`
(with the :class:`FrameArm` base the URDF and MJCF arms share), re-exported here."""

from passivearm.model.frames import (
    ROW_ANGLE,
    ROW_JOINT,
    ROW_POS,
    FrameArm,
    FrameCoordinates,
    FrameKinematics,
    FrameMotion,
    model_terms_kernel,
)

__all__ = ["ROW_ANGLE", "ROW_JOINT", "ROW_POS", "FrameArm", "FrameCoordinates",
           "FrameKinematics", "FrameMotion", "model_terms_kernel"]
