"""passivearm: control and simulation of robot arms with passive joints.

The Arai-Tachi method: write the dynamics in operational coordinates, choose as many
controlled coordinates as there are motors, and use the dynamic coupling to give them any
acceleration (docs/method.md notation throughout; see the README).
"""

import importlib

from passivearm._version import __version__  # noqa: F401  (the package version)
from passivearm.control import (
    Controller,
    ControlOutput,
    CouplingController,
    PIDGains,
    Ramp,
    SingularityPolicy,
    Step,
    coupling_law,
)
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    MissingDependencyError,
    ModelError,
    ModelFileError,
    NonFiniteError,
    PassiveArmError,
    UnknownNameError,
    UnreachableError,
)
from passivearm.model import Arm, PlanarArm, paper_arm
from passivearm.model.loading import load
from passivearm.sim import BrakeEvent, Engine, SimResult, Simulator, simulate
from passivearm.sim.result import set_animator


def _animate(result, path, **options):
    """SimResult.animate's implementation: the viewer's, imported on first use (the package
    root wires the layers together; sim never imports the viewer above it)."""
    from passivearm.report.animate import animate

    return animate(result, path, **options)


set_animator(_animate)


__all__ = [
    "ActuationError", "Arm", "BrakeEvent", "ConfigError", "ControlOutput", "Controller",
    "CouplingController", "DynamicSingularityError", "Engine", "MissingDependencyError",
    "ModelError", "ModelFileError", "NonFiniteError", "PIDGains", "PassiveArmError",
    "PlanarArm", "Ramp", "SimResult", "Simulator", "SingularityPolicy", "Step",
    "UnknownNameError", "UnreachableError", "coupling_law", "load", "paper_arm", "simulate",
]


#: names loaded on first use, so that ``import passivearm`` needs neither Pinocchio nor MuJoCo
_LAZY = {"load_urdf": "passivearm.model.urdf", "load_mjcf": "passivearm.model.mjcf",
         "UrdfArm": "passivearm.model.urdf", "MjcfArm": "passivearm.model.mjcf",
         "simulate_mujoco": "passivearm.sim.mujoco_engine"}


def __getattr__(name):
    """``passivearm.load_urdf``, ``load_mjcf``, ``UrdfArm``, ``MjcfArm``, ``simulate_mujoco``:
    imported from their modules (which import Pinocchio or MuJoCo) when first asked for."""
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'passivearm' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
