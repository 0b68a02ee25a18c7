"""advise searches the tool's position + orientation (pose) sets first, verifies them by the
same closed-loop runs, ranks them above position + joint sets when they hold and says what it
chose: on the shipped 6-joint arm (its pose sets singular at the docs' posture: said so) and on
a UR5 of example-robot-data (a pose set holds, and an independent MuJoCo run of it holds the
tool's position and orientation)."""

import math
import os

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

import passivearm as pa  # noqa: E402
from passivearm.analysis.advise import advise, candidate_sets  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import ConfigError  # noqa: E402
from passivearm.model.frames import rpy  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402

UR5_Q0 = np.array([0.3, -1.0, 1.8, -0.3, -1.57, 0.0])


def _ur5(failed):
    from passivearm.model.robots import robot_path

    try:
        return pa.load_urdf(robot_path("ur_description/urdf/ur5_robot.urdf"), passive=[failed])
    except ConfigError:
        if os.environ.get("CI"):
            raise
        pytest.skip("example-robot-data is not installed: pip install -e '.[test]'")


def test_pose_sets_are_the_first_candidates_with_the_orientation_the_motors_allow():
    arm = pa.load_urdf(path("spatial6_failed.urdf"))  # j5 failed: r = 5
    q0 = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])
    cands = candidate_sets(arm, q0)
    poses = [c for c in cands if c[1] == "pose"]
    assert cands[:3] == poses and len(poses) == 3  # position + 2 of rx, ry, rz
    for names, _, frame, _ in poses:
        assert frame == "tool_tip" and names[:3] == ("tool_tip.x", "tool_tip.y", "tool_tip.z")
        assert len({n.rpartition(".")[2] for n in names[3:]} & {"rx", "ry", "rz"}) == 2


def test_shipped_arm_says_no_pose_set_holds_where_they_are_singular():
    arm = pa.load_urdf(path("spatial6_failed.urdf"))
    q0 = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])
    adv = advise(arm, q0=q0, horizon=0.3, shortlist=4, verify=1, verify_horizon=0.3)
    poses = [c for c in adv.candidates if c.kind == "pose"]
    assert len(poses) == 3 and all(c.tier == 2 and c.verified is None for c in poses)
    assert adv.best.kind != "pose"
    assert "no position + orientation set was feasible enough to verify" in adv.why


def test_ur5_pose_set_is_verified_ranked_first_and_holds_in_an_independent_run():
    arm = _ur5("wrist_1_joint")
    adv = advise(arm, q0=UR5_Q0, frame="tool0", horizon=0.3, shortlist=4, verify=1,
                 verify_horizon=0.5)
    best = adv.best
    assert best.kind == "pose" and best.task and adv.holds
    assert best.controlled[:3] == ("tool0.x", "tool0.y", "tool0.z")
    assert adv.why.startswith("chose the tool's position and orientation (")
    held = [c for c in adv.candidates if c.verified is not None and c.verified.achieved]
    assert any(c.kind != "pose" and c.task for c in held)  # ranked above a position set
    assert adv.candidates.index(best) == 0
    # what the advice says, checked by a loop of our own on MuJoCo, 1 s (twice the
    # verification's horizon), tool rotation read back from the engine's frame
    cs = arm.coordinates(list(best.controlled), about=UR5_Q0)
    y0 = cs.value(UR5_Q0)
    res = simulate_mujoco(arm, pa.CouplingController(arm, cs, reference=pa.Step(y0)),
                          q0=UR5_Q0, duration=1.0, substeps=2)
    assert res.achieved, res.status.summary()
    R0 = rpy(arm.frame_motion(["tool0"], UR5_Q0, np.zeros(6))[0].rotation)
    for q in res.q[::100]:
        fm = arm.frame_motion(["tool0"], q, np.zeros(6))[0]
        for nm in best.controlled[3:]:
            i = "xyz".index(nm[-1])
            assert abs(math.remainder(rpy(fm.rotation)[i] - R0[i], 2 * math.pi)) < 1e-3
    assert np.ptp(res.q[:, 3]) > 0.01  # the failed wrist moves; the tool's pose is held


def test_a_pose_set_near_the_pitch_singularity_is_singular_and_says_why():
    """The UR5 with wrist 1 turned by -pi/2: its tool's pitch is +90 deg (checked first)."""
    arm = _ur5("wrist_3_joint")
    q0 = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, 0.0])
    pitch = rpy(arm.frame_motion(["tool0"], q0, np.zeros(6))[0].rotation)[1]
    assert abs(abs(pitch) - np.pi / 2) < np.radians(5.0)
    adv = advise(arm, q0=q0, frame="tool0", horizon=0.2, shortlist=2, verify=0)
    poses = [c for c in adv.candidates if c.kind == "pose"]
    assert poses and all(c.min_measure == 0.0 and c.tier == 2 for c in poses)
    assert all("roll-pitch-yaw singularity" in c.reason for c in poses)

