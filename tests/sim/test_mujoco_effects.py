"""MuJoCo runs the effects the built-in engine runs: the velocity estimators, and a perturbed
URDF arm's model error carried into its MuJoCo plant (never silently nominal)."""

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("pinocchio")

from passivearm.control import CouplingController, Step  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import ModelError  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.perturb import perturb  # noqa: E402
from passivearm.model.planar import paper_arm  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.sim import simulate  # noqa: E402
from passivearm.sim.effects import Sensor  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402

#: link error of the perturbed arms: every link heavier, its centre nearer the joint, its
#: inertia larger, the first joint's viscous damping larger
ERROR = {"mass": 1.25, "com": 0.9, "inertia": 1.4, "damping": 1.5}


@pytest.fixture(scope="module")
def urdf():
    return load_urdf(path("arai_tachi.urdf"))


@pytest.mark.parametrize("velocity", ["difference", "kalman"])
def test_velocity_estimators_run_on_mujoco_as_on_the_built_in_engine(velocity):
    arm = paper_arm()
    mj = load_mjcf(path("arai_tachi.xml"))
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    sensor = Sensor(velocity=velocity, resolution=2 * np.pi / 2**16)
    a = simulate(arm, ctrl, q0=q0, duration=0.8, sensor=sensor, log=[])
    b = simulate_mujoco(mj, ctrl, q0=q0, duration=0.8, sensor=sensor, log=[])
    # the estimate is what the controller saw: not the true velocity
    assert np.abs(b.signals["qd_meas"][5:] - b.qd[5:]).max() > 1e-6
    # both engines integrate the same arm (RK4, 1 ms): the same run to 1e-6 rad
    np.testing.assert_allclose(b.q, a.q, atol=1e-6)
    assert abs(arm.tip(b.q[-1])[1] - 0.05) < 1e-3


@pytest.mark.parametrize("name", ["arai_tachi.urdf", "spatial6_failed.urdf"])
def test_a_perturbed_urdf_arm_carries_its_model_error_into_its_mujoco_plant(name):
    arm = load_urdf(path(name))
    plant = perturb(arm, ERROR)
    twin, nominal = plant.to_mujoco(), arm.to_mujoco()
    rng = np.random.default_rng(1)
    for _ in range(4):
        q, qd = rng.uniform(-2, 2, arm.n), rng.uniform(-1, 1, arm.n)
        # MuJoCo's M and b of the twin are the perturbed Pinocchio arm's (spatial6: a link
        # fixed to the last one, merged into its joint's body as Pinocchio merges it)
        np.testing.assert_allclose(twin.mass_matrix(q), plant.mass_matrix(q), atol=1e-12)
        np.testing.assert_allclose(twin.bias(q, qd), plant.bias(q, qd), atol=1e-11)
        assert np.abs(nominal.mass_matrix(q) - twin.mass_matrix(q)).max() > 1e-3
    np.testing.assert_allclose(twin.model.dof_damping, plant.damping)
    # factors compose: perturbing the perturbed arm again multiplies them
    twice = perturb(plant, {"mass": 0.8}).to_mujoco()
    once = perturb(arm, {**ERROR, "mass": 1.25 * 0.8}).to_mujoco()
    q = rng.uniform(-2, 2, arm.n)
    np.testing.assert_allclose(twice.mass_matrix(q), once.mass_matrix(q), atol=1e-12)


def test_both_engines_run_a_perturbed_urdf_arm_with_an_estimator_alike(urdf):
    plant = perturb(urdf, ERROR)
    q0 = paper_arm().inverse_kinematics(0.4, 0.0, branch=+1)
    # the controller holds the nominal model: model error plus a Kalman velocity estimate
    ctrl = CouplingController(urdf, ["tip.y"], reference=Step([0.05]))
    sensor = Sensor(velocity="kalman", resolution=2 * np.pi / 2**16)
    a = simulate(plant, ctrl, q0=q0, duration=0.5, sensor=sensor, log=["tip.y"])
    b = simulate_mujoco(plant, ctrl, q0=q0, duration=0.5, sensor=sensor, log=["tip.y"])
    # the same trajectory to 1e-6 rad (Pinocchio's M, b against MuJoCo's, both RK4 at 1 ms)
    np.testing.assert_allclose(b.q, a.q, atol=1e-6)
    np.testing.assert_allclose(b.tau, a.tau, atol=1e-4)
    # and the error is in the MuJoCo run: the nominal plant moves differently
    c = simulate_mujoco(urdf, ctrl, q0=q0, duration=0.5, sensor=sensor, log=["tip.y"])
    assert np.abs(c.q - b.q).max() > 1e-3


def test_an_mjcf_arm_cannot_be_perturbed_and_says_so():
    with pytest.raises(ModelError, match="perturb supports planar and URDF arms"):
        perturb(load_mjcf(path("arai_tachi.xml")), {"mass": 1.2})
