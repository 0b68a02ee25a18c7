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

import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from passivearm.errors import ConfigError, UnknownNameError
from passivearm.experiments.metrics import METRIC_UNITS
from passivearm.safetext import check_name, check_names, csv_row
from passivearm.sim.result import SimResult, atomic_write, read_npz
from passivearm.sim.saving import pack, prefixed, unpack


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

    @property
    def heading(self) -> str:
        """The caption's head, the report's heading: the caption up to its first colon
        outside parentheses, without a parenthesised remark that holds a colon of its own
        (so the heading never cuts one open), if that is at most 80 characters; else
        :attr:`name`."""
        depth, kept, group = 0, [], []
        for ch in self.caption:
            if depth:
                group.append(ch)
                depth += (ch == "(") - (ch == ")")
                if depth == 0 and ":" not in "".join(group):
                    kept.extend(group)  # "(a)" stays, "(the model: ...)" goes
                continue
            if ch == "(":
                depth, group = 1, [ch]
            elif ch == ":":
                head = re.sub(r"\s+([,.;])", r"\1", " ".join("".join(kept).split()))
                return head if 0 < len(head) <= 80 else self.name
            else:
                kept.append(ch)
        return self.name

    # -- the save vocabulary (docs/design.md, "Saving") -----------------------------------
    def to_npz(self, path) -> Path:
        """Write the whole result to one NPZ (atomically) and return the path: every run as
        :meth:`SimResult.npz_arrays <passivearm.sim.SimResult.npz_arrays>` under
        ``run<i>__``, the other fields as JSON with their arrays (``data``'s maps, stick
        frames...) as members (:mod:`passivearm.sim.saving`). :meth:`from_npz` reads it."""
        arrays: dict[str, Any] = {}
        for i, sim in enumerate(self.runs.values()):
            arrays.update({f"run{i}__{k}": v for k, v in sim.npz_arrays().items()})
        skeleton, tree = pack({
            "name": self.name, "caption": self.caption, "kind": self.kind,
            "runs": list(self.runs), "metrics": self.metrics, "params": self.params,
            "data": self.data, "paper": self.paper, "notes": self.notes,
            "figures": self.figures}, "experiment")
        arrays.update(tree)
        arrays["experiment"] = np.array(skeleton)
        atomic_write(path, lambda f: np.savez(f, **arrays), mode="wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path) -> ExperimentResult:
        """Read a result written by :meth:`to_npz` (the same runs, numbers and data);
        :class:`~passivearm.errors.ConfigError` (one line) for a missing, truncated or
        foreign file."""
        d = read_npz(path, "ExperimentResult.to_npz", "experiment")
        if "experiment" not in d:
            raise ConfigError(f"{path} is not a passivearm experiment file (no 'experiment' "
                              "member); write it with ExperimentResult.to_npz")
        info = unpack(str(d["experiment"]), d)
        src = f"experiment file {path}"
        check_name(info.get("name"), "experiment name", src)
        check_names(info.get("runs", ()), "run name", src)
        runs = {name: SimResult.from_arrays(prefixed(d, f"run{i}__"), path)
                for i, name in enumerate(info["runs"])}
        return cls(name=info["name"], caption=info["caption"], kind=info["kind"], runs=runs,
                   metrics=info["metrics"], params=info["params"], data=info["data"],
                   paper=info["paper"], notes=info["notes"], figures=info["figures"])

    def to_csv(self, path) -> Path:
        """Write the metrics table (atomically) and return the path: one row per run and
        metric, ``run,metric,value,unit,paper`` (units from
        :data:`passivearm.experiments.metrics.METRIC_UNITS`, the paper's value where it
        reports one). Each run's own table is its :meth:`SimResult.to_csv
        <passivearm.sim.SimResult.to_csv>`."""
        def cell(v):
            if v is None:
                return ""
            if isinstance(v, (float, np.floating)):
                return repr(float(v))
            return str(v)

        def write(f):
            f.write(csv_row(["run", "metric", "value", "unit", "paper"]))
            for run, metrics in self.metrics.items():
                for name, value in metrics.items():
                    f.write(csv_row([run, name, cell(value), METRIC_UNITS.get(name, ""),
                                     cell(self.paper.get(run, {}).get(name))]))

        atomic_write(path, write)
        return Path(path)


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
