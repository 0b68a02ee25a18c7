"""Orientation coordinates <frame>.rx|ry|rz (roll-pitch-yaw of the frame's world rotation) on
URDF (Pinocchio) and MJCF (MuJoCo) arms: y against the rotation, J and Jdot qd against finite
differences, the two engines against each other, the branch about a posture, the refusal at
pitch +-90 deg, the paths that cannot take them, and the coupling controller tracking a step
of a tool's position and orientation on both engines."""

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

import passivearm as pa  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import DynamicSingularityError, UnsupportedArmError  # noqa: E402
from passivearm.model.frames import rpy  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402

RNG_SEED = 5
ROT = ["tool.rx", "tool.ry", "tool.rz"]


def _inertial(m, lx):
    return (f'<inertial><origin xyz="{lx / 2} 0.01 0"/><mass value="{m}"/>'
            f'<inertia ixx="{1e-3 * m}" iyy="{m * lx * lx / 12}" izz="{m * lx * lx / 12}" '
            'ixy="0" ixz="0" iyz="0"/></inertial>')


# axes z, y, x from the identity: the tool's R = Rz(a) Ry(b) Rx(c) R_off
URDF = f"""<robot name="zyx">
  <link name="base"/>
  <joint name="a" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-6" upper="6" effort="50" velocity="5"/></joint>
  <link name="l1">{_inertial(1.0, 0.2)}</link>
  <joint name="b" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="l2">{_inertial(0.6, 0.2)}</link>
  <joint name="c" type="revolute"><parent link="l2"/><child link="l3"/>
    <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="l3">{_inertial(0.3, 0.1)}</link>
  <joint name="mount" type="fixed"><parent link="l3"/><child link="tool"/>
    <origin xyz="0.1 0.03 -0.02" rpy="0.3 -0.2 0.5"/></joint>
  <link name="tool"/>
</robot>"""

MJCF = """
<mujoco>
  <compiler inertiafromgeom="false"/>
  <worldbody>
    <body name="l1">
      <joint name="a" axis="0 0 1"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="1e-3 0.003 0.003"/>
      <body name="l2" pos="0.2 0 0">
        <joint name="b" axis="0 1 0"/>
        <inertial pos="0.1 0 0.02" mass="0.5" diaginertia="1e-4 0.002 0.002"/>
        <body name="l3" pos="0.2 0 0">
          <joint name="c" axis="1 0 0"/>
          <inertial pos="0.05 0.01 0" mass="0.3" diaginertia="1e-4 0.001 0.001"/>
          <site name="tool" pos="0.1 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="a"/><motor joint="c"/></actuator>
</mujoco>"""


def _rz(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def _ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def _rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def _check_derivatives(cs, n, rng, tries=6, tol=1e-7):
    """J against central differences of y, Jdot qd against d/dt (J qd) at qdd = 0."""
    for _ in range(tries):
        q, qd, h = rng.uniform(-1.2, 1.2, n), rng.uniform(-2, 2, n), 1e-6
        y, J, a = cs.evaluate(q, qd)
        Jfd = np.array([(cs.value(q + h * e) - cs.value(q - h * e)) / (2 * h)
                        for e in np.eye(n)]).T
        afd = (cs.jacobian(q + h * qd) @ qd - cs.jacobian(q - h * qd) @ qd) / (2 * h)
        np.testing.assert_allclose(J, Jfd, atol=tol)
        np.testing.assert_allclose(a, afd, atol=10 * tol)


def test_rpy_is_the_urdf_convention_and_reproduces_the_rotation():
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        r, p, y = rng.uniform(-3, 3), rng.uniform(-1.5, 1.5), rng.uniform(-3, 3)
        R = _rz(y) @ _ry(p) @ _rx(r)
        np.testing.assert_allclose(rpy(R), [r, p, y], atol=1e-12)


def test_mjcf_site_orientation_is_the_joint_angles_with_exact_derivatives():
    arm = load_mjcf(MJCF, friction=0.0)
    cs = arm.coordinates(ROT)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(5):
        q, qd = rng.uniform(-1.2, 1.2, 3), rng.uniform(-2, 2, 3)
        y, J, a = cs.evaluate(q, qd)
        np.testing.assert_allclose(y, q[::-1], atol=1e-12)  # R = Rz(a) Ry(b) Rx(c)
        np.testing.assert_allclose(J, np.eye(3)[::-1], atol=1e-12)
        np.testing.assert_allclose(a, 0.0, atol=1e-12)  # y linear in q: Jdot qd = 0
    _check_derivatives(arm.coordinates(ROT + ["tool.x"]), 3, rng)


def test_urdf_orientation_matches_mujoco_and_finite_differences():
    arm = pa.load_urdf(URDF, passive=["b"])
    twin = arm.to_mujoco()
    rng = np.random.default_rng(RNG_SEED)
    names = ROT + ["tool.z"]
    for A in (arm, twin):
        _check_derivatives(A.coordinates(names), 3, rng)
    cp, cm = arm.coordinates(names), twin.coordinates(names)
    for _ in range(5):
        q, qd = rng.uniform(-1.2, 1.2, 3), rng.uniform(-2, 2, 3)
        for u, v in zip(cp.evaluate(q, qd), cm.evaluate(q, qd), strict=True):
            np.testing.assert_allclose(u, v, atol=1e-12)
        R = _rz(q[0]) @ _ry(q[1]) @ _rx(q[2]) @ _rz(0.5) @ _ry(-0.2) @ _rx(0.3)
        y = cp.value(q)[:3]
        np.testing.assert_allclose(np.cos(y - rpy(R)), 1.0, atol=1e-12)  # up to the branch


def test_shipped_urdf_orientation_on_both_engines():
    arm = pa.load_urdf(path("spatial6_failed.urdf"))
    twin = arm.to_mujoco()
    names = ["tool_tip.rx", "tool_tip.ry", "tool_tip.rz", "tool_tip.x"]
    rng = np.random.default_rng(RNG_SEED)
    for A in (arm, twin):
        _check_derivatives(A.coordinates(names), 6, rng, tries=3)
    q, qd = rng.uniform(-1, 1, 6), rng.uniform(-1, 1, 6)
    for u, v in zip(arm.coordinates(names).evaluate(q, qd),
                    twin.coordinates(names).evaluate(q, qd), strict=True):
        np.testing.assert_allclose(u, v, atol=1e-12)


def test_roll_and_yaw_are_continuous_about_the_given_posture():
    arm = load_mjcf(MJCF, friction=0.0)
    qs = [np.array([a, 0.2, 0.1]) for a in np.linspace(3.0, 3.3, 31)]  # yaw through pi
    about = arm.coordinates(["tool.rz"], about=qs[0])
    ys = np.array([about.value(q)[0] for q in qs])
    np.testing.assert_allclose(ys, [q[0] for q in qs], atol=1e-12)  # no jump at pi
    plain = arm.coordinates(["tool.rz"])  # branch about q = 0: cut at +-pi
    assert np.ptp([plain.value(q)[0] for q in qs]) > 6.0


def test_pitch_at_90_degrees_is_refused_and_measured():
    arm = load_mjcf(MJCF, friction=0.0)
    cs = arm.coordinates(ROT)
    q = np.array([0.3, np.pi / 2, 0.2])
    with pytest.raises(DynamicSingularityError, match="roll-pitch-yaw singularity"):
        cs.evaluate(q, np.zeros(3))
    assert cs.orientation_margin(q) < 1e-12
    assert cs.orientation_margin(np.array([0.3, 0.4, 0.2])) == pytest.approx(math.cos(0.4))
    np.testing.assert_allclose(arm.coordinates(["tool.x", "tool.ry"]).row_margins(q),
                               [1.0, 0.0], atol=1e-12)
    # the advice treats a pose set near it as singular (mu = 0)
    from passivearm.analysis.advise import _measure

    names = ["tool.ry", "tool.rz"]
    assert _measure(arm, names, np.array([0.3, np.radians(85), 0.2])) == 0.0
    assert abs(_measure(arm, names, np.array([0.3, 0.4, 0.2]))) > 0.0


def test_paths_without_orientation_rows_fall_back_or_refuse():
    arm = pa.load_urdf(URDF, passive=["b"])
    cs = arm.coordinates(["tool.x", "tool.rz"])
    assert arm.terms_evaluator(cs) is None  # the controller runs the readable path
    with pytest.raises(UnsupportedArmError, match="no compiled or symbolic form"):
        cs.compiled_plan()
    q, qd = np.array([0.3, -0.4, 0.5]), np.array([0.2, 0.1, -0.3])
    M, b = arm.mass_and_bias(q, qd)
    got = arm.control_terms(cs, q, qd)
    for u, v in zip(got, (M, b, *cs.evaluate(q, qd)), strict=True):
        np.testing.assert_array_equal(u, v)
    pytest.importorskip("casadi")
    from passivearm.model.symbolic import symbolic_arm
    from passivearm.sim.chain_rollout import chain_rollout

    with pytest.raises(UnsupportedArmError, match="simulate or simulate_mujoco"):
        symbolic_arm(arm).coordinates(cs)
    ctrl = pa.CouplingController(arm, cs, reference=pa.Step(cs.value(q)))
    with pytest.raises(UnsupportedArmError, match="simulate or simulate_mujoco"):
        chain_rollout(ctrl, q0=q, duration=0.01)


def test_a_step_of_position_and_orientation_is_tracked_on_both_engines():
    """A UR5 whose wrist 1 failed, the five motors controlling the tool's x, y, z, pitch and
    yaw: a 1 cm step in x and 0.05 rad in yaw, on the built-in engine and on MuJoCo; the
    tool's rotation read back from the engine's own frame at the end."""
    from passivearm.errors import ConfigError
    from passivearm.model.robots import robot_path
    from passivearm.sim.mujoco_engine import simulate_mujoco

    try:
        ur5 = robot_path("ur_description/urdf/ur5_robot.urdf")
    except ConfigError:
        pytest.skip("example-robot-data is not installed: pip install -e '.[test]'")
    arm = pa.load_urdf(ur5, passive=["wrist_1_joint"])
    q0 = np.array([0.3, -1.0, 1.8, -0.3, -1.57, 0.0])
    names = ["tool0.x", "tool0.y", "tool0.z", "tool0.ry", "tool0.rz"]
    cs = arm.coordinates(names, about=q0)
    y0 = cs.value(q0)
    target = y0 + np.array([0.01, 0.0, 0.0, 0.0, 0.05])
    for run in (pa.simulate, simulate_mujoco):
        ctrl = pa.CouplingController(arm, cs, reference=pa.Step(target))
        res = run(arm, ctrl, q0=q0, duration=2.0, substeps=2)
        assert res.achieved, res.status.summary()
        assert res.coord_names == tuple(names)
        np.testing.assert_allclose(res.p[-1], target, atol=1e-5)
        fm = arm.frame_motion(["tool0"], res.q[-1], np.zeros(6))[0]
        got = rpy(fm.rotation)
        assert abs(math.remainder(got[2] - target[4], 2 * math.pi)) < 1e-5
        assert abs(got[1] - target[3]) < 1e-5
        np.testing.assert_allclose(fm.position - arm.coordinates(
            ["tool0.x", "tool0.y", "tool0.z"]).value(q0), [0.01, 0, 0], atol=1e-5)
        assert np.all(np.abs(res.tau) <= arm.actuation.torque_limit_array)
        assert np.ptp(res.q[:, 3]) > 0.1  # the failed wrist swings; the tool is held
