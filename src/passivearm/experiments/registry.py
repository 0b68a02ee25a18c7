"""The experiment registry and the one result type of every experiment.

An experiment is a plain function ``f(*, quick=False, **params) -> ExperimentResult`` that
simulates or computes and never plots. It is registered under a short name with
:func:`register_experiment`; ``passivearm reproduce`` runs every registered experiment in
``order`` and hands each result to the report layer (:mod:`passivearm.report`), which draws
it with the plotter registered for the result's ``kind``.

How another module adds an experiment (for example the motion layer's brake point-to-point
example)::

    # src/passivearm/experiments/motion.py
    from passivearm.experiments.registry import ExperimentResult, register_experiment

    @register_experiment("ptp_brake", order=60)
    def ptp_brake(*, quick: bool = False) -> ExperimentResult:
        ...
        return ExperimentResult(name="ptp_brake", caption="...", kind="timeseries",
                                runs={"ptp": result}, metrics={"ptp": {...}})

and the module is listed in :data:`passivearm.experiments.EXPERIMENT_MODULES` (it already
lists ``passivearm.experiments.motion``; a module that does not exist yet is skipped). The
``kind`` picks the figure: ``"step"``, ``"tracking"``, ``"stick"``, ``"singularity_map"`` or
the generic ``"timeseries"`` (every logged coordinate, the torque and the brake states of
every run); a module may add its own with
:func:`passivearm.report.figures.register_plotter`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from passivearm.errors import ConfigError, UnknownNameError
from passivearm.sim.result import SimResult


@dataclass
class ExperimentResult:
    """What one experiment produced (docs/design.md principle 7: one result type per kind of
    output).

    Attributes
    ----------
    name : registry name (e.g. ``"fig4a"``).
    caption : one paragraph naming the paper's figure it reproduces.
    kind : which report plotter draws it (module doc).
    runs : name -> :class:`~passivearm.sim.SimResult`, each written to ``<name>_<run>.csv``.
    metrics : run name -> {metric name: value}; values are floats (SI units, named in
        :data:`passivearm.experiments.metrics.METRIC_UNITS`) or short strings.
    params : the parameters the experiment was run with (JSON-serialisable).
    data : other arrays the plotter needs (e.g. singularity maps, stick-diagram frames).
    paper : what the paper reports, run name -> {metric name: value}, for the report table.
    notes : sentences the report prints under the figure.
    figures : figure name -> written file paths; filled by the report layer, not by the
        experiment.
    """

    name: str
    caption: str
    kind: str
    runs: dict[str, SimResult] = field(default_factory=dict)
    metrics: dict[str, dict[str, Any]] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    paper: dict[str, dict[str, Any]] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    figures: dict[str, list[Path]] = field(default_factory=dict)


#: name -> experiment function, in the order ``reproduce`` runs them
EXPERIMENTS: dict[str, Callable[..., ExperimentResult]] = {}
_ORDER: dict[str, int] = {}


def register_experiment(name: str, *, order: int = 100):
    """Decorator: add ``f(*, quick=False, **params) -> ExperimentResult`` to
    :data:`EXPERIMENTS` under ``name`` (run in ascending ``order``, then by name)."""
    if not (isinstance(name, str) and name.isidentifier()):
        raise ConfigError(f"experiment name {name!r} must be an identifier such as 'fig4a'")

    def deco(func):
        if name in EXPERIMENTS and EXPERIMENTS[name] is not func:
            raise ConfigError(f"experiment {name!r} is registered twice; choose another name")
        _ORDER[name] = int(order)
        EXPERIMENTS[name] = func
        items = sorted(EXPERIMENTS.items(), key=lambda kv: (_ORDER[kv[0]], kv[0]))
        EXPERIMENTS.clear()
        EXPERIMENTS.update(items)
        func.experiment_name = name
        return func

    return deco


def get_experiment(name: str) -> Callable[..., ExperimentResult]:
    """The registered experiment ``name``; :class:`UnknownNameError` if none."""
    try:
        return EXPERIMENTS[name]
    except KeyError:
        raise UnknownNameError(
            f"unknown experiment {name!r}; registered: {', '.join(EXPERIMENTS)}") from None
