"""Seeing a run: what an animation draws, and a self-contained interactive HTML viewer.

- :mod:`passivearm.viewer.drawing`: :class:`RunDrawing`, what is drawn at each instant of a
  run (link chain, joint kinds, brake states, tip trace, target), from the run and its arm;
  :func:`passivearm.report.animate.animate` (``SimResult.animate``, ``passivearm animate``)
  renders it with matplotlib, which this layer never imports;
- :mod:`passivearm.viewer.html`: :func:`write_viewer` (``passivearm view``), one HTML file
  per run with all script and data inline (three.js for spatial arms, shipped in
  ``static/``);
- :mod:`passivearm.viewer.cli`: the ``animate`` and ``view`` subcommands.

This layer reads results and arms; it never computes physics and nothing below the CLI,
report and experiment entry points imports it.
"""

from passivearm.viewer.drawing import RunDrawing, resolve_arm

__all__ = ["RunDrawing", "resolve_arm"]
