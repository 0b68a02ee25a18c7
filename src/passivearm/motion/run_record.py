"""The record of a point-to-point run: :class:`PTPRun` (trajectory, plan, executed schedule,
metrics; the save vocabulary of docs/design.md) and :func:`executed_schedule`. Shared by the
planar runs (:mod:`passivearm.motion.run`) and the model-file arms' runs
(:mod:`passivearm.motion.chain_run`), which :mod:`passivearm.motion.run` dispatches to.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from passivearm.errors import ConfigError
from passivearm.motion.ptp import Phase, PTPPlan
from passivearm.sim.result import SimResult, atomic_write, read_npz, read_run_csv
from passivearm.sim.saving import pack, unpack


class RunPlan(Protocol):
    """What a run record uses of its plan: a :class:`~passivearm.motion.ptp.PTPPlan` (planar
    arms) or a :class:`~passivearm.motion.chain_goto.ChainPlan` (model-file arms)."""

    @property
    def goal(self) -> Any: ...  # (2,) m (PTPPlan) or a ChainGoal (ChainPlan)

    @property
    def q_start(self) -> np.ndarray: ...

    @property
    def q_goal(self) -> np.ndarray: ...

    @property
    def schedule(self) -> tuple[Phase, ...]: ...

    def as_dict(self) -> dict: ...


@dataclass
class PTPRun:
    """A simulated point-to-point motion (module doc)."""

    result: SimResult
    plan: RunPlan
    executed: tuple[Phase, ...]
    metrics: dict = field(default_factory=dict)

    # -- the save vocabulary (docs/design.md, "Saving") -----------------------------------
    def _state(self) -> tuple[str, dict]:
        skeleton, arrays = pack({"plan": self.plan.as_dict(),
                                 "executed": [p.as_dict() for p in self.executed],
                                 "metrics": self.metrics}, "ptp")
        return skeleton, arrays

    def to_npz(self, path) -> Path:
        """Write the run (atomically) and return the path: the trajectory as
        :meth:`SimResult.to_npz` writes it (so ``SimResult.from_npz`` reads it too) and
        the plan, executed schedule and metrics in the member ``ptp``."""
        skeleton, arrays = self._state()
        data = {**self.result.npz_arrays(), **arrays, "ptp": np.array(skeleton)}
        atomic_write(path, lambda f: np.savez(f, **data), mode="wb")
        return Path(path)

    @classmethod
    def from_npz(cls, path) -> PTPRun:
        """Read a run written by :meth:`to_npz`: the same trajectory, plan (references
        rebuilt exactly), executed schedule and metrics; the controller's final memory is
        not saved. :class:`~passivearm.errors.ConfigError` (one line) for another file."""
        d = read_npz(path, "PTPRun.to_npz", "point-to-point run")
        if "ptp" not in d:
            raise ConfigError(f"{path} holds no point-to-point plan (no 'ptp' member); write "
                              "it with PTPRun.to_npz, or read the trajectory with "
                              "SimResult.from_npz")
        return cls._from(SimResult.from_arrays(d, path), unpack(str(d["ptp"]), d))

    def to_csv(self, path) -> Path:
        """Write the trajectory table (:meth:`SimResult.to_csv`: units from the joint types)
        with the plan, executed schedule and metrics in the comment row's JSON (key
        ``ptp``); returns the path. :meth:`from_csv` reads it."""
        skeleton, arrays = self._state()
        if arrays:
            raise ConfigError("the run's metrics hold arrays; write it with to_npz")
        return self.result._write_csv(path, extra={"ptp": json.loads(skeleton)})

    @classmethod
    def from_csv(cls, path) -> PTPRun:
        """Read a run written by :meth:`to_csv` (the trajectory to the CSV's 10 digits)."""
        info, _ = read_run_csv(path)
        if "ptp" not in info:
            raise ConfigError(f"{path} holds no point-to-point plan; write it with "
                              "PTPRun.to_csv, or read the trajectory with SimResult.from_csv")
        return cls._from(SimResult.from_csv(path), unpack(json.dumps(info["ptp"]), {}))

    @classmethod
    def _from(cls, result: SimResult, state: dict) -> PTPRun:
        return cls(result, PTPPlan.from_dict(state["plan"]),
                   tuple(Phase.from_dict(p) for p in state["executed"]), state["metrics"])

    def summary(self) -> dict:
        """JSON-ready summary: goal, start, metrics, nominal and executed schedules."""
        return {"goal": self.plan.goal.tolist(), "q_start": self.plan.q_start.tolist(),
                "q_goal": self.plan.q_goal.tolist(), "metrics": self.metrics,
                "planned_schedule": [p.as_dict() for p in self.plan.schedule],
                "executed_schedule": [p.as_dict() for p in self.executed]}


def executed_schedule(events, t_end) -> tuple[Phase, ...]:
    """:class:`Phase` list from the executor's event record ((t, kind, controlled, locked,
    reference), ...) of :class:`~passivearm.motion.ptp.PTPMemory`."""
    out = []
    for i, (t, kind, ctrl, lk, ref) in enumerate(events):
        t1 = events[i + 1][0] if i + 1 < len(events) else t_end
        out.append(Phase(float(t), float(t1), tuple(lk), tuple(ctrl), ref, kind))
    return tuple(out)
