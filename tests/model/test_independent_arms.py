"""Arms written independently of the shipped ones, in other styles, through the public API.

Each arm's M and b are compared with MuJoCo's own (a fresh ``mujoco.MjModel`` compiled from
the same text; for URDF, MuJoCo's URDF importer), then the coupling controller runs on
MuJoCo's physics: the controlled coordinates reach a step to within 1 micrometre, the
passive joints receive no motor torque at any MuJoCo step.

Styles covered: MJCF in degrees and radians, ``eulerseq``, ``<default>`` classes, ``euler``,
``quat``, ``axisangle`` and ``xyaxes`` bodies, joint axes along +-y and skew, ``fullinertia``,
``diaginertia`` and geom-only inertia, several joints per body, a slide joint, joint springs,
``<motor gear>`` and ``<general>`` torque motors with ctrlrange/forcerange, a site tool
frame, gravity in the plane and zero gravity; URDF with ``rpy`` origins, skew axes, a
continuous and a prismatic joint, fixed joints in the chain and after it, ``<limit effort>``,
``<dynamics damping friction>``, visual meshes that do not exist, and gravity along a tilted
plane's normal.
"""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from passivearm import load_mjcf, load_urdf  # noqa: E402  (lazy top-level names)
from passivearm.control import CouplingController, Step  # noqa: E402
from passivearm.sim import mujoco_engine  # noqa: E402
from passivearm.sim.mujoco_engine import MujocoSimulator, simulate_mujoco  # noqa: E402

# -- the arms --------------------------------------------------------------------------------

# A planar arm in the x-z plane (axes along +-y), gravity in the plane, angles in degrees.
# shoulder and elbow have gear motors; the wrist is passive with a spring (springref -30 deg)
# and a little damping. Orientation given three ways (euler, quat, axisangle), all about y.
XZ_ARM = """
<mujoco model="xz_crane">
  <compiler angle="degree" eulerseq="XYZ" inertiafromgeom="auto"/>
  <option gravity="0 0 -9.81" timestep="0.002" integrator="implicitfast"/>
  <default>
    <joint type="hinge" axis="0 1 0" damping="0.3" armature="0.01"/>
    <geom density="800"/>
    <default class="passive">
      <joint damping="0.05" armature="0" stiffness="0.8" springref="-30"/>
    </default>
    <default class="elbow">
      <joint axis="0 -1 0" armature="0.004"/>
    </default>
  </default>
  <worldbody>
    <body name="upper" pos="0 0 0.5" euler="0 30 0">
      <joint name="shoulder"/>
      <inertial pos="0.2 0 0" mass="1.5" fullinertia="0.002 0.03 0.03 0 0.001 0"/>
      <geom type="capsule" fromto="0 0 0 0.4 0 0" size="0.02"/>
      <body name="fore" pos="0.4 0 0" quat="0.9659258 0 -0.258819 0">
        <joint name="elbow" class="elbow"/>
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.025"/>
        <body name="hand" pos="0.3 0 0" axisangle="0 1 0 45">
          <joint name="wrist" class="passive"/>
          <inertial pos="0.1 0 0" mass="0.4" diaginertia="1e-4 2e-3 2e-3"/>
          <geom type="box" size="0.1 0.01 0.01" pos="0.1 0 0"/>
          <site name="grip" pos="0.2 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor name="m_shoulder" joint="shoulder" gear="50" ctrlrange="-1 1"/>
    <motor name="m_elbow" joint="elbow" gear="20" ctrlrange="-1.5 1"/>
  </actuator>
</mujoco>"""

# A spatial arm in zero gravity, radians, zyx Euler angles: yaw and a vertical slide on one
# body, pitch and roll on the next, a passive skew-axis joint carrying a geom-only tool.
# <general> with a fixed gain is a torque motor too.
LIFT_ARM = """
<mujoco model="lift_arm">
  <compiler angle="radian" eulerseq="zyx" autolimits="true"/>
  <option gravity="0 0 0" timestep="0.0005" integrator="RK4"/>
  <default><joint damping="0.2"/><geom contype="0" conaffinity="0"/></default>
  <worldbody>
    <body name="column" pos="0 0 0.3" euler="0.4 0 0">
      <joint name="yaw" axis="0 0 1"/>
      <joint name="lift" type="slide" axis="0 0 1" range="-0.5 0.5" damping="5"/>
      <inertial pos="0 0 0.1" mass="3" fullinertia="0.02 0.02 0.01 0.001 0 0.0005"/>
      <body name="arm" pos="0.35 0 0" euler="0 0.2 0.1">
        <joint name="pitch" axis="0 1 0"/>
        <joint name="roll" axis="1 0 0" damping="0.05"/>
        <inertial pos="0.15 0.01 0" mass="1" diaginertia="0.001 0.008 0.008"/>
        <body name="tool" pos="0.3 0 0" xyaxes="0 1 0 -1 0 0">
          <joint name="tilt" axis="0 0.6 0.8" damping="0.05"/>
          <geom type="box" size="0.05 0.02 0.01" density="5000" pos="0.05 0 0"/>
          <site name="tcp" pos="0.1 0.02 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="yaw" gear="30" ctrlrange="-2 2"/>
    <general joint="lift" gear="100" gainprm="1"/>
    <motor joint="pitch" gear="10" forcerange="-5 5"/>
    <motor joint="roll" gear="5" ctrlrange="-1 1" forcerange="-3 3"/>
  </actuator>
</mujoco>"""


def _inertial(m, xyz="0 0 0", rpy="0 0 0", ixx=1e-3, iyy=1e-3, izz=1e-3, ixy=0.0):
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{m}"/><inertia '
            f'ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="{ixy}" ixz="0" iyz="0"/></inertial>')


# A spatial URDF arm under gravity: rpy origins, a skew elbow axis, a continuous turret, a
# counterweight on a fixed joint in the middle of the chain, a passive damped wrist, a tool
# frame after a fixed joint, a visual mesh that does not exist (the model never needs it).
URDF_SPATIAL = f"""<?xml version="1.0"?>
<robot name="gantry_wrist">
  <link name="pedestal">{_inertial(5.0, "0 0 0.1", ixx=0.05, iyy=0.05, izz=0.02)}
    <visual><geometry><mesh filename="package://nowhere/pedestal.stl"/></geometry></visual>
  </link>
  <joint name="turret" type="continuous">
    <parent link="pedestal"/><child link="drum"/>
    <origin xyz="0 0 0.25" rpy="0 0 0.3"/><axis xyz="0 0 1"/>
    <dynamics damping="0.5"/>
  </joint>
  <link name="drum">{_inertial(2.0, "0.02 0 0.05", "0.1 0 0", 0.01, 0.012, 0.008, 0.001)}</link>
  <joint name="shoulder" type="revolute">
    <parent link="drum"/><child link="boom"/>
    <origin xyz="0.05 0 0.1" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="80" velocity="3"/>
    <dynamics damping="0.3" friction="0.0"/>
  </joint>
  <link name="boom">{_inertial(1.5, "0.2 0 0", ixx=0.001, iyy=0.02, izz=0.02)}
    <collision><geometry><cylinder radius="0.03" length="0.4"/></geometry></collision>
  </link>
  <joint name="boom_clamp" type="fixed">
    <parent link="boom"/><child link="counterweight"/><origin xyz="-0.1 0 0" rpy="0.3 0.2 0.1"/>
  </joint>
  <link name="counterweight">{_inertial(0.8, "0 0.01 0", ixx=4e-4, iyy=5e-4, izz=6e-4)}</link>
  <joint name="elbow" type="revolute">
    <parent link="boom"/><child link="forearm"/>
    <origin xyz="0.4 0 0" rpy="0.2 -0.3 0.4"/><axis xyz="0.6 0 0.8"/>
    <limit lower="-3" upper="3" effort="40" velocity="3"/>
    <dynamics damping="0.2"/>
  </joint>
  <link name="forearm">{_inertial(1.0, "0.15 0 0", ixx=5e-4, iyy=0.008, izz=0.008)}</link>
  <joint name="wrist" type="revolute">
    <parent link="forearm"/><child link="hand"/>
    <origin xyz="0.3 0 0" rpy="0 0 -0.5"/><axis xyz="0 1 0"/>
    <limit lower="-3.1" upper="3.1" effort="0" velocity="5"/>
    <dynamics damping="0.08"/>
  </joint>
  <link name="hand">{_inertial(0.6, "0.08 0 0.01", ixx=3e-4, iyy=0.0015, izz=0.0015)}</link>
  <joint name="tool_mount" type="fixed">
    <parent link="hand"/><child link="tool"/>
    <origin xyz="0.16 0 0" rpy="0 1.5707963267948966 0"/>
  </joint>
  <link name="tool"/>
</robot>"""

# A revolute-prismatic-revolute arm in a tilted plane, gravity along the plane's normal (so it
# does no work), the last joint passive and continuous. "tail" sits on the passive link behind
# its joint: controlling it keeps the zero dynamics stable (docs/models.md).
TILT_RPY = (0.4, -0.25, 0.7)
URDF_TILTED = f"""<robot name="tilted_rpr">
  <link name="plate"/>
  <joint name="base_yaw" type="revolute">
    <parent link="plate"/><child link="slider_housing"/>
    <origin xyz="0.1 -0.2 0.3" rpy="{TILT_RPY[0]} {TILT_RPY[1]} {TILT_RPY[2]}"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.14" upper="3.14" effort="30" velocity="2"/>
    <dynamics damping="1.0"/>
  </joint>
  <link name="slider_housing">{_inertial(2.0, "0.1 0 0", ixx=1e-3, iyy=0.01, izz=0.01)}</link>
  <joint name="reach" type="prismatic">
    <parent link="slider_housing"/><child link="ram"/>
    <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.15" upper="0.3" effort="200" velocity="1"/>
    <dynamics damping="3.0"/>
  </joint>
  <link name="ram">{_inertial(1.0, "0.05 0 0", ixx=1e-4, iyy=2e-3, izz=2e-3)}</link>
  <joint name="swing" type="continuous">
    <parent link="ram"/><child link="paddle"/>
    <origin xyz="0.1 0 0" rpy="0 0 0.5"/><axis xyz="0 0 -1"/>
    <dynamics damping="0.02"/>
  </joint>
  <link name="paddle">{_inertial(0.5, "0.12 0 0", ixx=1e-4, iyy=2.4e-3, izz=2.4e-3)}</link>
  <joint name="paddle_tip" type="fixed">
    <parent link="paddle"/><child link="tip"/><origin xyz="0.25 0 0"/>
  </joint>
  <link name="tip"/>
  <joint name="paddle_tail" type="fixed">
    <parent link="paddle"/><child link="tail"/><origin xyz="-0.06 0 0" rpy="0 0 3.14159"/>
  </joint>
  <link name="tail"/>
</robot>"""


def tilted_normal():
    """World direction of the tilted plane's normal: R(rpy) e_z, URDF's fixed-axis X-Y-Z."""
    r, p, y = TILT_RPY
    Rx = np.array([[1, 0, 0], [0, np.cos(r), -np.sin(r)], [0, np.sin(r), np.cos(r)]])
    Ry = np.array([[np.cos(p), 0, np.sin(p)], [0, 1, 0], [-np.sin(p), 0, np.cos(p)]])
    Rz = np.array([[np.cos(y), -np.sin(y), 0], [np.sin(y), np.cos(y), 0], [0, 0, 1]])
    return (Rz @ Ry @ Rx)[:, 2]


def urdf_tilted():
    return load_urdf(URDF_TILTED, passive=["swing"], gravity=-9.81 * tilted_normal())


def urdf_spatial():
    return load_urdf(URDF_SPATIAL, passive=["wrist"])


# -- MuJoCo's own M and b ---------------------------------------------------------------------

def mujoco_reference(m, d, q, qd):
    """(mj_fullM, qfrc_bias - qfrc_passive) of MuJoCo model m at (q, qd)."""
    d.qpos[:], d.qvel[:] = q, qd
    mujoco.mj_forward(m, d)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    return M, d.qfrc_bias - d.qfrc_passive


def random_states(n, k, seed, *, scale=1.5):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(-scale, scale, n), rng.uniform(-3, 3, n)) for _ in range(k)]


@pytest.mark.parametrize("xml", [XZ_ARM, LIFT_ARM], ids=["xz_degrees", "lift_radians"])
def test_mjcf_mass_and_bias_are_mujocos_own(xml):
    arm = load_mjcf(xml)
    m = mujoco.MjModel.from_xml_string(xml)  # compiled independently of the loader
    # joint limits (the slide's range) are constraints, not part of M and b
    m.opt.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    d = mujoco.MjData(m)
    for q, qd in random_states(arm.n, 40, seed=1):
        M, b = arm.mass_and_bias(q, qd)
        M0, b0 = mujoco_reference(m, d, q, qd)
        np.testing.assert_allclose(M, M0, atol=1e-10, rtol=0)
        np.testing.assert_allclose(b, b0, atol=1e-10, rtol=0)
        # and MuJoCo's inverse dynamics: M qdd + b = qfrc_inverse for any qdd
        qdd = np.linspace(-2, 3, arm.n)
        d.qacc[:] = qdd
        mujoco.mj_inverse(m, d)
        np.testing.assert_allclose(M @ qdd + b, d.qfrc_inverse, atol=1e-10, rtol=0)


def test_degrees_defaults_and_orientations_are_read_as_mujoco_compiles_them():
    arm = load_mjcf(XZ_ARM)
    assert arm.joint_names == ("shoulder", "elbow", "wrist")
    assert arm.actuation.passive == (2,)
    # <default> classes: damping, armature and the elbow's flipped axis
    np.testing.assert_array_equal(arm.damping, [0.3, 0.3, 0.05])
    np.testing.assert_array_equal(arm.armature, [0.01, 0.004, 0.0])
    np.testing.assert_allclose(arm.model.jnt_axis[1], [0, -1, 0])
    assert arm.timestep == 0.002 and arm.integrator == "IMPLICITFAST"
    # 30, -30 and 45 degrees about y (euler, quat, axisangle): at q = 0 the hand points
    # along 30 - 30 + 45 = 45 degrees below the x axis (rotation about +y takes x to -z)
    fm = arm.frame_motion(["hand"], np.zeros(3), np.zeros(3))[0]
    np.testing.assert_allclose(fm.rotation[:, 0], [np.cos(np.pi / 4), 0, -np.sin(np.pi / 4)],
                               atol=1e-7)
    # the spring of the passive joint: springref -30 deg, stiffness 0.8 N m/rad, in b
    q = np.array([0.1, -0.2, 0.25])
    grav_only = load_mjcf(XZ_ARM.replace('stiffness="0.8"', 'stiffness="0"'))
    spring = arm.bias(q, np.zeros(3)) - grav_only.bias(q, np.zeros(3))
    np.testing.assert_allclose(spring, [0, 0, 0.8 * (0.25 + np.radians(30))], atol=1e-12)


def test_xz_arm_gravity_is_in_the_plane_and_b_is_the_gradient_of_the_potential():
    arm = load_mjcf(XZ_ARM)
    q = np.array([0.3, 0.8, -0.4])
    h = 1e-6
    grad = [(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(3)]
    np.testing.assert_allclose(arm.bias(q, np.zeros(3)), grad, atol=1e-7)
    assert min(abs(g) for g in grad) > 0.05  # every joint carries load: gravity is in-plane
    # the frame angle about the plane normal (+y) is theta_0 + s . q with the elbow reversed
    cs = arm.coordinates(["grip.angle"])
    _, J, _ = cs.evaluate(q, np.zeros(3))
    np.testing.assert_array_equal(J, [[1.0, -1.0, 1.0]])


def test_frictionloss_is_mujocos_sliding_friction():
    # MuJoCo's frictionloss is a soft constraint driving each sliding joint's acceleration
    # towards -qd / tau_f (solreffriction): it is -frictionloss sgn(qd), as in b, while that
    # reference dominates the smooth dynamics. A stiff solreffriction makes it dominate.
    xml = XZ_ARM.replace('damping="0.3" armature="0.01"',
                         'damping="0.3" armature="0.01" frictionloss="0.25" '
                         'solreffriction="0.0005 1"').replace('timestep="0.002"',
                                                               'timestep="0.0001"')
    arm = load_mjcf(xml)
    # the class "passive" does not set frictionloss, so it inherits the top default's
    np.testing.assert_array_equal(arm.friction, [0.25, 0.25, 0.25])
    m = mujoco.MjModel.from_xml_string(xml)
    d = mujoco.MjData(m)
    for q, qd in random_states(3, 20, seed=2):
        qd = np.sign(qd) * (0.5 + np.abs(qd))  # every joint sliding
        _, b = arm.mass_and_bias(q, qd)
        _, b0 = mujoco_reference(m, d, q, qd)
        # the difference is MuJoCo's friction constraint force
        np.testing.assert_allclose(b - b0, -d.qfrc_constraint, atol=1e-12)
        np.testing.assert_allclose(b - b0, 0.25 * np.sign(qd), atol=1e-12)


def test_urdf_mass_and_bias_match_mujocos_urdf_import():
    for arm in (urdf_spatial(), urdf_tilted()):
        twin = arm.to_mujoco()
        m = mujoco.MjModel.from_xml_string(arm.mujoco_xml())  # MuJoCo's URDF importer
        m.dof_armature[:] = arm.armature
        m.opt.gravity[:] = arm.gravity
        d = mujoco.MjData(m)
        np.testing.assert_array_equal(m.dof_damping, arm.damping)  # <dynamics damping>
        for q, qd in random_states(arm.n, 40, seed=3):
            M, b = arm.mass_and_bias(q, qd)
            M0, b0 = mujoco_reference(m, d, q, qd)
            np.testing.assert_allclose(M, M0, atol=1e-10, rtol=0)
            np.testing.assert_allclose(b, b0, atol=1e-10, rtol=0)
            for got, want in zip(twin.mass_and_bias(q, qd), (M0, b0), strict=True):
                np.testing.assert_allclose(got, want, atol=1e-10, rtol=0)


def test_urdf_frames_after_fixed_joints_and_prismatic_units():
    arm = urdf_spatial()
    twin = arm.to_mujoco()
    names = ["tool.x", "tool.y", "tool.z", "counterweight.z", "hand.x"]
    cs, ct = arm.coordinates(names), twin.coordinates(names)
    for q, qd in random_states(arm.n, 10, seed=4):
        for got, want in zip(cs.evaluate(q, qd), ct.evaluate(q, qd), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-12)
    tilted = urdf_tilted()
    assert tilted.joint_kinds == ("hinge", "slide", "hinge")
    # a prismatic joint moves the tip by its displacement along the (tilted) slide axis
    q = np.array([0.3, 0.0, 0.7])
    tip = tilted.coordinates(["tip.x", "tip.y", "tip.z"])
    step = tip.value(q + [0, 0.05, 0]) - tip.value(q)
    assert np.linalg.norm(step) == pytest.approx(0.05, abs=1e-12)
    assert step @ tilted_normal() == pytest.approx(0.0, abs=1e-12)
    # gravity along the normal does no work: b(q, 0) = 0
    np.testing.assert_allclose(tilted.bias(q, np.zeros(3)), 0.0, atol=1e-12)
    # the frame angle about the tilted normal: the slide does not turn it, the swing axis
    # is reversed; "tail" is turned by pi from "tip", on both engines
    names = ["tip.angle", "tail.angle"]
    p, J, _ = tilted.coordinates(names).evaluate(q, np.zeros(3))
    np.testing.assert_array_equal(J, [[1, 0, -1], [1, 0, -1]])
    assert np.mod(p[1] - p[0], 2 * np.pi) == pytest.approx(3.14159, abs=1e-12)
    np.testing.assert_allclose(tilted.to_mujoco().coordinates(names).value(q), p, atol=1e-12)


def test_urdf_effort_limits_are_available_and_used_on_request():
    arm = urdf_spatial()
    # effort 80 and 40 on shoulder and elbow; continuous turret has no limit; effort 0 = none
    np.testing.assert_array_equal(arm.file_torque_limit, [np.inf, 80.0, 40.0, np.inf])
    # safe by default: the file's efforts apply unless told otherwise
    assert arm.actuation.torque_limit == (np.inf, 80.0, 40.0)
    lim = load_urdf(URDF_SPATIAL, passive=["wrist"], torque_limit="file")
    assert lim.actuation.torque_limit == (np.inf, 80.0, 40.0)
    free = load_urdf(URDF_SPATIAL, passive=["wrist"], torque_limit=None)
    assert free.actuation.torque_limit == (np.inf,) * 3  # None, explicitly: no limit
    # another failed joint keeps the file's limits at the new motors
    moved = arm.with_actuation(passive=["elbow"])
    assert moved.actuation.torque_limit == (np.inf, 80.0, np.inf)


def test_gear_ctrlrange_and_forcerange_give_the_torque_limits_at_the_joints():
    xz = load_mjcf(XZ_ARM, torque_limit="file")
    # gear 50 x ctrl in [-1, 1]; gear 20 x ctrl in [-1.5, 1] (the smaller bound)
    assert xz.actuation.torque_limit == (50.0, 20.0)
    np.testing.assert_array_equal(xz.gear, [50.0, 20.0, 0.0])
    lift = load_mjcf(LIFT_ARM, torque_limit="file")
    assert lift.actuation.passive == (4,)
    # yaw 30 x 2; lift unlimited; pitch 10 x forcerange 5; roll 5 x min(1, 3)
    assert lift.actuation.torque_limit == (60.0, np.inf, 50.0, 5.0)
    assert {j: v[2] for j, v in lift.actuators.items()} == dict.fromkeys(
        ("yaw", "lift", "pitch", "roll"), "motor")


def test_ctrl_from_torque_makes_mujocos_motors_apply_tau_at_the_joints():
    for xml in (XZ_ARM, LIFT_ARM):
        arm = load_mjcf(xml)
        m = mujoco.MjModel.from_xml_string(xml)
        d = mujoco.MjData(m)
        r = arm.actuation.r
        tau = np.linspace(-0.9, 0.7, r)  # inside every ctrlrange x gear
        d.ctrl[:] = arm.ctrl_from_torque(tau)
        mujoco.mj_forward(m, d)
        np.testing.assert_allclose(d.qfrc_actuator[list(arm.actuation.active)], tau,
                                   rtol=1e-14, atol=1e-14)
        assert np.all(d.qfrc_actuator[list(arm.actuation.passive)] == 0.0)


# -- closed loop on MuJoCo's physics -----------------------------------------------------------

def static_posture(arm, q_active, passive, lo, hi):
    """q with the given active angles and the passive joint where b_p(q, 0) = 0 (rest)."""
    from scipy.optimize import brentq

    q = np.zeros(arm.n)
    act = list(arm.actuation.active)
    q[act] = q_active

    def bp(x):
        q[passive] = x
        return arm.bias(q, np.zeros(arm.n))[passive]

    q[passive] = brentq(bp, lo, hi, xtol=1e-14)
    return q.copy()


@pytest.fixture
def applied(monkeypatch):
    """Records MuJoCo's qfrc_applied and qfrc_actuator after every control period."""
    rec = {"applied": [], "actuator": []}
    step = MujocoSimulator.step

    def recording(self, tau):
        out = step(self, tau)
        rec["applied"].append(np.array(self.data.qfrc_applied))
        rec["actuator"].append(np.array(self.data.qfrc_actuator))
        return out

    monkeypatch.setattr(MujocoSimulator, "step", recording)
    return rec


CASES = {
    # arm factory, controlled coordinates, rest posture, step (m), duration (s)
    "xz_degrees_gravity": (lambda: load_mjcf(XZ_ARM), ["hand.x", "hand.z"],
                           lambda a: static_posture(a, [0.3, 0.8], 2, -3, 3),
                           [0.03, -0.02], 4.0),
    "lift_zero_gravity_slide": (lambda: load_mjcf(LIFT_ARM),
                                ["tool.x", "tool.y", "tool.z", "roll"],
                                lambda a: np.array([0.2, 0.05, 0.3, 0.4, 0.5]),
                                [0.02, -0.02, 0.03, 0.1], 3.0),
    "urdf_spatial_gravity": (urdf_spatial, ["hand.x", "hand.y", "hand.z"],
                             lambda a: static_posture(a, [0.3, 0.6, 0.9], 3, -3, -2),
                             [0.02, -0.03, 0.02], 3.0),
    "urdf_tilted_prismatic": (urdf_tilted, ["tail.x", "tail.y"],
                              lambda a: np.array([0.2, 0.05, 1.2]), [0.02, -0.03], 4.0),
}


@pytest.mark.parametrize("case", list(CASES))
def test_step_on_mujoco_physics_within_a_micrometre_and_no_torque_on_passive_joints(
        case, applied):
    make, names, posture, dy, duration = CASES[case]
    arm = make()
    q0 = posture(arm)
    np.testing.assert_allclose(arm.bias(q0, np.zeros(arm.n))[list(arm.actuation.passive)],
                               0.0, atol=1e-9)  # starts at rest
    y0 = arm.coordinates(names).value(q0)
    target = y0 + np.asarray(dy)
    ctrl = CouplingController(arm, names, reference=Step(target))
    res = simulate_mujoco(arm, ctrl, q0=q0, duration=duration, dt_control=1e-3, substeps=4)
    assert res.meta["engine"] == "mujoco"
    assert len(res.t) == round(duration / 1e-3) + 1  # ran to the end: no singularity
    # within a micrometre at the end, and the whole last half second
    assert np.abs(res.p[-1] - target).max() < 1e-6
    assert np.abs(res.p[-500:] - target).max() < 1e-6
    # clear of dynamic singularities all along (the default policy raises below 1e-3)
    assert np.nanmin(np.abs(res.measure)) > 0.03
    # the passive joints moved: the coupling, not a rigid lock, did it
    passive = list(arm.actuation.passive)
    assert np.ptp(res.q[:, passive], axis=0).min() > 5e-3
    assert np.abs(res.tau).max() > 0.1
    # what MuJoCo was given: the motor torque on the active joints, exactly zero on the
    # passive ones, and nothing through MuJoCo's (disabled) actuators
    A = np.array(applied["applied"])
    assert len(A) == len(res.t) - 1
    assert np.all(A[:, passive] == 0.0)
    np.testing.assert_array_equal(A[:, list(arm.actuation.active)], res.tau[:-1])
    assert np.all(np.array(applied["actuator"]) == 0.0)
    # the engine's own record, over every MuJoCo substep; no joint limit was reached
    assert res.meta["max_passive_motor_force"] == 0.0
    assert res.meta["joint_limits_engaged"] == []


def test_driving_mujocos_own_gear_motors_gives_the_same_run(applied):
    arm = load_mjcf(XZ_ARM)
    q0 = static_posture(arm, [0.3, 0.8], 2, -3, 3)
    names = ["hand.x", "hand.z"]
    target = arm.coordinates(names).value(q0) + [0.01, -0.01]
    runs = [simulate_mujoco(arm, CouplingController(arm, names, reference=Step(target)),
                            q0=q0, duration=1.0, substeps=4, drive=drive)
            for drive in ("applied", "actuators")]
    np.testing.assert_allclose(runs[1].q, runs[0].q, atol=1e-11)
    # in the second run the torque went through MuJoCo's motors (ctrl x gear), not applied
    F = np.array(applied["actuator"][len(runs[0].t) - 1:])
    np.testing.assert_allclose(F[:, :2], runs[1].tau[:-1], rtol=1e-13, atol=1e-13)
    assert np.all(F[:, 2] == 0.0)
    assert np.all(np.array(applied["applied"][len(runs[0].t) - 1:]) == 0.0)


def test_mujoco_clamps_ctrlrange_as_the_file_torque_limit_does():
    arm = load_mjcf(XZ_ARM, torque_limit="file")
    for drive in ("applied", "actuators"):
        sim = MujocoSimulator(arm, dt_control=1e-3, drive=drive)
        sim.reset(np.zeros(3))
        sim.step(np.array([80.0, -30.0]))  # beyond 50 and 20 N m
        total = sim.data.qfrc_applied + sim.data.qfrc_actuator
        np.testing.assert_allclose(total[:2], [50.0, -20.0], rtol=1e-14)


def test_contacts_are_off_in_the_engine_unless_asked():
    # the XZ arm's geoms collide (contype 1): the engine disables contacts, as in the model
    arm = load_mjcf(XZ_ARM)
    q = np.array([0.3, -3.0, 1.0])  # folded: the hand's box passes through the upper arm
    on = MujocoSimulator(arm, contacts=True)
    off = MujocoSimulator(arm)
    on.reset(q)
    off.reset(q)
    assert on.data.ncon > 0 and off.data.ncon == 0
    assert mujoco_engine.MujocoSimulator(arm).contacts is False


def test_file_options_timestep_integrator_and_gravity_flag():
    arm = load_mjcf(XZ_ARM)
    sim = MujocoSimulator(arm, dt_control=1e-3, substeps=4)
    assert sim.model.opt.timestep == 2.5e-4
    assert sim.model.opt.integrator == int(mujoco.mjtIntegrator.mjINT_RK4)
    kept = MujocoSimulator(arm, integrator="file")
    assert kept.model.opt.integrator == int(mujoco.mjtIntegrator.mjINT_IMPLICITFAST)
    off = load_mjcf(XZ_ARM.replace('<option gravity="0 0 -9.81"',
                                   '<option><flag gravity="disable"/></option>\n  <option'))
    np.testing.assert_array_equal(off.gravity, 0.0)
    q = np.array([0.3, 0.8, -0.4])
    spring_only = off.bias(q, np.zeros(3))
    np.testing.assert_allclose(spring_only, [0, 0, 0.8 * (-0.4 + np.radians(30))], atol=1e-12)


def test_controlling_the_far_tip_of_a_passive_link_is_unstable():
    # docs/models.md: holding a point beyond the passive link's centre of mass gives it a
    # negative effective inertia about that point, so its damping drives it away
    from passivearm.errors import DynamicSingularityError, NonFiniteError

    arm = urdf_tilted().with_actuation(torque_limit=np.inf)  # unlimited: see it diverge
    q0 = np.array([0.2, 0.05, 1.2])
    names = ["tip.x", "tip.y"]
    target = arm.coordinates(names).value(q0) + [0.02, -0.03]
    ctrl = CouplingController(arm, names, reference=Step(target))
    with pytest.raises((NonFiniteError, DynamicSingularityError)) as e:
        simulate_mujoco(arm, ctrl, q0=q0, duration=4.0, substeps=4)
    run = e.value.result
    assert 0.5 < run.t[-1] < 4.0
    # it grew: the law's demand rises until the stated torque bound (docs/method.md section
    # 5) stops the run, before the state itself diverges
    assert np.abs(run.tau[-1]).max() > 10 * np.abs(run.tau[len(run.t) // 4]).max()
    assert run.status.status in ("diverged", "singular") and not run.achieved
    # with the file's limits (the default) the motors saturate instead: the run returns,
    # far from the target, and says so
    limited = urdf_tilted()
    assert np.all(np.isfinite(limited.actuation.torque_limit_array))
    ctrl = CouplingController(limited, names, reference=Step(target))
    try:
        res = simulate_mujoco(limited, ctrl, q0=q0, duration=4.0, substeps=4)
    except (NonFiniteError, DynamicSingularityError) as stop:
        res = stop.result
    assert not res.achieved
    assert "torque_saturated" in res.status.kinds()


def test_joint_limits_stay_mujocos_and_are_reported():
    # the lift's slide range is +-0.5 m: push it up with 20 N for 0.6 s
    arm = load_mjcf(LIFT_ARM)

    def push(t, q, qd):
        return np.array([0.0, 20.0, 0.0, 0.0])

    q0 = np.array([0.0, 0.3, 0.0, 0.0, 0.0])
    held = simulate_mujoco(arm, push, q0=q0, duration=0.6, substeps=4)
    free = simulate_mujoco(arm, push, q0=q0, duration=0.6, substeps=4, limits=False)
    assert held.meta["joint_limits_engaged"] == ["lift"]
    assert held.q[:, 1].max() < 0.52 and free.q[-1, 1] > 0.6
    assert free.meta["joint_limits_engaged"] == []
