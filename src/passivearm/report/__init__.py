"""Plots and the HTML report of the experiments (the only layer that imports matplotlib).

- :mod:`passivearm.report.figures`: one plotter per result kind (:data:`PLOTTERS`,
  :func:`register_plotter`, :func:`figures_for`);
- :mod:`passivearm.report.output`: figures as PNG + SVG, runs as CSV, maps as CSV + NPZ,
  ``summary.json``, all written atomically;
- :mod:`passivearm.report.html`: the self-contained ``report.html``;
- :mod:`passivearm.report.animate`: a run as a GIF or MP4 (``SimResult.animate``,
  ``passivearm animate``), drawn from :class:`passivearm.viewer.drawing.RunDrawing`.

Importing this package does not import matplotlib; the figure functions do.
"""

from passivearm.report.html import render_report, write_report
from passivearm.report.output import save_figure, summary_dict, write_experiment, write_summary

__all__ = ["render_report", "save_figure", "summary_dict", "write_experiment", "write_report",
           "write_summary"]
