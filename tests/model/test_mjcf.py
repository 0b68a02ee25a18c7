"""MJCF arms on MuJoCo: M and b against MuJoCo's own inverse and forward dynamics, kinematics
against finite differences, actuation from the file, and every bad-input error."""

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ModelFileError,
    UnknownNameError,
)
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.planar import paper_arm  # noqa: E402

RNG_SEED = 11

TWO = """
<mujoco>
  <compiler inertiafromgeom="false"/>
  <worldbody>
    <body name="l1">
      <joint name="a" axis="0 0 1" damping="0.7" armature="0.1" frictionloss="0.2"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="1e-4 0.003 0.003"/>
      <body name="l2" pos="0.2 0 0">
        <joint name="b" axis="0 1 0" damping="0.1"/>
        <inertial pos="0.1 0 0.02" mass="0.5" diaginertia="1e-4 0.002 0.002"/>
        <site name="tip" pos="0.2 0 0"/>
      </body>
    </body>
  </worldbody>
  <actuator><motor joint="a"/></actuator>
</mujoco>"""


def test_mass_and_bias_reproduce_mujoco_inverse_dynamics():
    arm = load_mjcf(TWO, friction=0.0)  # frictionloss is a constraint in MuJoCo: drop it here
    m = arm.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(50):
        q, qd, qdd = (rng.uniform(-3, 3, 2) for _ in range(3))
        M, b = arm.mass_and_bias(q, qd)
        d.qpos[:], d.qvel[:], d.qacc[:] = q, qd, qdd
        mujoco.mj_inverse(m, d)
        # qfrc_inverse = M qdd + bias - passive: MuJoCo's RNE with acceleration
        np.testing.assert_allclose(M @ qdd + b, d.qfrc_inverse, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(M) > 0) and np.allclose(M, M.T, atol=0)


def test_forward_dynamics_matches_mujoco_qacc():
    arm = load_mjcf(TWO, friction=0.0)
    m = arm.model
    d = mujoco.MjData(m)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(30):
        q, qd, tau = rng.uniform(-3, 3, 2), rng.uniform(-3, 3, 2), rng.uniform(-2, 2, 2)
        d.qpos[:], d.qvel[:], d.qfrc_applied[:] = q, qd, tau
        mujoco.mj_forward(m, d)
        M, b = arm.mass_and_bias(q, qd)
        np.testing.assert_allclose(np.linalg.solve(M, tau - b), d.qacc, atol=1e-10)


def test_gravity_and_damping_enter_b():
    arm = load_mjcf(TWO, friction=0.0)
    q = np.array([0.3, 0.4])
    # joint b turns about y, so gravity (-z) loads it: b = dV/dq at rest
    h = 1e-6
    grad = [(arm.potential_energy(q + h * e) - arm.potential_energy(q - h * e)) / (2 * h)
            for e in np.eye(2)]
    np.testing.assert_allclose(arm.bias(q, np.zeros(2)), grad, atol=1e-8)
    assert abs(grad[1]) > 0.1
    # viscous damping 0.7 on joint a, from the file
    db = arm.bias(q, np.array([1.0, 0.0])) - arm.bias(q, np.array([-1.0, 0.0]))
    assert db[0] == pytest.approx(2 * 0.7, abs=1e-12)


def test_frictionloss_enters_b_regularised_below_the_velocity_threshold():
    arm = load_mjcf(TWO)
    assert arm.friction.tolist() == [0.2, 0.0]
    np.testing.assert_array_equal(arm.friction_velocity, [0.01, 0.01])
    q = np.array([0.3, 0.4])

    def fric(a, v):
        viscous = a.damping[0] * v  # the file's damping 0.7 on joint a
        return (a.bias(q, np.array([v, 0.0])) - a.bias(q, np.array([-v, 0.0])))[0] / 2 - viscous

    # moving: the full Coulomb level 0.2 tanh(v / 0.01); resting noise of 4e-8 rad/s: ~1e-6
    assert fric(arm, 0.1) == pytest.approx(0.2 * np.tanh(10.0), rel=1e-12)
    assert fric(arm, 4e-8) == pytest.approx(0.2 * 4e-8 / 0.01, rel=1e-6)
    # threshold 0: the bare sign, a full 0.2 N m for any velocity however small
    bare = load_mjcf(TWO, friction_velocity=0.0)
    assert fric(bare, 1e-9) == pytest.approx(0.2, abs=1e-8)


def test_paper_mjcf_matches_closed_form_model():
    arm = load_mjcf(path("arai_tachi.xml"))
    ref = paper_arm()
    assert arm.joint_names == ref.joint_names
    assert arm.actuation.passive == (1,) and arm.actuation.brakes == (1,)
    rng = np.random.default_rng(RNG_SEED)
    cs, cr = arm.coordinates(["tip.x", "tip.y"]), ref.coordinates(["x", "y"])
    for _ in range(50):
        q, qd = rng.uniform(-np.pi, np.pi, 2), rng.uniform(-5, 5, 2)
        for got, want in zip(arm.mass_and_bias(q, qd), ref.mass_and_bias(q, qd), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-12)
        for got, want in zip(cs.evaluate(q, qd), cr.evaluate(q, qd), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-12)


def test_overrides_change_the_mujoco_model():
    arm = load_mjcf(path("arai_tachi.xml"), armature={"phi": 0.3}, damping=[1.0, 0.5])
    assert arm.model.dof_armature.tolist() == [0.3, 0.0]
    assert arm.damping.tolist() == [1.0, 0.5]
    ref = paper_arm(rotor_inertia=[0.3, 0.0], viscous=[1.0, 0.5])
    q, qd = np.array([0.4, -1.0]), np.array([0.5, 2.0])
    np.testing.assert_allclose(arm.mass_matrix(q), ref.mass_matrix(q), atol=1e-12)
    np.testing.assert_allclose(arm.bias(q, qd), ref.bias(q, qd), atol=1e-12)
    # the original file is untouched by the override
    assert load_mjcf(path("arai_tachi.xml")).armature.tolist() == [0.24, 0.0]


def _fd(cs, q, qd, h=1e-6):
    _, J, a = cs.evaluate(q, qd)
    Jfd = np.column_stack([(cs.value(q + h * e) - cs.value(q - h * e)) / (2 * h)
                           for e in np.eye(len(q))])
    afd = (cs.jacobian(q + h * qd) - cs.jacobian(q - h * qd)) @ qd / (2 * h)
    np.testing.assert_allclose(J, Jfd, atol=1e-8)
    np.testing.assert_allclose(a, afd, atol=1e-7)
    return a


@pytest.mark.parametrize("names", [["tip.x", "tip.y", "tip.z"], ["l2.x", "l2.z", "b"]])
def test_site_and_body_jacobians_match_finite_differences(names):
    arm = load_mjcf(TWO)
    rng = np.random.default_rng(RNG_SEED)
    amax = 0.0
    for _ in range(10):
        a = _fd(arm.coordinates(names), rng.uniform(-2, 2, 2), rng.uniform(-3, 3, 2))
        amax = max(amax, np.abs(a).max())
    assert amax > 1e-2


def test_spatial_arm_jdot_qd_matches_finite_differences():
    arm = load_mjcf(path("spatial6_failed.xml"))
    cs = arm.coordinates(["tool_tip.x", "tool_tip.y", "tool_tip.z", "hand.y", "j6"])
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(10):
        _fd(cs, rng.uniform(-2, 2, 6), rng.uniform(-3, 3, 6))


def test_actuation_from_actuators_and_equality_locks():
    arm = load_mjcf(path("planar3_rpp.xml"))
    assert arm.actuation.active == (0,)
    assert arm.actuation.passive == (1, 2) and arm.actuation.brakes == (1, 2)
    assert set(arm.equality_locks) == {"j2", "j3"}
    # told otherwise: j3 active, only j2 passive, no brakes
    arm2 = load_mjcf(path("planar3_rpp.xml"), passive=["j2"], brakes=[])
    assert arm2.actuation.passive == (1,) and arm2.actuation.brakes == ()


# -- bad input ------------------------------------------------------------------------------

def test_missing_and_malformed_files(tmp_path):
    with pytest.raises(ModelFileError, match="not found"):
        load_mjcf(tmp_path / "none.xml")
    bad = tmp_path / "bad.xml"
    bad.write_text("<mujoco><worldbody><body></mujoco>")
    with pytest.raises(ModelFileError, match="bad.xml"):
        load_mjcf(bad)


@pytest.mark.parametrize("kind", ["ball", "free"])
def test_free_and_ball_joints_are_refused(kind):
    xml = f"""<mujoco><worldbody><body name="b"><joint name="j" type="{kind}"/>
      <geom size="0.1"/></body></worldbody></mujoco>"""
    with pytest.raises(ModelFileError, match=f"'j' is a {kind} joint"):
        load_mjcf(xml)


def test_unnamed_joint_and_massless_body():
    with pytest.raises(ModelFileError, match="no name"):
        load_mjcf("<mujoco><worldbody><body><joint/><geom size='.1'/></body>"
                  "</worldbody></mujoco>")
    with pytest.raises(ModelFileError, match="mass"):
        load_mjcf("<mujoco><worldbody><body><joint name='j'/></body></worldbody></mujoco>")


def test_unknown_names_and_actuation_errors():
    with pytest.raises(UnknownNameError, match="'elbow'"):
        load_mjcf(TWO, passive=["elbow"])
    with pytest.raises(UnknownNameError, match="'elbow'"):
        load_mjcf(TWO, armature={"elbow": 0.1})
    with pytest.raises(ActuationError, match="brakes"):
        load_mjcf(TWO, brakes=["a"])
    arm = load_mjcf(TWO)
    with pytest.raises(UnknownNameError, match="'hand'"):
        arm.coordinates(["hand.z"])
    with pytest.raises(UnknownNameError, match="planar"):
        arm.coordinates(["tip.angle"])


def test_workspace_cache_never_changes_results():
    arm = load_mjcf(path("spatial6_failed.xml"))
    fresh = load_mjcf(path("spatial6_failed.xml"))
    rng = np.random.default_rng(RNG_SEED)
    cs = arm.coordinates(["tool_tip.z", "hand.x"])
    for _ in range(5):
        q, qd = rng.uniform(-2, 2, 6), rng.uniform(-2, 2, 6)
        M, b = arm.mass_and_bias(q, qd)
        arm.potential_energy(q + 0.1)  # moves the workspace without velocities
        p, J, a = cs.evaluate(q, qd)
        M2, b2 = arm.mass_and_bias(q, qd)  # same state again: served from the workspace
        np.testing.assert_array_equal(M, M2)
        np.testing.assert_array_equal(b, b2)
        for got, want in zip((p, J, a), fresh.coordinates(["tool_tip.z", "hand.x"]).evaluate(
                q, qd), strict=True):
            np.testing.assert_array_equal(got, want)
    # a copy with other actuation has its own workspace and the same physics
    other = arm.with_actuation(passive=["j5", "j6"])
    assert other.actuation.passive == (4, 5) and arm.actuation.passive == (4,)
    np.testing.assert_array_equal(other.mass_matrix(q), arm.mass_matrix(q))


def test_actuator_armature_and_damping_count_as_rotor_inertia_and_friction():
    xml = """<mujoco><worldbody><body><joint name="j" axis="0 0 1"/>
      <inertial pos="0.1 0 0" mass="1" diaginertia="1e-3 1e-3 1e-3"/></body></worldbody>
      <actuator><motor joint="j" armature="0.5" damping="0.3"/></actuator></mujoco>"""
    try:
        arm = load_mjcf(xml)
    except ModelFileError:
        pytest.skip("this MuJoCo has no actuator armature/damping")
    # M = I_zz + m c^2 + rotor inertia; b = damping qd
    assert arm.mass_matrix([0.0])[0, 0] == pytest.approx(1e-3 + 1.0 * 0.1**2 + 0.5)
    assert arm.bias([0.0], [2.0])[0] == pytest.approx(0.6)
