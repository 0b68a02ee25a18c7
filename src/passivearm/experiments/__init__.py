"""The paper's experiments (docs/method.md section 6), each a registered function.

``EXPERIMENTS`` maps a name to a function ``f(*, quick=False, **params) ->
ExperimentResult``; ``passivearm reproduce`` runs them all and writes the report. The
modules in :data:`EXPERIMENT_MODULES` register themselves on import (see
:mod:`passivearm.experiments.registry` for how to add one); a listed module that is not
shipped is skipped.
"""

from __future__ import annotations

import importlib

from passivearm.experiments.registry import (
    EXPERIMENTS,
    ExperimentResult,
    get_experiment,
    register_experiment,
)

#: modules that register experiments on import, in no particular order (``order`` sorts)
EXPERIMENT_MODULES = (
    "passivearm.experiments.paper",     # Figs 4-7
    "passivearm.experiments.hardware",  # Fig. 4 on a hardware-like arm, robustness
    "passivearm.experiments.motion",    # brake point-to-point and switching (motion layer)
)


def load_experiment_modules() -> None:
    """Import every module of :data:`EXPERIMENT_MODULES` that exists (idempotent)."""
    for name in EXPERIMENT_MODULES:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and (e.name == name or name.startswith(e.name + ".")):
                continue  # not shipped in this build
            raise


load_experiment_modules()

__all__ = ["EXPERIMENTS", "EXPERIMENT_MODULES", "ExperimentResult", "get_experiment",
           "load_experiment_modules", "register_experiment"]
