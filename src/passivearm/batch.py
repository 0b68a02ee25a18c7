"""Batched evaluation (the measure, the law and closed-loop rollouts over arrays): moved to
:mod:`passivearm.analysis.batch`; this name stays importable."""

from passivearm.analysis.batch import (
    LawBatch,
    PlanarPlan,
    RolloutBatch,
    _coords,  # noqa: F401
    _locked_mask,  # noqa: F401
    law_batch,
    measure_batch,
    measure_grid_planar,
    planar_plan,
    rollout_batch,
    workspace,
)

__all__ = ["LawBatch", "PlanarPlan", "RolloutBatch", "law_batch", "measure_batch",
           "measure_grid_planar", "planar_plan", "rollout_batch", "workspace"]
