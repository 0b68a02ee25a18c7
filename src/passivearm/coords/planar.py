"""Operational coordinates of planar arms: defined in :mod:`passivearm.model.planar_coords`
(next to the arm that builds them, :meth:`PlanarArm.coordinates`), re-exported here. The
kernel is :func:`passivearm.kernels.planar.planar_coords`."""

from passivearm.model.planar_coords import (
    _LINK_RE,  # noqa: F401
    BEARING,
    JOINT,
    LINK,
    RADIUS,
    TIP_X,
    TIP_Y,
    PlanarCoordinates,
    parse_planar_name,
    planar_coords,
    planar_coords_sc,
    planar_coords_sc_n,
)

__all__ = ["BEARING", "JOINT", "LINK", "RADIUS", "TIP_X", "TIP_Y", "PlanarCoordinates",
           "parse_planar_name", "planar_coords", "planar_coords_sc", "planar_coords_sc_n"]
