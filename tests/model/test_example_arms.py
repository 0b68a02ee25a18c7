"""Every shipped example arm loads and runs the coupling controller: the controlled
coordinates follow a step while the passive links move as the coupling dictates, and passive
joints get no motor torque."""

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.control import CouplingController, Step  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import ModelFileError  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.planar import PlanarArm, paper_arm  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.sim import simulate  # noqa: E402
from passivearm.sim.mujoco_engine import MujocoSimulator, simulate_mujoco  # noqa: E402


def step_run(arm, names, q0, dy, *, engine, **kw):
    y0 = arm.coordinates(names).value(np.asarray(q0, float))
    ctrl = CouplingController(arm, names, reference=Step(y0 + dy))
    run = simulate_mujoco if engine == "mujoco" else simulate
    res = run(arm, ctrl, q0=q0, duration=3.0, log=names, **kw)
    return res, y0 + dy


def test_shipped_files_are_listed_and_unknown_ones_refused():
    for name in ("arai_tachi.urdf", "arai_tachi.xml", "planar3_rrp.xml", "planar3_rpp.xml",
                 "spatial6_failed.xml", "spatial6_failed.urdf"):
        assert path(name).is_file()
    with pytest.raises(ModelFileError, match="arai_tachi.xml"):
        path("nope.xml")


def test_paper_arm_urdf_on_the_builtin_simulator():
    arm = load_urdf(path("arai_tachi.urdf"))
    q0 = paper_arm().inverse_kinematics(0.4, 0.0)
    res, target = step_run(arm, ["tip.y"], q0, np.array([0.05]), engine="builtin",
                           dt_control=1e-3, substeps=2)
    assert abs(res.p[-1, 0] - target[0]) < 1e-6
    assert np.ptp(res.q[:, 1]) > 0.1  # the passive joint moved to make it happen


def test_planar3_rrp_file_is_the_closed_form_three_link_arm():
    arm = load_mjcf(path("planar3_rrp.xml"))
    ref = PlanarArm([1.5, 1.0, 0.5], [0.3, 0.25, 0.2], rotor_inertia=[0.05, 0.02, 0.0],
                    viscous=[0.5, 0.2, 0.0], passive=[2])
    rng = np.random.default_rng(3)
    for _ in range(20):
        q, qd = rng.uniform(-3, 3, 3), rng.uniform(-3, 3, 3)
        for got, want in zip(arm.mass_and_bias(q, qd), ref.mass_and_bias(q, qd), strict=True):
            np.testing.assert_allclose(got, want, atol=1e-10)


def test_planar3_rrp_controls_the_tip_with_a_passive_third_link():
    arm = load_mjcf(path("planar3_rrp.xml"))
    assert arm.actuation.passive == (2,) and arm.actuation.brakes == (2,)
    res, target = step_run(arm, ["tip.x", "tip.y"], [0.0, 0.8, 0.8], np.array([0.0, 0.03]),
                           engine="mujoco", substeps=2)
    np.testing.assert_allclose(res.p[-1], target, atol=1e-6)
    assert res.tau.shape[1] == 2
    assert np.ptp(res.q[:, 2]) > 0.1


def test_planar3_rpp_one_motor_turns_the_last_link():
    arm = load_mjcf(path("planar3_rpp.xml"))
    assert arm.actuation.active == (0,)
    res, target = step_run(arm, ["link3.angle"], [0.0, 0.8, 0.8], np.array([0.1]),
                           engine="mujoco", substeps=2)
    assert abs(res.p[-1, 0] - target[0]) < 1e-6
    assert np.ptp(res.q[:, 1]) > 0.05 and np.ptp(res.q[:, 2]) > 0.05  # both passive moved


SPATIAL = ["hand.x", "hand.y", "hand.z", "j4", "j6"]
Q0_SPATIAL = [0.2, -0.6, 1.4, 0.1, 0.5, 0.0]


def test_spatial6_controls_five_coordinates_while_the_failed_joint_swings():
    arm = load_mjcf(path("spatial6_failed.xml"))
    assert arm.actuation.passive == (4,) and arm.actuation.brakes == ()
    dy = np.array([0.03, -0.02, 0.04, 0.0, 0.0])
    errs = []
    for dt in (1e-3, 5e-4):
        res, target = step_run(arm, SPATIAL, Q0_SPATIAL, dy, engine="mujoco",
                               dt_control=dt)
        errs.append(np.abs(res.p[-200:] - target).max())
        assert np.ptp(res.q[:, 4]) > 0.3  # the failed wrist swings under gravity
    # the pendulum keeps swinging, so the hold leaves an O(dt) ripple, halving with dt
    assert errs[0] < 2e-5
    assert errs[1] / errs[0] == pytest.approx(0.5, abs=0.1)


def test_spatial6_passive_joint_gets_no_torque_and_urdf_twin_agrees():
    arm = load_mjcf(path("spatial6_failed.xml"))
    twin = load_urdf(path("spatial6_failed.urdf"))
    assert twin.actuation == arm.actuation
    q0 = np.array(Q0_SPATIAL)
    y0 = twin.coordinates(SPATIAL).value(q0)
    # the controller believes the URDF (Pinocchio) model; the plant is MuJoCo
    ctrl = CouplingController(twin, SPATIAL, reference=Step(y0 + 0.02 * np.eye(5)[2]))
    sim = MujocoSimulator(arm, dt_control=1e-3)
    sim.reset(q0)
    memory = ctrl.reset()
    for k in range(300):
        tau, memory, _ = ctrl.compute(k * 1e-3, sim.q, sim.qd, memory)
        sim.step(tau)
        assert sim.data.qfrc_applied[4] == 0.0
    # after 0.3 s the error is docs/method.md eq (10)'s e0 (1 + wt - w^2 t^2) e^-wt, w = 10 rad/s
    t, w, e0 = 0.3, 10.0, 0.02
    e_ideal = e0 * (1 + w * t - (w * t) ** 2) * np.exp(-w * t)
    z = twin.coordinates(["hand.z"]).value(sim.q)[0]
    assert (y0[2] + e0) - z == pytest.approx(e_ideal, abs=5e-3 * e0)  # hold delay
