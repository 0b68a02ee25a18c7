"""Running a controller on hardware (docs/hardware.md).

==================  =========================================================================
``loop``            :class:`ControlLoop`: the simulator's control period on a clock, fail-safe
``devices``         the :class:`Motor`, :class:`Encoder` and :class:`Brake` protocols, the
                    zero-torque encoder of a passive joint, virtual and digital-output brakes
``ak``              the AK-series MIT-mode protocol and :class:`AKMotor`
``can``             the CAN transport on python-can (the ``hardware`` extra)
``rig``             :func:`run_hardware`: a controller on CAN motors, stopping safely; the
                    run is a :class:`~passivearm.sim.SimResult`
``twin``            :class:`DigitalTwin`: simulated AK motors on a bus, moving an arm
``compare``         :func:`compare_runs`: a hardware run against the simulation of it
==================  =========================================================================

python-can is imported only when a bus is opened, so this package imports without it.
"""

from passivearm.hardware.ak import AK_MODELS, AKModel, AKMotor, ak_model, pack_command, unpack_reply
from passivearm.hardware.compare import RunComparison, compare_runs
from passivearm.hardware.devices import (
    Brake,
    DigitalOutputBrake,
    Encoder,
    Motor,
    MotorState,
    VirtualBrake,
    ZeroTorqueEncoder,
)
from passivearm.hardware.loop import ControlLoop, LoopStats, StepperController, simulated_io
from passivearm.hardware.rig import (
    HardwareConfig,
    HardwareRig,
    JointDevice,
    MotorLost,
    SafetyStop,
    run_hardware,
)
from passivearm.hardware.twin import DigitalTwin

__all__ = ["AK_MODELS", "AKModel", "AKMotor", "Brake", "ControlLoop", "DigitalOutputBrake",
           "DigitalTwin", "Encoder", "HardwareConfig", "HardwareRig", "JointDevice",
           "LoopStats", "Motor", "MotorLost", "MotorState", "RunComparison", "SafetyStop",
           "StepperController", "VirtualBrake", "ZeroTorqueEncoder", "ak_model",
           "compare_runs", "pack_command", "run_hardware", "simulated_io", "unpack_reply"]
