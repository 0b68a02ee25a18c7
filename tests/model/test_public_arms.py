"""Real arms as shipped in the PyPI package example-robot-data (in the test extra): a UR5
whose wrist-1 motor failed, advised and run on MuJoCo within the file's torque limits; a UR3
whose failed elbow falls into its stop (not achieved).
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


def test_ur3_elbow_driven_into_its_stop_is_not_achieved_and_the_arrays_agree():
    """A UR3 whose elbow failed, its other motors holding their angles: the elbow falls into
    its stop at pi (a collision on the real arm). Tracking recovers, but the run is NOT
    achieved; holding the tool's position instead keeps every joint off its stops."""
    arm = load_urdf(robot_path("ur_description/urdf/ur3_robot.urdf"), passive=["elbow_joint"])
    L = arm.joint_limits
    act = [arm.joint_names[i] for i in arm.actuation.active]
    runs = {}
    for names in (act, ["tool0.x", "tool0.y", "tool0.z", "wrist_2_joint", "wrist_3_joint"]):
        y0 = arm.coordinates(names).value(Q0)
        runs[names[0]] = simulate_mujoco(
            arm, CouplingController(arm, names, reference=Step(y0)), q0=Q0, duration=1.0,
            substeps=2)
    for res in runs.values():
        touched = np.any((res.q <= L[:, 0] + 1e-6) | (res.q >= L[:, 1] - 1e-6))
        assert res.achieved is (not touched)  # the verdict is true to the arrays
    joints = runs[act[0]]
    assert joints.status.status == "joint_limit"
    ev = next(e for e in joints.events if e.kind == "joint_limit")
    assert ev.detail["joint"] == "elbow_joint" and ev.detail["passive"]
    assert ev.detail["side"] == "upper" and ev.detail["speed"] > 1.0
    assert joints.q[:, 2].max() >= np.pi - 1e-6
    assert runs["tool0.x"].achieved, runs["tool0.x"].status.summary()
