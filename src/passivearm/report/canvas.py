"""Figures without pyplot: plain :class:`matplotlib.figure.Figure` objects.

passivearm never calls ``matplotlib.use`` and never imports pyplot to draw, so importing it
leaves the user's backend alone, and figures render headless (``Figure.savefig`` uses Agg
for PNG). This module imports nothing of passivearm.
"""

from __future__ import annotations


def subplots(nrows: int = 1, ncols: int = 1, **kwargs):
    """(Figure, axes) like ``pyplot.subplots`` but without pyplot: a
    :class:`matplotlib.figure.Figure` that no backend or display manages (no
    ``matplotlib.use`` anywhere; :meth:`Figure.savefig` renders with Agg for PNG). ``figsize``,
    ``dpi`` and ``layout`` go to the Figure, the rest to :meth:`Figure.subplots`."""
    from matplotlib.figure import Figure

    fig_kw = {k: kwargs.pop(k) for k in ("figsize", "dpi", "layout") if k in kwargs}
    fig = Figure(**fig_kw)
    return fig, fig.subplots(nrows, ncols, **kwargs)
