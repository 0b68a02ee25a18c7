"""Simulation: forward dynamics with brakes, RK4, the sample-and-hold loop and its result."""

from passivearm.sim.dynamics import brake_impact, forward_dynamics, rk4_step
from passivearm.sim.effects import (
    Actuator,
    Brake,
    Disturbance,
    Effects,
    Friction,
    Sensor,
    friction_torque,
)
from passivearm.sim.engine import Engine, EngineBase
from passivearm.sim.loop import BrakeEvent, FunctionController
from passivearm.sim.result import SimResult
from passivearm.sim.simulate import simulate
from passivearm.sim.simulator import Simulator

__all__ = ["Actuator", "Brake", "BrakeEvent", "Disturbance", "Effects", "Engine", "EngineBase",
           "Friction", "FunctionController", "Sensor", "SimResult", "Simulator",
           "brake_impact", "forward_dynamics", "friction_torque", "rk4_step", "simulate"]
