"""Saved results carry the units of their joints: m, m/s and N on a slide joint."""

import numpy as np
import pytest

from passivearm import SimResult, simulate

mujoco = pytest.importorskip("mujoco")

CART_POLE = """
<mujoco model="cart_pole">
  <worldbody>
    <body name="cart">
      <joint name="s" type="slide" axis="1 0 0"/>
      <inertial pos="0 0 0" mass="1" diaginertia="0.01 0.01 0.01"/>
      <body name="pole">
        <joint name="h" type="hinge" axis="0 0 1"/>
        <inertial pos="0.2 0 0" mass="0.5" diaginertia="0.001 0.005 0.005"/>
        <site name="tip" pos="0.4 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="s"/></actuator>
</mujoco>
"""


def test_slide_joint_columns_are_metres_and_newtons(tmp_path):
    from passivearm import CouplingController, Step, load

    arm = load(CART_POLE)
    assert arm.joint_kinds == ("slide", "hinge") and arm.actuation.active == (0,)
    ctrl = CouplingController(arm, ["s"], reference=Step([0.05]))
    res = simulate(arm, ctrl, q0=[0.0, 0.3], duration=0.2)
    assert abs(res.tau[0, 0]) > 0.1            # the cart is pushed (a force, N)
    head = res.to_csv(tmp_path / "r.csv").read_text().splitlines()[1].split(",")
    assert head[:5] == ["t [s]", "s [m]", "h [rad]", "s_dot [m/s]", "h_dot [rad/s]"]
    assert head[5] == "tau_0 [N]"
    back = SimResult.from_csv(tmp_path / "r.csv")
    assert back.joint_kinds == ("slide", "hinge") and back.active == (0,)
    np.testing.assert_allclose(back.q, res.q, rtol=1e-9)
    npz = SimResult.from_npz(res.to_npz(tmp_path / "r.npz"))
    assert npz.joint_kinds == ("slide", "hinge")
    np.testing.assert_array_equal(npz.tau, res.tau)


def test_hinge_arm_keeps_radians_and_newton_metres(tmp_path):
    from passivearm import CouplingController, Step, paper_arm

    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    res = simulate(arm, CouplingController(arm, ["y"], reference=Step([0.05])), q0=q0,
                   duration=0.01)
    head = res.to_csv(tmp_path / "p.csv").read_text().splitlines()[1]
    assert "phi [rad]" in head and "psi_dot [rad/s]" in head and "tau_0 [N m]" in head
    assert SimResult.load(tmp_path / "p.csv").joint_kinds == ("hinge", "hinge")


def test_missing_result_file_is_a_config_error(tmp_path):
    from passivearm import ConfigError

    with pytest.raises(ConfigError, match="does not exist"):
        SimResult.from_npz(tmp_path / "none.npz")
