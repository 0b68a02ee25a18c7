"""Analysis tools: dynamic-singularity maps (:mod:`passivearm.analysis.singularity`)."""

from passivearm.analysis.singularity import (
    SingularityMap,
    closed_form_paper,
    measure_grid,
    workspace_map,
)

__all__ = ["SingularityMap", "closed_form_paper", "measure_grid", "workspace_map"]
