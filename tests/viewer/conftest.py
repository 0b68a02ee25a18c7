"""Runs shared by the viewer tests: a planar run with a brake event and the spatial arm's."""

import numpy as np
import pytest

from passivearm import BrakeEvent, CouplingController, Step, paper_arm, simulate


@pytest.fixture(scope="session")
def planar_run():
    """The paper's arm: the tip steps from (0.4, 0) to y = 0.05 m; psi's brake
    engages at 0.35 s (the rest of the run is the locked arm under the same law)."""
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05], initial=[0.0]))
    return simulate(arm, ctrl, q0=q0, duration=0.6,
                    brake_schedule=[BrakeEvent(0.35, "psi", True)])


@pytest.fixture(scope="session")
def spatial_run():
    """The 6-joint spatial arm with its failed (passive, free) wrist joint j5, on MuJoCo:
    the hand's x, y, z and joints j4, j6 step while j5 swings under gravity."""
    pytest.importorskip("mujoco")
    from passivearm.data.models import path
    from passivearm.model.mjcf import load_mjcf
    from passivearm.sim.mujoco_engine import simulate_mujoco

    names = ["hand.x", "hand.y", "hand.z", "j4", "j6"]
    arm = load_mjcf(path("spatial6_failed.xml"))
    q0 = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])
    y0 = arm.coordinates(names).value(q0)
    ctrl = CouplingController(arm, names, reference=Step(y0 + [0.03, -0.02, 0.04, 0, 0]))
    return simulate_mujoco(arm, ctrl, q0=q0, duration=0.8, log=names)
