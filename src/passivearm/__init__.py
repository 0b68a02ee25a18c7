"""passivearm: control and simulation of robot arms with passive joints.

The Arai-Tachi method: write the dynamics in operational coordinates, choose as many
controlled coordinates as there are motors, and use the dynamic coupling to give them any
acceleration (``../METHOD.md``-style notation throughout; see the README).
"""

from passivearm.control import (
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
    ModelError,
    ModelFileError,
    NonFiniteError,
    PassiveArmError,
    UnknownNameError,
    UnreachableError,
)
from passivearm.model import Arm, PlanarArm, paper_arm
from passivearm.sim import BrakeEvent, SimResult, Simulator, simulate

__version__ = "0.1.0"

__all__ = [
    "ActuationError", "Arm", "BrakeEvent", "ConfigError", "CouplingController",
    "DynamicSingularityError", "ModelError", "ModelFileError", "NonFiniteError", "PIDGains",
    "PassiveArmError", "PlanarArm", "Ramp", "SimResult", "Simulator", "SingularityPolicy",
    "Step", "UnknownNameError", "UnreachableError", "coupling_law", "paper_arm", "simulate",
]
