"""goto for URDF and MJCF arms (passivearm.motion.chain_goto): goals, IK within the ranges, the
brake plan run on MuJoCo and judged against its own arrays, refusals before moving, saving,
the CLI. The arms are example-robot-data's (skipped outside CI when absent)."""

import json
import os
import warnings

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    InputError,
    PlanningError,
    UnknownNameError,
    UnreachableError,
)
from passivearm.model.robots import robot_path  # noqa: E402

try:
    UR5 = robot_path("ur_description/urdf/ur5_robot.urdf")
    UR3 = robot_path("ur_description/urdf/ur3_robot.urdf")
except ConfigError:
    if os.environ.get("CI"):
        raise
    pytest.skip("example-robot-data is not installed: pip install -e '.[test]'",
                allow_module_level=True)

from passivearm.cli import main  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.motion import goto  # noqa: E402
from passivearm.motion.chain_goto import ChainOptions, plan_chain_goto  # noqa: E402
from passivearm.motion.chain_ik import parse_goal, rotation_log, rpy_matrix, solve_ik  # noqa: E402
from passivearm.motion.chain_run import ChainGotoRun  # noqa: E402

HOME = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0])


@pytest.fixture(scope="module")
def ur5():
    return load_urdf(UR5, passive=["wrist_1_joint"], brakes=["wrist_1_joint"])


def tool_on_mujoco(arm, q):
    """(position (3,), rotation (3, 3)) of tool0 from MuJoCo's import of the file: an engine
    independent of the Pinocchio model the planner and the metrics use."""
    twin = arm.to_mujoco()
    fm = twin.frame_motion(["tool0"], q, np.zeros(arm.n))[0]
    return fm.position, fm.rotation


def check_run_from_arrays(arm, run, goal_pos, goal_rot=None):
    """What an "achieved" must mean, recomputed from the recorded arrays."""
    res = run.result
    lo, hi = arm.joint_limits.T
    assert np.all(res.q >= lo) and np.all(res.q <= hi)          # every joint in range, always
    assert np.all(np.abs(res.tau) <= arm.actuation.torque_limit_array * (1 + 1e-12))
    assert res.meta["max_passive_motor_force"] == 0.0           # no motor torque on it
    assert res.meta["joint_limits_engaged"] == []
    assert np.abs(res.qd[-1]).max() < 1e-3                      # at rest
    p, R = tool_on_mujoco(arm, res.q[-1])
    assert np.linalg.norm(p - goal_pos) < 1e-4                  # 0.1 mm (the brief: 1 mm)
    if goal_rot is not None:
        assert np.linalg.norm(rotation_log(goal_rot @ R.T)) < 1e-3
    # the passive joint moved only while released
    j = arm.actuation.passive[0]
    lk = res.locked[:, j]
    still = lk[1:] & lk[:-1]
    assert np.abs(np.diff(res.q[:, j]))[still].max(initial=0.0) < 1e-9


# -- goals and IK --------------------------------------------------------------------------------
def test_goal_grammar(ur5):
    g = parse_goal(ur5, "tool0 0.4 0.1 0.5")
    assert g.kind == "position" and g.frame == "tool0" and np.allclose(g.position, [0.4, 0.1, 0.5])
    g = parse_goal(ur5, ["tool0", "0.4", "0.1", "0.5", "3.14159", "0", "0.3"])
    assert g.kind == "pose" and np.allclose(g.rotation, rpy_matrix([3.14159, 0, 0.3]))
    assert parse_goal(ur5, ("tool0", (0.4, 0.1, 0.5), (0, 0, 0))).kind == "pose"
    g = parse_goal(ur5, "joints " + " ".join(map(str, HOME)))
    assert g.kind == "joints" and np.allclose(g.q, HOME)
    assert parse_goal(ur5, HOME).kind == "joints"
    with pytest.raises(InputError, match="takes 3 values"):
        parse_goal(ur5, "tool0 0.4 0.1")
    with pytest.raises(InputError, match="not all numbers"):
        parse_goal(ur5, "tool0 0.4 x 0.1")
    with pytest.raises(UnknownNameError, match="unknown frame"):
        parse_goal(ur5, "hand 0.4 0.1 0.5")
    with pytest.raises(InputError, match="6 joints"):
        parse_goal(ur5, "joints 0 0 0")
    with pytest.raises(ConfigError, match="outside the range"):
        parse_goal(ur5, "joints 0 0 4 0 0 0")


def test_a_goal_without_its_values_is_refused():
    """A ChainGoal built by hand carries its kind's values (what parse_goal gives it)."""
    from passivearm.motion.chain_ik import ChainGoal

    for kind, missing in (("joints", "q"), ("position", "position"),
                          ("pose", "position and rotation")):
        with pytest.raises(InputError, match=f"'{kind}' ChainGoal needs {missing} "):
            ChainGoal(kind, "tool0")
    with pytest.raises(InputError, match="needs rotation "):
        ChainGoal("pose", "tool0", np.zeros(3))
    assert ChainGoal("joints", q=np.zeros(6)).describe().startswith("joints 0")


def test_rotation_log_inverts_rpy():
    for rpy in ([0.1, -0.2, 0.3], [3.1, 0.0, 0.0], [0.0, 0.0, 0.0], [np.pi, 0.0, 0.0]):
        R = rpy_matrix(rpy)
        w = rotation_log(R)
        th = np.linalg.norm(w)
        K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]]) / max(th, 1e-300)
        E = np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K
        assert np.allclose(E, R, atol=1e-9)


def test_ik_keeps_braked_joints_and_ranges(ur5):
    goal = parse_goal(ur5, "tool0 0.4 0.2 0.3")
    q = solve_ik(ur5, goal, HOME, free=ur5.actuation.active, margin=0.02)
    assert q[3] == HOME[3]
    lo, hi = ur5.joint_limits.T
    assert np.all(q >= lo + 0.02) and np.all(q <= hi - 0.02)
    assert np.linalg.norm(tool_on_mujoco(ur5, q)[0] - goal.position) < 1e-6
    with pytest.raises(UnreachableError, match="not reachable"):
        solve_ik(ur5, parse_goal(ur5, "tool0 3 0 0"), HOME)


# -- runs on MuJoCo --------------------------------------------------------------------------------
def test_position_goal_with_the_motors_alone(ur5):
    run = goto(ur5, "tool0 0.4 0.2 0.3", q0=HOME)
    assert isinstance(run, ChainGotoRun)
    assert [s.kind for s in run.plan.segments] == ["lock"]
    assert run.metrics["success"] and run.result.status.achieved
    assert run.metrics["brake_cycles"] == 0
    check_run_from_arrays(ur5, run, np.array([0.4, 0.2, 0.3]))


def test_pose_goal_releases_the_failed_joint(ur5):
    rpy = (np.pi, 0.0, 0.0)
    goal = ("tool0", (0.4, 0.25, 0.35), rpy)
    plan = plan_chain_goto(ur5, HOME, goal)
    kinds = [s.kind for s in plan.segments]
    assert "couple" in kinds and kinds[-1] == "lock"
    # the coupling phase was verified by a predicted run before anything moved
    assert any(c.get("stage", "").startswith("couple") and c["ok"] for c in plan.checks)
    run = goto(ur5, goal, q0=HOME)
    assert run.metrics["success"], run.metrics
    assert run.metrics["brake_cycles"] >= 1
    res = run.result
    assert abs(res.q[-1, 3] - HOME[3]) > 0.05          # the failed joint was moved
    assert {p.kind for p in run.executed} >= {"couple", "lock"}
    check_run_from_arrays(ur5, run, np.array([0.4, 0.25, 0.35]), rpy_matrix(rpy))


def test_metrics_are_the_arrays_verdict(ur5):
    """A goal whose last lock cannot reach it inside its settling time reads as missed: the
    verdict follows the arrays, not the plan."""
    opt = ChainOptions(settle_max=0.2, replans=0, omega=1.0)
    run = goto(ur5, "tool0 0.4 0.2 0.3", q0=HOME, options=opt)
    p, _ = tool_on_mujoco(ur5, run.result.q[-1])
    err = float(np.linalg.norm(p - [0.4, 0.2, 0.3]))
    assert run.metrics["tool_error"] == pytest.approx(err, abs=1e-9)
    assert run.metrics["success"] == (err <= opt.tol_pos and run.metrics["max_speed"] <= 1e-3)
    assert run.result.status.achieved == run.metrics["success"]


def test_refusals_before_moving(ur5):
    elbow = load_urdf(UR3, passive=["elbow_joint"], brakes=["elbow_joint"])
    q0 = np.array([0.3, -1.2, 1.4, -1.8, -1.57, 0.2])
    with pytest.raises(PlanningError, match="cannot be controlled"):
        plan_chain_goto(elbow, q0, "tool0 0.2 0.15 0.25 3.14159 0 0")
    with pytest.raises(UnreachableError):
        plan_chain_goto(ur5, HOME, "tool0 2 0 0")
    free = load_urdf(UR5, passive=["wrist_1_joint"])
    with pytest.raises(ActuationError, match="no brake"):
        plan_chain_goto(free, HOME, "tool0 0.4 0.2 0.3")
    with pytest.raises(ConfigError, match="outside the range"):
        plan_chain_goto(ur5, HOME + [0, 0, 5.0, 0, 0, 0], "tool0 0.4 0.2 0.3")


def test_mjcf_arm(ur5):
    from passivearm.model.mjcf import load_mjcf

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        arm = load_mjcf(UR5, passive=["wrist_2_joint"], brakes=["wrist_2_joint"])
    q0 = np.array([0.2, -1.4, 1.5, -1.7, -1.57, 0.3])
    run = goto(arm, "wrist_3_link 0.4 0.2 0.3", q0=q0)
    assert run.metrics["success"]
    assert np.all(run.result.q >= arm.joint_limits[:, 0])
    assert np.all(run.result.q <= arm.joint_limits[:, 1])


def test_save_and_read(ur5, tmp_path):
    run = goto(ur5, "tool0 0.4 0.2 0.3", q0=HOME)
    back = ChainGotoRun.from_npz(run.to_npz(tmp_path / "g.npz"))
    assert np.array_equal(back.result.q, run.result.q)
    assert back.plan.goal.as_dict() == run.plan.goal.as_dict()
    assert [s.as_dict() for s in back.plan.segments] == [s.as_dict() for s in run.plan.segments]
    assert back.metrics == json.loads(json.dumps(run.metrics))
    csv = ChainGotoRun.from_csv(run.to_csv(tmp_path / "g.csv"))
    assert np.allclose(csv.result.q, run.result.q, atol=1e-9)
    assert csv.plan.q_goal.tolist() == run.plan.q_goal.tolist()


# -- the command line ------------------------------------------------------------------------------
def test_cli_model_goto(tmp_path, capsys):
    out = tmp_path / "g"
    q0 = [str(v) for v in HOME]
    rc = main(["goto", "--model", str(UR5), "--passive", "wrist_1_joint", "--q0", *q0,
               "--goal", "tool0", "0.4", "0.2", "0.3", "--out", str(out)])
    assert rc == 0, capsys.readouterr()
    for name in ("goto.csv", "goto.npz", "summary.json", "goto_viewer.html"):
        assert (out / name).is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["metrics"]["success"] and summary["goal"]["frame"] == "tool0"
    assert "reached" in capsys.readouterr().out
    # refused before moving: exit 2, one line, the output directory not created
    bad = tmp_path / "bad"
    rc = main(["goto", "--model", str(UR5), "--passive", "wrist_1_joint", "--q0", *q0,
               "--goal", "tool0", "3", "0", "0", "--out", str(bad)])
    assert rc == 2 and not bad.exists()
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "not reachable" in err[0]
    assert main(["goto", "--model", str(UR5), "--goal", "tool0", "0.4", "0.2", "0.3"]) == 2
    assert main(["goto", "--goal", "tool0", "0.4", "0.2", "0.3"]) == 2


def test_velocity_limit_is_the_files_at_most(ur5):
    """The stated velocity limit: ChainOptions.vmax, capped at the file's slowest joint
    (UR5: 3.15 rad/s); every joint of the run stays below it."""
    from passivearm.motion.chain_goto import effective_options, file_velocity_limits

    assert file_velocity_limits(ur5).tolist() == [3.15, 3.15, 3.15, 3.2, 3.2, 3.2]
    assert effective_options(ur5, ChainOptions(vmax=10.0)).vmax == 3.15
    opt = ChainOptions(vmax=0.5)
    run = goto(ur5, "tool0 0.4 0.2 0.3", q0=HOME, options=opt)
    assert run.metrics["success"]
    assert np.abs(run.result.qd).max() <= 0.5 * 1.02  # the quintic's bound, tracked


def test_model_error_is_corrected_from_the_state_reached(ur5):
    """The plant has 5 % more mass than the model (built-in engine: the MuJoCo twin of a
    perturbed URDF arm is not perturbed): the coupling ends off the failed joint's goal
    value, the last lock cannot make up for it, and correcting couplings planned from the
    state reached bring the tool to the pose."""
    from passivearm.model.perturb import perturb

    plant = perturb(ur5, {"mass": 1.05})
    goal = ("tool0", (0.4, 0.25, 0.35), (np.pi, 0.0, 0.0))
    run = goto(ur5, goal, q0=HOME, plant=plant, engine="builtin")
    m = run.metrics
    assert m["success"], m
    assert m["replans"] >= 1 and m["brake_cycles"] >= 2
    assert [p.kind for p in run.executed].count("couple") >= 2
    p = plant.frame_motion(["tool0"], run.result.q[-1], np.zeros(6))[0].position
    assert np.linalg.norm(p - [0.4, 0.25, 0.35]) < 1e-4


def test_two_failed_joints_one_released_at_a_time():
    arm = load_urdf(UR5, passive=["wrist_1_joint", "wrist_3_joint"],
                    brakes=["wrist_1_joint", "wrist_3_joint"])
    run = goto(arm, "joints 0.1 -1.5 1.5 -1.4 -1.57 0.3", q0=HOME)
    assert [(s.kind, s.joint) for s in run.plan.segments] == [
        ("couple", 3), ("couple", 5), ("lock", -1)]
    assert run.metrics["success"] and run.metrics["brake_cycles"] == 2
    res = run.result
    assert np.abs(res.q[-1] - [0.1, -1.5, 1.5, -1.4, -1.57, 0.3]).max() < 1e-4
    # never both released at once
    assert not np.any(~res.locked[:, 3] & ~res.locked[:, 5])
    assert res.meta["max_passive_motor_force"] == 0.0
