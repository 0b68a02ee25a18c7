"""Robustness benchmark: sweeps of seeded, perturbed rollouts of every controller, run in
chunks on a Dask cluster, stored on disk, reported as CSV/JSON and HTML
(docs/robustness.md).

>>> from passivearm.robustness import SweepSpec, run_sweep
>>> res = run_sweep(SweepSpec.build(["coupling_y"], ["torque_noise"], quick=True),
...                 out="robust-out", workers=2)
>>> res.scores["coupling_y"]
"""

from passivearm.robustness.chunks import ChunkSpec, run_chunk
from passivearm.robustness.spec import (
    CONTROLLERS,
    PERTURBATIONS,
    Criteria,
    Effects,
    SweepSpec,
)


def run_sweep(spec, **kwargs):
    """Run a sweep (see :func:`passivearm.robustness.run.run_sweep`; needs the ``robust``
    extra)."""
    from passivearm.robustness.run import run_sweep as f

    return f(spec, **kwargs)


__all__ = ["CONTROLLERS", "PERTURBATIONS", "ChunkSpec", "Criteria", "Effects", "SweepSpec",
           "run_chunk", "run_sweep"]
