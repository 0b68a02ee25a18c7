"""What the loaders refuse, and how: one-line messages naming the file, joint, link, actuator
or coordinate, each with its own exception class from passivearm.errors."""

import warnings

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from passivearm import load_mjcf, load_urdf  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    ModelError,
    ModelFileError,
    PassiveArmError,
    UnknownNameError,
)
from passivearm.sim.mujoco_engine import MujocoSimulator  # noqa: E402


def one_line(excinfo):
    msg = str(excinfo.value)
    assert "\n" not in msg and msg.strip() == msg and len(msg) < 400, msg
    return msg


def mjcf(actuators="", equality="", joint2='name="j2"', extra_body=""):
    """Two hinges and a slide, with the given actuators/equalities."""
    return f"""<mujoco>
  <worldbody>
    <body name="b1"><joint name="j1" axis="0 0 1"/>
      <geom type="capsule" fromto="0 0 0 .3 0 0" size=".02"/>
      <site name="s1" pos=".3 0 0"/>
      <body name="b2" pos=".3 0 0"><joint {joint2} axis="0 0 1"/>
        <geom type="capsule" fromto="0 0 0 .3 0 0" size=".02"/>
        <site name="s2" pos=".3 0 0"/>{extra_body}
      </body>
    </body>
  </worldbody>
  <tendon><fixed name="t"><joint joint="j1" coef="1"/><joint joint="j2" coef="-1"/></fixed>
  </tendon>
  <actuator>{actuators}</actuator>
  <equality>{equality}</equality>
</mujoco>"""


# -- MJCF --------------------------------------------------------------------------------------

@pytest.mark.parametrize("actuator,kind", [
    ('<motor name="tm" tendon="t"/>', "tendon"),
    ('<motor name="tm" site="s2" gear="0 0 0 0 0 1"/>', "site"),
])
def test_actuators_on_tendons_and_sites_are_refused(actuator, kind, tmp_path):
    f = tmp_path / "tendon_arm.xml"
    f.write_text(mjcf('<motor joint="j1"/>' + actuator))
    with pytest.raises(ModelFileError) as e:
        load_mjcf(f)
    msg = one_line(e)
    assert "tendon_arm.xml" in msg and "'tm'" in msg and kind in msg


def test_two_actuators_on_one_joint_are_refused():
    with pytest.raises(ModelFileError) as e:
        load_mjcf(mjcf('<motor name="a" joint="j1"/><motor name="b" joint="j1" gear="3"/>'))
    assert "'j1'" in one_line(e) and "'a'" in one_line(e) and "'b'" in one_line(e)


def test_position_servo_makes_an_active_joint_with_a_warning():
    xml = mjcf('<motor joint="j1"/><position name="servo" joint="j2" kp="40" gear="2" '
               'forcerange="-3 3"/>')
    with pytest.warns(UserWarning, match="'servo' on 'j2'.*replaces the file's servo law"):
        arm = load_mjcf(xml, torque_limit="file")
    assert arm.actuation.passive == ()
    assert arm.actuators["j2"][2] == "servo"
    # the servo's ctrlrange is a position, not a torque: only forcerange x gear limits it
    assert arm.actuation.torque_limit == (np.inf, 6.0)
    # M and b are MuJoCo's without the servo's force (it is replaced by tau)
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = [0.3, -0.5], [1.0, 2.0]
    mujoco.mj_forward(m, d)
    np.testing.assert_allclose(arm.bias([0.3, -0.5], [1.0, 2.0]),
                               d.qfrc_bias - d.qfrc_passive, atol=1e-12)
    with pytest.raises(ActuationError) as e:
        arm.ctrl_from_torque([0.1, 0.2])
    assert "'j2'" in one_line(e) and "servo" in one_line(e)
    with pytest.raises(ActuationError, match="torque motor"):
        MujocoSimulator(arm, drive="actuators")
    MujocoSimulator(arm)  # the default drive (qfrc_applied) runs it


def test_actuators_drive_on_a_passive_joint_is_refused():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # torque motors: no warning
        arm = load_mjcf(mjcf('<motor joint="j1"/><motor name="m2" joint="j2"/>'),
                        passive=["j2"])
    with pytest.raises(ConfigError) as e:
        MujocoSimulator(arm, drive="actuators")
    assert "'j2'" in one_line(e) and "passive" in one_line(e)


@pytest.mark.parametrize("equality,kind", [
    ('<connect name="loop" site1="s2" site2="s1"/>', "connect"),
    ('<weld name="loop" body1="b2"/>', "weld"),
    ('<joint name="loop" joint1="j2" joint2="j1"/>', "joint"),
])
def test_loop_closing_equalities_are_refused(equality, kind):
    with pytest.raises(ModelFileError) as e:
        load_mjcf(mjcf('<motor joint="j1"/>', equality))
    msg = one_line(e)
    assert "'loop'" in msg and kind in msg


def test_one_joint_lock_is_a_brake():
    arm = load_mjcf(mjcf('<motor joint="j1"/>', '<joint name="lock" joint1="j2"/>'))
    assert arm.actuation.brakes == (1,) and arm.equality_locks == {"j2": 0}


def test_a_urdf_given_to_load_mjcf_is_mujocos_urdf_import(tmp_path):
    f = tmp_path / "arm.xml"
    f.write_text(urdf())
    arm = load_mjcf(f, passive=["wrist"])
    assert type(arm).__name__ == "MjcfArm" and arm.source == str(f)
    assert arm.actuation.passive == (2,)
    ref = load_urdf(f, passive=["wrist"])
    q, qd = np.array([0.3, -0.2, 0.5]), np.array([1.0, 0.5, -2.0])
    for got, want in zip(arm.mass_and_bias(q, qd), ref.mass_and_bias(q, qd), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    with pytest.raises(UnknownNameError) as e:
        load_mjcf(f, passive=["knee"])
    assert "arm.xml" in one_line(e)


def test_actuator_gravity_compensation_is_refused():
    xml = mjcf('<motor joint="j1"/>', joint2='name="j2" actuatorgravcomp="true"')
    with pytest.raises(ModelFileError) as e:
        load_mjcf(xml)
    assert "'j2'" in one_line(e)


def test_bad_arguments_name_what_is_wrong():
    xml = mjcf('<motor joint="j1"/>')
    with pytest.raises(UnknownNameError) as e:
        load_mjcf(xml, passive=["elbow"])
    assert "'elbow'" in one_line(e) and "MJCF" in one_line(e)
    with pytest.raises(ConfigError, match=r"passive=\['j2'\]"):
        load_mjcf(xml, passive="j2")
    with pytest.raises(ActuationError, match="3 entries; the arm has 1 motors"):
        load_mjcf(xml, torque_limit=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="'file'"):
        load_mjcf(xml, torque_limit="datasheet")
    arm = load_mjcf(xml)
    with pytest.raises(UnknownNameError) as e:
        arm.coordinates(["s3.x"])
    assert "'s3'" in one_line(e)


def test_malformed_and_missing_mjcf_files(tmp_path):
    with pytest.raises(ModelFileError) as e:
        load_mjcf(tmp_path / "gone.xml")
    assert "gone.xml" in one_line(e)
    bad = tmp_path / "broken.xml"
    bad.write_text("<mujoco><worldbody><body><joint name='j'/></worldbody></mujoco>")
    with pytest.raises(ModelFileError) as e:
        load_mjcf(bad)
    assert "broken.xml" in one_line(e)


# -- URDF --------------------------------------------------------------------------------------

INERTIAL = ('<inertial><mass value="1"/><inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" '
            'ixz="0" iyz="0"/></inertial>')


def urdf(*, mid_inertial=INERTIAL, elbow="revolute", elbow_extra=""):
    lim = '<limit lower="-3" upper="3" effort="10" velocity="1"/>'
    return f"""<robot name="r">
  <link name="base"/>
  <link name="upper">{INERTIAL}</link>
  <link name="middle">{mid_inertial}</link>
  <link name="lower">{INERTIAL}</link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 0 1"/>{lim}</joint>
  <joint name="elbow" type="{elbow}"><parent link="upper"/><child link="middle"/>
    <origin xyz="0.3 0 0" rpy="0.1 0.2 0.3"/><axis xyz="0 1 0"/>{lim}{elbow_extra}</joint>
  <joint name="wrist" type="revolute"><parent link="middle"/><child link="lower"/>
    <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>{lim}</joint>
</robot>"""


def test_mimic_joint_is_refused(tmp_path):
    f = tmp_path / "mimic.urdf"
    f.write_text(urdf(elbow_extra='<mimic joint="shoulder" multiplier="2"/>'))
    with pytest.raises(ModelFileError) as e:
        load_urdf(f)
    msg = one_line(e)
    assert "mimic.urdf" in msg and "'elbow'" in msg and "mimic" in msg


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_floating_and_planar_joints_are_refused(kind, tmp_path):
    f = tmp_path / "free.urdf"
    f.write_text(urdf(elbow=kind))
    with pytest.raises(ModelFileError) as e:
        load_urdf(f)
    assert "free.urdf" in one_line(e) and f"'elbow' is {kind}" in one_line(e)


def test_prismatic_joint_is_supported():
    arm = load_urdf(urdf(elbow="prismatic"))
    assert arm.joint_kinds == ("hinge", "slide", "hinge")
    twin = arm.to_mujoco()
    q, qd = np.array([0.3, 0.1, -0.4]), np.array([1.0, -0.5, 2.0])
    for got, want in zip(arm.mass_and_bias(q, qd), twin.mass_and_bias(q, qd), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_link_without_inertial_in_the_middle_of_the_chain_is_named(tmp_path):
    f = tmp_path / "hollow.urdf"
    f.write_text(urdf(mid_inertial=""))
    with pytest.raises(ModelFileError) as e:
        load_urdf(f)
    msg = one_line(e)
    assert "hollow.urdf" in msg and "'middle'" in msg and "'elbow'" in msg


def test_malformed_and_missing_urdf_files(tmp_path):
    with pytest.raises(ModelFileError) as e:
        load_urdf(tmp_path / "gone.urdf")
    assert "gone.urdf" in one_line(e)
    bad = tmp_path / "broken.urdf"
    bad.write_text(urdf().replace("</robot>", ""))
    with pytest.raises(ModelFileError) as e:
        load_urdf(bad)
    assert "broken.urdf" in one_line(e)


def test_unknown_passive_joint_is_named_with_the_file(tmp_path):
    f = tmp_path / "arm.urdf"
    f.write_text(urdf())
    with pytest.raises(UnknownNameError) as e:
        load_urdf(f, passive=["knee"])
    msg = one_line(e)
    assert "'knee'" in msg and "arm.urdf" in msg and "'wrist'" in msg


def test_revolute_joint_without_limit_is_named():
    with pytest.raises(ModelFileError) as e:
        load_urdf(urdf().replace('<limit lower="-3" upper="3" effort="10" velocity="1"/></joint>'
                                 '\n  <joint name="wrist"', '</joint>\n  <joint name="wrist"'))
    assert "'elbow'" in one_line(e) and "<limit>" in one_line(e)


def test_torque_limits_by_joint_name():
    arm = load_urdf(urdf(), passive=["elbow"], torque_limit={"wrist": 3.0})
    assert arm.actuation.torque_limit == (np.inf, 3.0)
    with pytest.raises(ActuationError, match="'elbow', a passive joint"):
        load_urdf(urdf(), passive=["elbow"], torque_limit={"elbow": 3.0})
    with pytest.raises(UnknownNameError, match="'knee'"):
        load_urdf(urdf(), torque_limit={"knee": 3.0})


def test_bad_effort_is_named():
    with pytest.raises(ModelFileError) as e:
        load_urdf(urdf().replace('effort="10"', 'effort="lots"', 1))
    assert "'shoulder'" in one_line(e) and "'lots'" in one_line(e)


def test_an_inertia_no_rigid_body_has_is_refused_at_load():
    # an inertia that violates the triangle inequality: Pinocchio would accept it and MuJoCo
    # refuse it only when the twin is built; passivearm's one physical validation (issue 9,
    # defect 5) refuses it at load, naming the link
    bad = INERTIAL.replace('izz="1e-3"', 'izz="5e-3"')
    with pytest.raises(ModelError) as e:
        load_urdf(urdf(mid_inertial=bad))
    assert "URDF" in one_line(e) and "'middle'" in one_line(e)
    assert "triangle inequality" in one_line(e)


def test_every_error_is_a_passivearm_error():
    for call in (lambda: load_urdf("<robot/>"), lambda: load_mjcf("<mujoco/>"),
                 lambda: load_urdf(urdf(), passive=["knee"])):
        with pytest.raises(PassiveArmError):
            call()
