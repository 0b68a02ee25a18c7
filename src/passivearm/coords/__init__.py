"""Operational coordinates: value, Jacobian and Jdot qd of named components.

Task coordinates built on an arm live here (:mod:`passivearm.coords.path`); the coordinates an
arm defines itself live with it in the model layer (:mod:`passivearm.model.planar_coords`,
:mod:`passivearm.model.frames`) and are re-exported by :mod:`passivearm.coords.planar` and
:mod:`passivearm.coords.frames`.
"""

from passivearm.coords.planar import PlanarCoordinates

__all__ = ["PlanarCoordinates"]
