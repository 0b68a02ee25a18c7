"""Optimal control of arms with passive joints (docs/optimal.md): minimum-time trajectory
optimisation over a sequence of brake modes (:mod:`passivearm.optimal.modes`) and its
closed-loop execution (:mod:`passivearm.optimal.track`). CasADi (the ``codegen`` extra) is
imported where the optimiser runs, so importing this package needs none."""

from passivearm.optimal.modes import (
    ModeOptions,
    ModeTrajectory,
    PhaseModel,
    WarmStart,
    dense,
    line_warm,
    optimise_modes,
    warm_from_run,
)
from passivearm.optimal.track import ModeTracker, TrackMemory

__all__ = ["ModeOptions", "ModeTracker", "ModeTrajectory", "PhaseModel", "TrackMemory",
           "WarmStart", "dense", "line_warm", "optimise_modes", "warm_from_run"]
