"""Real arms as shipped in the PyPI package example-robot-data (in the test extra): a UR5
whose wrist-1 motor failed, advised and run on MuJoCo within the file's torque limits.
Skipped outside CI when the package is absent; in CI (CI=true) its absence is a failure."""

import os

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.errors import ConfigError  # noqa: E402
from passivearm.model.robots import robot_path  # noqa: E402

try:
    UR5 = robot_path("ur_description/urdf/ur5_robot.urdf")
except ConfigError:
    if os.environ.get("CI"):
        raise
    pytest.skip("example-robot-data is not installed: pip install -e '.[test]'",
                allow_module_level=True)

from passivearm.analysis.advise import advise  # noqa: E402
from passivearm.control import CouplingController, Step  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402

Q0 = np.array([0.3, -1.0, 1.8, -0.3, -1.57, 0.0])


def test_ur5_with_a_failed_wrist_holds_its_tool_within_the_file_limits_on_mujoco():
    arm = load_urdf(UR5, passive=["wrist_1_joint"])
    assert arm.actuation.torque_limit == (150.0, 150.0, 150.0, 28.0, 28.0)  # the file's
    adv = advise(arm, q0=Q0, frame="tool0", horizon=0.5, shortlist=4, verify_horizon=1.0)
    pick = next(c for c in adv.candidates
                if c.tier == 0 and {"tool0.x", "tool0.y", "tool0.z"} <= set(c.controlled))
    assert pick.zd.kind != "divergent" and pick.torque_ratio < 1.0
    y0 = arm.coordinates(list(pick.controlled)).value(Q0)
    target = y0 + np.r_[0.02, np.zeros(len(y0) - 1)]
    res = simulate_mujoco(arm, CouplingController(arm, pick.controlled,
                                                  reference=Step(target)),
                          q0=Q0, duration=2.0, substeps=2)
    assert res.achieved, res.status.summary()
    assert np.abs(res.p[-1, :3] - target[:3]).max() < 1e-3
    assert np.all(np.abs(res.tau) <= arm.actuation.torque_limit_array)
    assert np.ptp(res.q[:, 3]) > 0.1  # the failed wrist swings; the tool stays put
    assert res.meta["max_passive_motor_force"] == 0.0
