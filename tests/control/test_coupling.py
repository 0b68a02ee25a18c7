"""Controllers in closed loop: the locked phase, joint-space coupling, multi-passive arms,
and the controller as a pure function of its explicit memory."""

import numpy as np
import pytest

from passivearm import CouplingController, PlanarArm, Step, paper_arm, simulate
from passivearm.control import joint_space_controller, locked_controller


def test_locked_phase_computed_torque_reaches_the_joint_goal():
    arm = paper_arm()
    ctrl = locked_controller(arm, reference=Step([1.0]))
    res = simulate(arm, ctrl, q0=[0.0, 0.8], duration=3.0, locked=["psi"], log=[])
    assert abs(res.q[-1, 0] - 1.0) < 1e-6
    assert np.all(res.q[:, 1] == 0.8)
    assert np.all(np.abs(res.measure) == 1.0)  # unit rows: never singular


def test_joint_space_coupling_drives_the_passive_joint():
    arm = paper_arm()
    ctrl = joint_space_controller(arm, reference=Step([1.2]))
    res = simulate(arm, ctrl, q0=[0.0, 0.6], duration=3.0, log=["psi"])
    assert abs(res.q[-1, 1] - 1.2) < 1e-7
    assert np.ptp(res.q[:, 0]) > 0.1  # through the active joint's motion


def test_one_motor_two_passive_joints_with_one_locked():
    """3 links, one motor: lock joint 3, control joint 2 through the coupling."""
    arm = PlanarArm([1.0, 0.7, 0.4], [0.4, 0.3, 0.2], passive=[1, 2])
    ctrl = CouplingController(arm, ["q2"], reference=Step([0.9]))
    res = simulate(arm, ctrl, q0=[0.0, 0.5, 0.3], duration=3.0, locked=["q3"], log=[])
    assert abs(res.q[-1, 1] - 0.9) < 1e-7 and np.all(res.q[:, 2] == 0.3)


def test_two_motors_control_the_tip_of_a_three_link_arm():
    arm = PlanarArm([1.0, 0.8, 0.5], [0.35, 0.3, 0.25], passive=[2])
    q0 = np.array([0.5, -1.0, -0.4])  # the passive link swings, clear of its singular set
    tip = arm.tip(q0)
    ctrl = CouplingController(arm, ["x", "y"], reference=Step(tip + [0.03, -0.02]))
    res = simulate(arm, ctrl, q0=q0, duration=3.0)
    np.testing.assert_allclose(res.p[-1], tip + [0.03, -0.02], atol=1e-6)


def test_controller_is_a_pure_function_of_its_memory():
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    q, qd = arm.inverse_kinematics(0.4, 0.0), np.array([0.1, -0.2])
    m0 = ctrl.reset()
    tau1, m1, mu1 = ctrl.compute(0.0, q, qd, m0)
    tau1b, m1b, _ = ctrl.compute(0.0, q, qd, m0)
    assert tau1 == pytest.approx(tau1b) and m1.integral == pytest.approx(m1b.integral)
    tau2, m2, _ = ctrl.compute(0.001, q, qd, m1)
    assert m2.integral[0] == pytest.approx(0.05 * 0.001)
    assert tau2[0] > tau1[0]  # the integral adds to the push towards the target
