"""URDF arms on Pinocchio: dynamics against closed forms and MuJoCo, kinematics against finite
differences, file options and every bad-input error."""

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    ModelError,
    ModelFileError,
    UnknownNameError,
)
from passivearm.model.urdf import load_urdf  # noqa: E402

RNG_SEED = 7


def link(name, mass, com_x, izz, ixx=1e-4):
    return f"""
  <link name="{name}">
    <inertial><origin xyz="{com_x} 0 0"/><mass value="{mass}"/>
      <inertia ixx="{ixx}" ixy="0" ixz="0" iyy="{izz}" iyz="0" izz="{izz}"/></inertial>
  </link>"""


def joint(name, parent, child, x, *, kind="revolute", axis="0 0 1", extra=""):
    lim = '<limit lower="-7" upper="7" effort="50" velocity="9"/>' if kind == "revolute" else ""
    return f"""
  <joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>
    <origin xyz="{x} 0 0"/><axis xyz="{axis}"/>{lim}{extra}</joint>"""


def robot(body, ext=""):
    return f'<?xml version="1.0"?><robot name="t">{ext}<link name="base"/>{body}</robot>'


TWO_LINK = robot(
    link("l1", 2.0, 0.15, 0.015) + joint("a", "base", "l1", 0.0,
                                           extra='<dynamics damping="2.2" friction="0.3"/>')
    + link("l2", 1.0, 0.15, 0.0075) + joint("b", "l1", "l2", 0.3)
    + '<link name="tip"/>' + joint("tipj", "l2", "tip", 0.3, kind="fixed"))


def closed_form(q, qd, *, m1=2.0, m2=1.0, L=0.3, JM=0.0, D1=0.0):
    """docs/method.md section 6 formulas (the oracle)."""
    phi, psi = q
    phid, psid = qd
    c, s = np.cos(psi), np.sin(psi)
    M = np.array([[m1 * L**2 / 3 + 4 / 3 * m2 * L**2 + m2 * L**2 * c + JM,
                   m2 * L**2 / 3 + 0.5 * m2 * L**2 * c],
                  [m2 * L**2 / 3 + 0.5 * m2 * L**2 * c, m2 * L**2 / 3]])
    b = np.array([-m2 * L**2 * s * phid * psid - 0.5 * m2 * L**2 * s * psid**2 + D1 * phid,
                  0.5 * m2 * L**2 * s * phid**2])
    return M, b


def test_two_link_matches_closed_form_with_friction_and_armature_override():
    arm = load_urdf(TWO_LINK, passive=["b"], armature={"a": 0.24}, friction={"a": 0.0})
    assert arm.joint_names == ("a", "b")
    assert arm.damping.tolist() == [2.2, 0.0]
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4, 4, 2)
        M0, b0 = closed_form(q, qd, JM=0.24, D1=2.2)
        M, b = arm.mass_and_bias(q, qd)
        np.testing.assert_allclose(M, M0, atol=1e-12)
        np.testing.assert_allclose(b, b0, atol=1e-12)


def test_coulomb_friction_from_dynamics_tag_is_regularised_sign_of_velocity():
    arm = load_urdf(TWO_LINK)
    q = np.array([0.3, -0.4])

    def odd(a, v):
        return a.bias(q, np.array([v, 0.0]))[0] - a.bias(q, np.array([-v, 0.0]))[0]

    # friction 0.3 N m flips with the velocity (0.3 tanh(v / 0.01)), damping 2.2 is odd too
    assert odd(arm, 0.1) == pytest.approx(2 * 0.3 * np.tanh(10.0) + 2 * 2.2e-1, abs=1e-12)
    assert odd(arm, 1e-6) == pytest.approx(2 * 0.3 * np.tanh(1e-4) + 2 * 2.2e-6, abs=1e-12)
    assert arm.bias(q, np.zeros(2))[0] == 0.0
    bare = load_urdf(TWO_LINK, friction_velocity=0.0)  # the bare sgn(qd)
    assert odd(bare, 1e-3) == pytest.approx(2 * 0.3 + 2 * 2.2e-3, abs=1e-12)


def test_paper_arm_file_declares_passive_brake_and_rotor_inertia():
    arm = load_urdf(path("arai_tachi.urdf"))
    assert arm.actuation.passive == (1,) and arm.actuation.brakes == (1,)
    assert arm.armature.tolist() == [0.24, 0.0]
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(30):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-4, 4, 2)
        M0, b0 = closed_form(q, qd, JM=0.24, D1=2.2)
        np.testing.assert_allclose(arm.mass_matrix(q), M0, atol=1e-12)
        np.testing.assert_allclose(arm.bias(q, qd), b0, atol=1e-12)


def test_overrides_beat_the_file():
    arm = load_urdf(path("arai_tachi.urdf"), passive=[], armature=[0.5, 0.0],
                    damping={"phi": 1.0})
    assert arm.actuation.passive == ()
    q = np.array([0.2, 0.7])
    M0, b0 = closed_form(q, np.array([1.0, 0.0]), JM=0.5, D1=1.0)
    np.testing.assert_allclose(arm.mass_matrix(q), M0, atol=1e-12)
    np.testing.assert_allclose(arm.bias(q, np.array([1.0, 0.0])), b0, atol=1e-12)


def test_spatial_urdf_agrees_with_mujoco_under_gravity():
    mujoco = pytest.importorskip("mujoco")
    from passivearm.model.mjcf import load_mjcf

    u = load_urdf(path("spatial6_failed.urdf"))
    j = load_mjcf(path("spatial6_failed.xml"))
    m = j.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(30):
        q, qd = rng.uniform(-np.pi, np.pi, 6), rng.uniform(-3, 3, 6)
        d.qpos[:], d.qvel[:] = q, qd
        mujoco.mj_forward(m, d)
        M = np.zeros((6, 6))
        mujoco.mj_fullM(m, d, M)
        np.testing.assert_allclose(u.mass_matrix(q), M, atol=1e-12)
        np.testing.assert_allclose(u.bias(q, qd), d.qfrc_bias - d.qfrc_passive, atol=1e-12)
    # gravity is real: b(q, 0) = dV/dq (finite differences of the potential energy)
    q = rng.uniform(-1, 1, 6)
    h = 1e-6
    grad = [(u.potential_energy(q + h * e) - u.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(6)]
    np.testing.assert_allclose(u.bias(q, np.zeros(6)), grad, atol=1e-7)
    assert np.abs(grad).max() > 1.0


def _fd_check(cs, q, qd, h=1e-6):
    _, J, a = cs.evaluate(q, qd)
    Jfd = np.column_stack([(cs.value(q + h * e) - cs.value(q - h * e)) / (2 * h)
                           for e in np.eye(len(q))])
    afd = (cs.jacobian(q + h * qd) - cs.jacobian(q - h * qd)) @ qd / (2 * h)
    np.testing.assert_allclose(J, Jfd, atol=1e-8)
    np.testing.assert_allclose(a, afd, atol=1e-7)
    return J, a


def test_spatial_frame_jacobian_and_jdot_qd_match_finite_differences():
    arm = load_urdf(path("spatial6_failed.urdf"))
    cs = arm.coordinates(["tool_tip.x", "tool_tip.y", "tool_tip.z", "hand.z", "j4"])
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        J, a = _fd_check(cs, rng.uniform(-2, 2, 6), rng.uniform(-3, 3, 6))
        assert np.abs(a).max() > 1e-3  # Jdot qd is not trivially zero
    np.testing.assert_array_equal(J[4], [0, 0, 0, 1, 0, 0])


def test_planar_angle_is_the_sum_of_joint_angles_and_continuous():
    arm = load_urdf(path("arai_tachi.urdf"))
    cs = arm.coordinates(["link2.angle", "link1.angle", "tip.x"])
    for q in ([0.0, 0.0], [3.0, 0.5], [-2.5, -1.5], [10.0, 4.0]):
        q = np.array(q)
        p, J, a = cs.evaluate(q, np.array([1.0, -2.0]))
        assert p[0] == pytest.approx(q.sum(), abs=1e-12)
        assert p[1] == pytest.approx(q[0], abs=1e-12)
        R = arm.frame_motion(["link2"], q, np.zeros(2))[0].rotation
        assert np.angle(np.exp(1j * p[0])) == pytest.approx(np.arctan2(R[1, 0], R[0, 0]))
        np.testing.assert_array_equal(J[:2], [[1, 1], [1, 0]])
        assert a[:2].tolist() == [0.0, 0.0]


def test_angle_on_a_non_planar_chain_is_refused():
    arm = load_urdf(path("spatial6_failed.urdf"))
    with pytest.raises(UnknownNameError, match="planar"):
        arm.coordinates(["tool.angle"])


# -- bad input ------------------------------------------------------------------------------

def test_missing_file(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_urdf(tmp_path / "nope.urdf")


def test_malformed_xml(tmp_path):
    f = tmp_path / "bad.urdf"
    f.write_text("<robot name='x'><link name='a'></robot>")
    with pytest.raises(ModelFileError, match="bad.urdf"):
        load_urdf(f)


def test_not_a_robot():
    with pytest.raises(ModelFileError, match="<robot>"):
        load_urdf("<mujoco/>")


def test_pinocchio_rejects_a_dangling_joint():
    text = robot(link("l1", 1.0, 0.1, 0.01) + joint("a", "base", "ghost", 0.0))
    with pytest.raises(ModelFileError, match="cannot load URDF"):
        load_urdf(text)


@pytest.mark.parametrize("kind", ["floating", "planar"])
def test_unsupported_joint_types(kind):
    text = robot(link("l1", 1.0, 0.1, 0.01) + joint("slider", "base", "l1", 0.0, kind=kind))
    with pytest.raises(ModelFileError, match="'slider' is " + kind):
        load_urdf(text)


def test_a_joint_without_a_name_is_refused_by_its_type():
    text = robot(link("l1", 1.0, 0.1, 0.01)
                 + joint("a", "base", "l1", 0.0).replace(' name="a"', ""))
    with pytest.raises(ModelFileError, match="<joint type='revolute'> has no name; give every"):
        load_urdf(text)


def test_link_without_inertia():
    text = robot(link("l1", 1.0, 0.1, 0.01) + joint("a", "base", "l1", 0.0)
                 + '<link name="empty"/>' + joint("b", "l1", "empty", 0.2))
    with pytest.raises(ModelFileError, match="'empty' moved by joint 'b' has no inertia"):
        load_urdf(text)


def test_unknown_joint_names():
    with pytest.raises(UnknownNameError, match="'elbow'"):
        load_urdf(TWO_LINK, passive=["elbow"])
    with pytest.raises(UnknownNameError, match="'elbow'"):
        load_urdf(TWO_LINK, damping={"elbow": 1.0})
    ext = '<passivearm><joint name="elbow" passive="true"/></passivearm>'
    with pytest.raises(UnknownNameError, match="'elbow'"):
        load_urdf(robot(link("l1", 1.0, 0.1, 0.01) + joint("a", "base", "l1", 0.0), ext))


def test_bad_extension_values():
    body = link("l1", 1.0, 0.1, 0.01) + joint("a", "base", "l1", 0.0)
    with pytest.raises(ModelFileError, match="true or false"):
        load_urdf(robot(body, '<passivearm><joint name="a" passive="maybe"/></passivearm>'))
    with pytest.raises(ModelFileError, match="not a number"):
        load_urdf(robot(body, '<passivearm><joint name="a" armature="heavy"/></passivearm>'))
    with pytest.raises(ModelError, match="non-negative"):
        load_urdf(robot(body), armature=-1.0)


def test_actuation_errors():
    with pytest.raises(ActuationError, match="brakes"):
        load_urdf(TWO_LINK, passive=["b"], brakes=["a"])
    with pytest.raises(ActuationError, match="all are passive"):
        load_urdf(TWO_LINK, passive=["a", "b"])


def test_unknown_coordinates():
    arm = load_urdf(TWO_LINK)
    with pytest.raises(UnknownNameError, match="'hand'"):
        arm.coordinates(["hand.x"])
    with pytest.raises(UnknownNameError, match="'tip.w'"):
        arm.coordinates(["tip.w"])
    with pytest.raises(ConfigError, match="repeated"):
        arm.coordinates(["tip.x", "tip.x"])


def test_controlled_count_must_match_motors():
    from passivearm.control import CouplingController, Step

    arm = load_urdf(path("arai_tachi.urdf"))
    with pytest.raises(ActuationError, match="1 motor"):
        CouplingController(arm, ["tip.x", "tip.y"], reference=Step([0.3, 0.1]))
