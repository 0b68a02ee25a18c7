"""Control: the coupling law (eq 8, stacked form), the PID outer loop (eq 9), references and
the controllers built from them; LQR and TVLQR on the symbolic model's linearisation
(:mod:`passivearm.control.lqr`, CasADi needed when one is built)."""

from passivearm.control.coupling import (
    CouplingController,
    joint_space_controller,
    locked_controller,
)
from passivearm.control.interface import (
    BrakeCommander,
    Controller,
    ControllerStep,
    ControlOutput,
    Period,
    Stepper,
    control_period,
)
from passivearm.control.law import (
    LawOutput,
    SingularityPolicy,
    coupling_law,
    coupling_law_explicit,
    singularity_measure,
)
from passivearm.control.lqr import LQR, TVLQR, LQRMemory
from passivearm.control.pid import PIDGains, PIDMemory, pid_acceleration
from passivearm.control.reference import ConstantVelocity, Ramp, Samples, Step, Trapezoid

__all__ = [
    "BrakeCommander", "ControlOutput", "Controller", "ControllerStep", "Period", "Stepper",
    "control_period",
    "ConstantVelocity", "CouplingController", "LQR", "LQRMemory", "LawOutput", "PIDGains",
    "PIDMemory", "Ramp", "TVLQR",
    "Samples", "SingularityPolicy", "Step", "Trapezoid", "coupling_law", "coupling_law_explicit",
    "joint_space_controller", "locked_controller", "pid_acceleration", "singularity_measure",
]
