"""Operational coordinates beyond an arm's own: value, Jacobian and Jdot qd of named components.

Task coordinates built on an arm live here (paths: :mod:`passivearm.coords.path`); the
coordinates an arm defines itself live with it in the model layer
(:class:`~passivearm.model.planar_coords.PlanarCoordinates`,
:class:`~passivearm.model.frames.FrameCoordinates`), built by ``arm.coordinates(names)``.
"""
