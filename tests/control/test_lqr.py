"""LQR and TVLQR (passivearm.control.lqr) on the physics: LQR balances a 3-link planar arm with
a passive joint at its unstable upright equilibrium in the built-in simulator (open loop it
falls), holds an MJCF chain with its brake locked (built-in engine and MuJoCo); TVLQR tracks a
perturbed nominal of a 2-link arm with a passive elbow far better than the open-loop torques
(numbers in the asserts), reproduces the unperturbed nominal exactly and hands over to the top
LQR; the interface contract (bounded torque, no NaN, the brake state) and the bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

import passivearm as pa  # noqa: E402
from passivearm.control.interface import Controller, ControllerStep  # noqa: E402
from passivearm.control.lqr import LQR, TVLQR, LQRMemory, dlqr, tvlqr_gains  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    InputError,
    NonFiniteError,
    NotAnEquilibriumError,
    PlanningError,
)
from passivearm.model.symbolic.linearise import arm_dynamics  # noqa: E402

UP3 = np.array([math.pi / 2, 0.0, 0.0])  # straight up: the passive joint carries no torque


def arm3(passive=(1,), torque_limit=(30.0, 30.0)):
    return pa.PlanarArm([1.0, 0.8, 0.5], [0.5, 0.4, 0.3], passive=passive,
                        gravity=(0.0, -9.81), viscous=[0.02, 0.01, 0.01],
                        torque_limit=list(torque_limit))


def arm2():
    return pa.PlanarArm([1.0, 0.8], [0.5, 0.4], passive=(1,), gravity=(0.0, -9.81),
                        torque_limit=[20.0])


Q3 = [10, 10, 10, 1, 1, 1]


@pytest.mark.parametrize("passive", [(1,), (2,)])
def test_lqr_balances_a_3_link_arm_with_a_passive_joint_upright(passive):
    arm = arm3(passive)
    ctrl = LQR(arm, UP3, dt=1e-3, Q=Q3, R=[1.0, 1.0])
    assert isinstance(ctrl, Controller)
    # the top is unstable (a continuous pole in the right half plane), the closed loop not
    A_c, _ = ctrl.dynamics.jacobians(ctrl.x_goal, ctrl.u_goal)
    assert np.linalg.eigvals(A_c).real.max() > 3.0
    assert np.abs(ctrl.poles).max() < 1.0
    q0 = UP3 + np.array([0.05, -0.08, 0.06])
    run = pa.simulate(arm, ctrl, q0=q0, duration=4.0, dt_control=1e-3)
    np.testing.assert_allclose(run.q[-1], UP3, atol=1e-4)
    np.testing.assert_allclose(run.qd[-1], 0.0, atol=1e-4)
    assert np.all(np.abs(run.tau) <= arm.actuation.torque_limit_array)
    assert run.memory.k == 0 and run.memory.cost < 1e-8
    # open loop (the holding torque u* alone) the same start falls over
    u_hold = ctrl.u_goal.copy()
    fall = pa.simulate(arm, lambda t, q, qd: u_hold, q0=q0, duration=1.5, dt_control=1e-3)
    assert np.abs(fall.q[-1] - UP3).max() > 1.0


def test_lqr_torque_is_clipped_to_the_motors_limits_and_never_nan():
    arm = arm3(torque_limit=(4.0, 2.0))
    ctrl = LQR(arm, UP3, dt=1e-3, Q=Q3)
    tau, memory, mu = ctrl.compute(0.0, UP3 + 0.8, np.full(3, 5.0), ctrl.reset())
    np.testing.assert_array_equal(np.abs(tau), [4.0, 2.0])
    assert math.isnan(mu) and memory.cost > 0
    # an angle a full turn away is the same posture (the errors are wrapped)
    near = ctrl.compute(0.0, UP3 + [0.01, 0, 0], np.zeros(3), None).tau
    turned = ctrl.compute(0.0, UP3 + [0.01 + 2 * math.pi, -2 * math.pi, 0], np.zeros(3),
                          None).tau
    np.testing.assert_allclose(turned, near, rtol=0, atol=1e-12)
    with pytest.raises(NonFiniteError):
        ctrl.compute(0.0, [np.nan, 0, 0], np.zeros(3), None)
    with pytest.raises(ActuationError, match="brakes locked"):
        ctrl.compute(0.0, UP3, np.zeros(3), None, locked=[False, True, False])
    # the Stepper form works on it as on any controller
    step = ControllerStep(ctrl)
    np.testing.assert_array_equal(step.step(0.0, UP3 + 0.8, np.full(3, 5.0)), tau)


def test_lqr_with_a_locked_brake_holds_an_mjcf_chain_on_both_engines():
    """planar3_rrp.xml: a horizontal arm (gravity along -z does no work), j3 passive with a
    brake; locked, the LQR holds a posture from an offset on the built-in engine and on
    MuJoCo."""
    pytest.importorskip("mujoco")
    from passivearm.sim.mujoco_engine import simulate_mujoco

    arm = pa.load_mjcf(path("planar3_rrp.xml"))
    q = np.array([0.4, -0.6, 0.3])
    ctrl = LQR(arm, q, dt=2e-3, locked=["j3"], Q=[100, 100, 1, 1])
    assert ctrl.dynamics.nx == 4
    q0 = q + np.array([0.1, -0.1, 0.0])
    for run in (pa.simulate, simulate_mujoco):
        res = run(arm, ctrl, q0=q0, duration=2.0, dt_control=2e-3, locked=["j3"])
        np.testing.assert_allclose(res.q[-1], q, atol=1e-4)
        assert np.all(res.locked[:, 2])


def test_lqr_balances_a_ur5_standing_up_with_its_wrist_1_motor_failed():
    """A URDF chain (UR5, example-robot-data): every link straight up, wrist_1 passive (no
    brake); unstable (continuous poles up to 9.5 1/s), open loop it falls; the LQR of the
    five motors brings it back from a 0.02-0.03 rad offset of every joint (the wrist_3 mode is
    slow: the error halves about every 0.8 s)."""
    pytest.importorskip("pinocchio")
    from passivearm.errors import ConfigError
    from passivearm.model.robots import robot_path

    try:
        ur5 = robot_path("ur_description/urdf/ur5_robot.urdf")
    except ConfigError:
        pytest.skip("example-robot-data is not installed: pip install -e '.[test]'")
    arm = pa.load_urdf(ur5, passive=["wrist_1_joint"])
    up = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])
    ctrl = LQR(arm, up, dt=2e-3, Q=[100.0] * 6 + [1.0] * 6, R=[1.0] * 5)
    A_c, _ = ctrl.dynamics.jacobians(ctrl.x_goal, ctrl.u_goal)
    assert np.linalg.eigvals(A_c).real.max() > 9.0
    q0 = up + np.array([0.02, -0.02, 0.02, 0.03, 0.02, 0.02])
    run = pa.simulate(arm, ctrl, q0=q0, duration=4.0, dt_control=2e-3)
    err = np.abs(run.q - up).max(axis=1)
    assert err[-1] < 0.05 and err[-1] < 0.25 * err[1000]  # t = 4 s against t = 2 s
    assert np.all(np.abs(run.tau) <= arm.actuation.torque_limit_array)
    u_hold = ctrl.u_goal.copy()
    fall = pa.simulate(arm, lambda t, q, qd: u_hold, q0=q0, duration=1.0, dt_control=2e-3)
    assert np.abs(fall.q[-1] - up).max() > 0.5


def _nominal(arm, dt, substeps, N):
    """A 2 s swing of the 2-link arm under a sinusoidal shoulder torque, on the map."""
    dyn = arm_dynamics(arm)
    t = np.arange(N) * dt
    U = (4.0 * np.sin(math.pi * t))[:, None]
    X = dyn.rollout(dyn.state([-math.pi / 2, 0.0]), U, dt, substeps)
    return dyn, X, U


class OpenLoop:
    """The nominal torques alone (u_k in period k)."""

    def __init__(self, arm, U, dt):
        self.arm, self.U, self.dt = arm, U, dt

    def reset(self):
        return None

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        k = min(int(math.floor(t / self.dt + 1e-9)), len(self.U) - 1)
        return pa.ControlOutput(self.U[k].copy(), None, math.nan)


def test_tvlqr_tracks_a_perturbed_nominal_far_better_than_open_loop():
    arm = arm2()
    dt, sub, N = 0.01, 4, 200
    dyn, X, U = _nominal(arm, dt, sub, N)
    ctrl = TVLQR(arm, X, U, dt=dt, substeps=sub, Q=[100, 100, 1, 1], R=[0.1], dynamics=dyn)
    assert ctrl.K.shape == (N, 1, 4) and ctrl.P.shape == (N + 1, 4, 4)
    # unperturbed, the simulator follows the nominal exactly (the map is its plant)
    run = pa.simulate(arm, ctrl, q0=X[0, :2], duration=N * dt, dt_control=dt, substeps=sub)
    np.testing.assert_allclose(np.hstack([run.q, run.qd]), X, rtol=0, atol=1e-9)
    np.testing.assert_allclose(run.tau[:N], U, rtol=0, atol=1e-8)
    # perturbed start (0.1, -0.15 rad), on the nominal plant and on one with the elbow link
    # 10 % heavier than the model the gains come from
    dq = np.array([0.1, -0.15])
    for plant in (arm, arm.replace(masses=[1.0, 0.88])):
        err = {}
        for name, c in (("tvlqr", ctrl), ("open", OpenLoop(arm, U, dt))):
            r = pa.simulate(plant, c, q0=X[0, :2] + dq, duration=N * dt, dt_control=dt,
                            substeps=sub)
            e = r.q - X[:, :2]
            err[name] = (np.sqrt(np.mean(e ** 2)), np.abs(e[-1]).max())
        # measured: rms 0.033 vs 0.13-0.17 rad, final 0.011-0.047 vs 0.43-0.60 rad
        assert err["tvlqr"][0] < 0.3 * err["open"][0], err
        assert err["tvlqr"][1] < 0.15 * err["open"][1], err
        assert err["open"][1] > 0.3  # the perturbation matters open loop


def test_tvlqr_hands_over_to_the_final_lqr_and_its_riccati_is_the_lqr_one():
    arm = arm3()
    dt = 1e-3
    top = LQR(arm, UP3, dt=dt, Q=Q3)
    N = 50
    X = np.tile(top.x_goal, (N + 1, 1))
    U = np.tile(top.u_goal, (N, 1))
    ctrl = TVLQR(arm, X, U, dt=dt, Q=Q3, final=top, dynamics=top.dynamics)
    # along the equilibrium from P_N = P the recursion stays at the Riccati fixed point
    np.testing.assert_allclose(ctrl.P[0], top.P, rtol=1e-9)
    np.testing.assert_allclose(ctrl.K[0], top.K, rtol=1e-9)
    q, qd = UP3 + 0.01, np.zeros(3)
    out = ctrl.compute(N * dt, q, qd, ctrl.reset())
    assert out.memory == LQRMemory(N, top.compute(0.0, q, qd, None).memory.cost)
    np.testing.assert_array_equal(out.tau, top.compute(0.0, q, qd, None).tau)
    assert ctrl.compute(0.5 * dt, q, qd, None).memory.k == 0
    assert ctrl.compute((N - 1) * dt, q, qd, None).memory.k == N - 1
    run = pa.simulate(arm, ctrl, q0=UP3 + [0.03, -0.03, 0.02], duration=3.0, dt_control=dt)
    np.testing.assert_allclose(run.q[-1], UP3, atol=1e-4)


def test_dlqr_solves_the_riccati_equation_and_tvlqr_gains_converge_to_it():
    rng = np.random.default_rng(2)
    A = np.eye(4) + 0.05 * rng.normal(size=(4, 4))
    B = rng.normal(size=(4, 2))
    Q, R = np.diag([3.0, 2.0, 1.0, 0.5]), np.diag([0.5, 2.0])
    K, P = dlqr(A, B, Q, R)
    res = A.T @ P @ A - A.T @ P @ B @ np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A) + Q - P
    assert np.abs(res).max() < 1e-10 * np.abs(P).max()
    Ks, _ = tvlqr_gains(np.tile(A, (1500, 1, 1)), np.tile(B, (1500, 1, 1)), Q, R, Q)
    np.testing.assert_allclose(Ks[0], K, rtol=1e-8)


def test_an_unstabilisable_linearisation_is_refused():
    """Without gravity or friction, at rest the two motors reach only a 4-dimensional part of
    the 6-dimensional state (qdd = M^-1 S u spans 2 directions): no stabilising Riccati
    solution, PlanningError; with the passive joint's brake locked it is a fully actuated
    arm and the LQR exists."""
    arm = pa.PlanarArm([1.0, 0.8, 0.5], [0.5, 0.4, 0.3], passive=(1,))
    with pytest.raises(PlanningError, match="stabilising"):
        LQR(arm, [0.3, 0.2, -0.1], dt=1e-3)
    ctrl = LQR(arm, [0.3, 0.2, -0.1], dt=1e-3, locked=[1])
    assert np.abs(ctrl.poles).max() < 1.0


def test_bad_inputs_are_one_line_errors():
    arm = arm3()
    with pytest.raises(NotAnEquilibriumError, match="q2"):
        LQR(arm, [math.pi / 2, 0.5, 0.0])
    with pytest.raises(InputError, match="shape"):
        LQR(arm, UP3, Q=[1.0, 2.0])
    with pytest.raises(pa.ConfigError, match="positive definite"):
        LQR(arm, UP3, R=[1.0, 0.0])
    with pytest.raises(pa.ConfigError, match="beyond the limits"):
        LQR(arm3(torque_limit=(1.0, 1.0)), [0.0, -math.pi / 2, 0.0])  # link 1 horizontal
    with pytest.raises(InputError, match="shape"):
        TVLQR(arm, np.zeros((3, 6)), np.zeros((3, 2)))
    with pytest.raises(InputError, match="must be an LQR"):
        TVLQR(arm, np.zeros((3, 6)), np.zeros((2, 2)), final="lqr")
    for msg in ("positive definite", "beyond the limits", "shape"):
        assert "\n" not in msg


def test_without_casadi_import_works_and_building_one_names_the_extra():
    import subprocess
    import sys

    code = ("import sys\nsys.modules['casadi'] = None\n"
            "import passivearm as pa\nfrom passivearm.control import LQR\n"
            "from passivearm.errors import MissingDependencyError\n"
            "arm = pa.PlanarArm([1.0, 1.0], [1.0, 1.0], passive=(1,), gravity=(0, -9.81))\n"
            "try:\n    LQR(arm, [1.5707963267948966, 0.0])\n"
            "except MissingDependencyError as e:\n    print(e)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=300)
    assert out.returncode == 0, out.stderr
    assert "needs the 'codegen' extra" in out.stdout and out.stdout.count("\n") == 1
