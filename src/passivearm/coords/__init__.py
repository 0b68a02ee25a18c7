"""Operational coordinates: value, Jacobian and Jdot qd of named components."""

from passivearm.coords.planar import PlanarCoordinates

__all__ = ["PlanarCoordinates"]
