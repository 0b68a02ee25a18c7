"""Models as shipped: joints frozen at given values (Pinocchio's reduced model), mimic joints
following their frozen leaders, the MuJoCo twin built from the same reduced arm."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.errors import ModelFileError, UnknownNameError  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.validation.crosscheck import compare_with_mujoco  # noqa: E402

BOX = '<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/>'

# a 3-joint arm with a 2-finger gripper: finger_b mimics finger_a (multiplier -1, offset 0.01)
URDF = f"""<robot name="gripper_arm">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="50" velocity="2"/></joint>
  <link name="l1"><inertial><origin xyz="0 0 0.1"/><mass value="2"/>{BOX.format(i=0.02)}
    </inertial></link>
  <joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2" rpy="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2" upper="2" effort="40" velocity="2"/></joint>
  <link name="l2"><inertial><origin xyz="0.15 0 0"/><mass value="1.5"/>{BOX.format(i=0.01)}
    </inertial></link>
  <joint name="wrist" type="revolute"><parent link="l2"/><child link="hand"/>
    <origin xyz="0.3 0 0" rpy="0 0.2 0.1"/><axis xyz="1 0 0"/>
    <limit lower="-2" upper="2" effort="5" velocity="2"/></joint>
  <link name="hand"><inertial><origin xyz="0.05 0 0"/><mass value="0.6"/>{BOX.format(i=0.002)}
    </inertial></link>
  <joint name="finger_a" type="prismatic"><parent link="hand"/><child link="fa"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.4"/><axis xyz="0 1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/></joint>
  <link name="fa"><inertial><origin xyz="0.02 0 0"/><mass value="0.1"/>{BOX.format(i=1e-4)}
    </inertial></link>
  <joint name="finger_b" type="prismatic"><parent link="hand"/><child link="fb"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0" upper="0.04" effort="20" velocity="0.1"/>
    <mimic joint="finger_a" multiplier="-1" offset="0.01"/></joint>
  <link name="fb"><inertial><origin xyz="0.02 0 0"/><mass value="0.1"/>{BOX.format(i=1e-4)}
    </inertial></link>
</robot>"""


def test_mimic_joint_is_refused_with_the_freeze_to_use():
    with pytest.raises(ModelFileError, match=r"freeze=\{'finger_a': 0.0\}"):
        load_urdf(URDF)


def test_frozen_fingers_give_the_3_joint_arm_of_the_full_model_at_those_values():
    arm = load_urdf(URDF, passive=["wrist"], freeze={"finger_a": 0.03})
    assert arm.joint_names == ("j1", "j2", "wrist")
    assert arm.frozen == pytest.approx({"finger_a": 0.03, "finger_b": -0.02})  # the mimic
    assert arm.actuation.torque_limit == (50.0, 40.0)  # the file's efforts
    # the full model (mimic ignored) with the fingers held at (0.03, -0.02): the fingers'
    # inertia rides on the hand, so M_reduced = M_full[:3, :3], b_reduced = b_full[:3]
    root = URDF.replace('<mimic joint="finger_a" multiplier="-1" offset="0.01"/>', "")
    full = pin.buildModelFromXML(root)
    data = full.createData()
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = rng.uniform(-1, 1, 3)
        qd = rng.uniform(-1, 1, 3)
        qf = np.r_[q, 0.03, -0.02]
        vf = np.r_[qd, 0.0, 0.0]
        Mf = pin.crba(full, data, qf)
        Mf = np.triu(Mf) + np.triu(Mf, 1).T
        bf = pin.nonLinearEffects(full, data, qf, vf)
        M, b = arm.mass_and_bias(q, qd)
        np.testing.assert_allclose(M, Mf[:3, :3], atol=1e-12)
        np.testing.assert_allclose(b, bf[:3], atol=1e-12)
        # the finger tip frame is where the full model puts it
        pin.framesForwardKinematics(full, data, qf)
        tip = data.oMf[full.getFrameId("fb")].translation
        np.testing.assert_allclose(arm.coordinates(["fb.x", "fb.y", "fb.z"]).value(q), tip,
                                   atol=1e-12)
    # MuJoCo imports the rewritten (reduced) URDF: the same M and b, independently
    err = compare_with_mujoco(arm, states=20)
    assert err["M"] < 1e-10 and err["b"] < 1e-10


def test_freeze_errors_name_the_joint():
    with pytest.raises(UnknownNameError, match="knee"):
        load_urdf(URDF, freeze={"knee": 0.0})
