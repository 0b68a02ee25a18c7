"""Simulation: forward dynamics with brakes, RK4, the sample-and-hold loop and its result."""

from passivearm.sim.dynamics import brake_impact, forward_dynamics, rk4_step
from passivearm.sim.engine import Engine, EngineBase
from passivearm.sim.result import SimResult
from passivearm.sim.simulate import BrakeEvent, FunctionController, Sensor, Simulator, simulate

__all__ = ["BrakeEvent", "Engine", "EngineBase", "FunctionController", "Sensor", "SimResult",
           "Simulator",
           "brake_impact", "forward_dynamics", "rk4_step", "simulate"]
