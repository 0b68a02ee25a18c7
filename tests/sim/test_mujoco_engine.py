"""MuJoCo as the second physics engine: closed-loop accuracy on MuJoCo's physics, sample and
hold, zero torque on passive joints, brakes against the built-in constrained simulator."""

import importlib.util

import numpy as np
import pytest

# skip only where MuJoCo is not installed: a MuJoCo that is installed but does not import,
# or an ImportError inside passivearm, fails this file instead of skipping it
if importlib.util.find_spec("mujoco") is None:
    pytest.skip("MuJoCo is not installed (the 'models' extra)", allow_module_level=True)
import mujoco  # noqa: E402, F401  (fails here if MuJoCo is installed but broken)

from passivearm.control import CouplingController, PIDGains, Step  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    NonFiniteError,
)
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.planar import paper_arm  # noqa: E402
from passivearm.sim import BrakeEvent, simulate  # noqa: E402
from passivearm.sim.mujoco_engine import MujocoSimulator, simulate_mujoco  # noqa: E402


@pytest.fixture(scope="module")
def mj():
    return load_mjcf(path("arai_tachi.xml"))


def q_start(branch=+1):
    return paper_arm().inverse_kinematics(0.4, 0.0, branch=branch)


@pytest.mark.parametrize("coord,target", [("tip.y", 0.05), ("tip.x", 0.45)])
def test_step_response_on_mujoco_physics_reaches_target_within_a_micrometre(mj, coord, target):
    # ideal: the controller's model is the plant's own MJCF model
    ctrl = CouplingController(mj, [coord], reference=Step([target]))
    res = simulate_mujoco(mj, ctrl, q0=q_start(), duration=3.0, dt_control=1e-3, substeps=10)
    y = res.coord(coord)
    assert abs(y[-1] - target) < 1e-6
    assert np.abs(res.tau).max() > 0.1  # the motor did work
    # the error follows docs/method.md eq (10): triple pole at -omega,
    # e = e0 (1 + wt - w^2t^2) e^-wt
    w = 10.0
    e0 = target - y[0]
    e_ideal = e0 * (1 + w * res.t - (w * res.t) ** 2) * np.exp(-w * res.t)
    # up to the hold's half-period delay: |e'| dt/2 <= 0.5 m/s * 0.5 ms = 2.5e-4 m here
    np.testing.assert_allclose(target - y, e_ideal, atol=5e-3 * abs(e0))


def test_passive_joint_receives_exactly_zero_torque(mj):
    sim = MujocoSimulator(mj, dt_control=1e-3, substeps=4)
    sim.reset(q_start(), [1.0, -2.0])
    for k in range(50):
        sim.step(np.array([3.0 * np.sin(k / 5)]))
        assert sim.data.qfrc_applied[1] == 0.0
        assert sim.data.qfrc_applied[0] == 3.0 * np.sin(k / 5)
        assert np.all(sim.data.qfrc_actuator == 0.0)  # MuJoCo's actuators are disabled


def test_sample_and_hold_calls_the_controller_once_per_period(mj):
    calls = []

    def f(t, q, qd):
        calls.append(t)
        return np.array([np.cos(3 * t) - 0.5 * qd[0]])

    res = simulate_mujoco(mj, f, q0=q_start(), duration=0.2, dt_control=2e-3, substeps=5)
    np.testing.assert_allclose(calls, 2e-3 * np.arange(101), atol=1e-15)
    assert len(res.t) == 101


def test_open_loop_torque_agrees_with_the_builtin_simulator(mj):
    def f(t, q, qd):
        return np.array([2.0 * np.sin(5 * t) + 0.3 * np.cos(q[1])])

    q0, qd0 = q_start(), np.array([0.5, -1.0])
    a = simulate(paper_arm(), f, q0=q0, qd0=qd0, duration=1.0, dt_control=1e-3, substeps=4)
    b = simulate_mujoco(mj, f, q0=q0, qd0=qd0, duration=1.0, dt_control=1e-3, substeps=4)
    np.testing.assert_allclose(b.q, a.q, atol=1e-10)
    np.testing.assert_allclose(b.qd, a.qd, atol=1e-9)


def test_energy_is_conserved_without_friction_or_torque():
    arm = load_mjcf(path("arai_tachi.xml"), damping=0.0)
    sim = MujocoSimulator(arm, dt_control=1e-3, substeps=2)
    sim.reset([0.3, 1.0], [2.0, -3.0])
    E0 = arm.kinetic_energy(sim.q, sim.qd)
    for _ in range(1000):
        sim.step(np.zeros(1))
    assert arm.kinetic_energy(sim.q, sim.qd) == pytest.approx(E0, rel=1e-9)
    assert abs(sim.q[1] - 1.0) > 0.1  # it moved


def test_brake_lock_and_release_match_the_builtin_constrained_simulator(mj):
    def f(t, q, qd):
        return np.array([1.5 * np.sin(4 * t)])

    schedule = [BrakeEvent(0.3, "psi", True), BrakeEvent(0.8, "psi", False)]
    q0, qd0 = q_start(), np.array([0.5, 2.0])
    a = simulate(paper_arm(), f, q0=q0, qd0=qd0, duration=1.2, dt_control=1e-3, substeps=4,
                 brake_schedule=schedule)
    b = simulate_mujoco(mj, f, q0=q0, qd0=qd0, duration=1.2, dt_control=1e-3, substeps=4,
                        brake_schedule=schedule)
    np.testing.assert_array_equal(a.locked, b.locked)
    np.testing.assert_allclose(b.q, a.q, atol=1e-9)
    np.testing.assert_allclose(b.qd, a.qd, atol=1e-8)
    held = b.locked[:, 1]
    assert held.sum() == 500
    # the locked joint does not move, and it was moving before
    assert np.ptp(b.q[held, 1]) < 1e-9 and np.abs(b.qd[held, 1]).max() < 1e-8
    assert abs(b.qd[np.argmax(held) - 1, 1]) > 0.5
    # the impact conserves the free joint's momentum row (M qd)_phi
    sim = MujocoSimulator(mj, dt_control=1e-3)
    q, qd = np.array([0.3, 1.1]), np.array([0.7, -2.5])
    sim.reset(q, qd)
    sim.set_brakes([False, True])
    pre, post = mj.mass_matrix(q) @ qd, mj.mass_matrix(q) @ sim.qd
    assert post[0] == pytest.approx(pre[0], abs=1e-12) and sim.qd[1] == 0.0
    assert sim.qd[0] != pytest.approx(qd[0], abs=1e-3)  # the lock changed phi's velocity


def test_equality_brake_model_is_mujocos_soft_lock(mj):
    sim = MujocoSimulator(mj, dt_control=1e-3, substeps=4, brake_model="equality")
    sim.reset([0.2, 1.0], [1.0, 0.0], locked=[False, True])
    give = 0.0
    for _ in range(500):
        sim.step(np.array([2.0]))
        give = max(give, abs(sim.q[1] - 1.0))
    assert 1e-7 < give < 1e-3  # held by MuJoCo's soft constraint: close, not exact
    assert abs(sim.q[0] - 0.2) > 0.1
    exact = MujocoSimulator(mj, dt_control=1e-3, substeps=4)  # the default inertia lock
    exact.reset([0.2, 1.0], [1.0, 0.0], locked=[False, True])
    for _ in range(500):
        exact.step(np.array([2.0]))
        assert abs(exact.q[1] - 1.0) < 1e-12
    sim.set_brakes([False, False])
    assert sim.data.eq_active[mj.equality_locks["psi"]] == 0


def test_locked_phase_controller_holds_psi_on_mujoco(mj):
    from passivearm.control import locked_controller

    ctrl = locked_controller(mj, reference=Step([0.8]),
                             gains=PIDGains.critically_damped(10.0, 1))
    res = simulate_mujoco(mj, ctrl, q0=[0.0, 1.2], duration=2.0, locked=[False, True])
    assert abs(res.q[-1, 0] - 0.8) < 1e-6
    assert np.ptp(res.q[:, 1]) < 1e-9


# -- bad input ------------------------------------------------------------------------------

def test_engine_rejects_bad_configuration(mj):
    with pytest.raises(ConfigError, match="MJCF"):
        MujocoSimulator(paper_arm())
    with pytest.raises(ConfigError, match="whole number"):
        MujocoSimulator(mj, dt_control=1e-3, dt=3e-4)
    with pytest.raises(ConfigError, match="integrator"):
        MujocoSimulator(mj, integrator="leapfrog")
    with pytest.raises(ConfigError, match="brake_model"):
        MujocoSimulator(mj, brake_model="glue")
    no_eq = load_mjcf(path("spatial6_failed.xml"), brakes=["j5"])
    with pytest.raises(ConfigError, match="equality"):
        MujocoSimulator(no_eq, brake_model="equality")


def test_engine_rejects_bad_actuation(mj):
    sim = MujocoSimulator(mj)
    sim.reset([0.0, 0.5])
    with pytest.raises(ActuationError, match="no brake"):
        sim.set_brakes([True, False])
    with pytest.raises(ActuationError, match="motors"):
        sim.step(np.zeros(2))
    other = paper_arm(passive=["phi"])
    ctrl = CouplingController(other, ["y"], reference=Step([0.1]))
    with pytest.raises(ActuationError, match="does not match"):
        simulate_mujoco(mj, ctrl, q0=[0.0, 0.5], duration=0.1)


def test_divergence_is_reported_not_reset(mj, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warning to MUJOCO_LOG.TXT in the cwd
    sim = MujocoSimulator(mj, dt_control=1e-3)
    sim.reset([0.0, 0.5])
    with pytest.raises(NonFiniteError, match="diverged"):
        for _ in range(10):
            sim.step(np.array([1e30]))


def test_brake_sequencing_controller_runs_identically_on_mujoco(mj):
    from passivearm.motion import ptp

    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    goal = (0.1, 0.35)
    runs = []
    for engine, plant in ((simulate, arm), (simulate_mujoco, mj)):
        ctrl = ptp.PTPController(arm, goal, q0=q0)
        # whole control periods
        runs.append(engine(plant, ctrl, q0=q0, duration=round(ctrl.plan.duration + 0.3, 3)))
    a, b = runs
    # brake_command drives the brakes on both engines at the same instants
    np.testing.assert_array_equal(a.locked, b.locked)
    assert np.any(a.locked[:, 1]) and not np.all(a.locked[:, 1])
    np.testing.assert_allclose(b.q, a.q, atol=1e-9)
    np.testing.assert_allclose(arm.tip(b.q[-1]), goal, atol=1e-4)


def test_a_servo_in_the_file_on_a_passive_joint_applies_nothing():
    # the file has a stiff position servo on j2; told j2 is passive, the engine must leave it
    # free: MuJoCo's actuators are off, so the run matches the built-in simulator of the model
    xml = """<mujoco><option gravity="0 0 0"/><worldbody>
      <body><joint name="j1" axis="0 0 1"/>
        <inertial pos=".15 0 0" mass="1" diaginertia="1e-4 8e-3 8e-3"/>
        <body pos=".3 0 0"><joint name="j2" axis="0 0 1"/>
          <inertial pos=".1 0 0" mass=".5" diaginertia="1e-4 2e-3 2e-3"/></body></body>
      </worldbody><actuator><motor joint="j1"/><position joint="j2" kp="500"/></actuator>
      </mujoco>"""
    with pytest.warns(UserWarning, match="servo"):
        arm = load_mjcf(xml, passive=["j2"])

    def f(t, q, qd):
        return np.array([0.5 * np.sin(6 * t)])

    res = simulate_mujoco(arm, f, q0=[0.0, 0.4], duration=1.0, substeps=4)
    ref = simulate(arm, f, q0=[0.0, 0.4], duration=1.0, substeps=4)
    np.testing.assert_allclose(res.q, ref.q, atol=1e-10)
    assert res.meta["max_passive_motor_force"] == 0.0
    assert np.ptp(res.q[:, 1]) > 0.05  # j2 swung, against what the servo would have done
