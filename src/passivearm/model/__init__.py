"""Arms: the :class:`Arm` interface, the closed-form planar family and the paper's arm."""

from passivearm.model.base import Actuation, Arm, CoordinateSet
from passivearm.model.planar import PlanarArm, paper_arm

__all__ = ["Actuation", "Arm", "CoordinateSet", "PlanarArm", "paper_arm"]
