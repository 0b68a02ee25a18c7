"""The arm dynamics in CasADi (passivearm.model.symbolic.linearise) against the plant the
simulator integrates: f(x, u) against ``sim.dynamics.forward_dynamics`` (1e-10), the discrete
map against the engine's own step (``Simulator.step``, 1e-12), and the AD Jacobians A_c, B_c,
A, B against central differences of those (1e-6 relative, measured 1e-9 .. 1e-11), on a
2-link and a 3-link planar arm, a URDF chain (the shipped 6-joint arm, a UR5 when
example-robot-data is installed) and an MJCF chain, with brakes released and locked; the
equilibria; the bad inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("casadi")

import passivearm as pa  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import (  # noqa: E402
    ActuationError,
    ConfigError,
    InputError,
    NotAnEquilibriumError,
    UnknownNameError,
)
from passivearm.model.symbolic.linearise import arm_dynamics  # noqa: E402
from passivearm.sim import Simulator  # noqa: E402
from passivearm.sim.dynamics import forward_dynamics  # noqa: E402

REL = 1e-6  # the brief's bound on the Jacobians' relative error
EPS = 1e-6  # central-difference step (truncation ~ EPS^2, rounding ~ 1e-16 / EPS)
DT, SUB = 0.01, 4


def planar2():
    return pa.PlanarArm([1.0, 0.8], [0.5, 0.4], passive=(1,), gravity=(0.0, -9.81),
                        viscous=[0.05, 0.02], torque_limit=[20.0])


def planar3():
    # rotor inertia, viscous and smooth Coulomb friction (tanh(qd / v)), a braked passive joint
    return pa.PlanarArm([1.0, 0.8, 0.5], [0.5, 0.4, 0.3], passive=(1,), gravity=(0.0, -9.81),
                        rotor_inertia=[0.01, 0.0, 0.005], viscous=[0.05, 0.02, 0.01],
                        coulomb=[0.1, 0.05, 0.02], coulomb_velocity=0.05,
                        torque_limit=[30.0, 30.0])


def spatial6():
    pytest.importorskip("pinocchio")
    return pa.load_urdf(path("spatial6_failed.urdf"))


def ur5():
    pytest.importorskip("pinocchio")
    from passivearm.model.robots import robot_path

    try:
        return pa.load_urdf(robot_path("ur_description/urdf/ur5_robot.urdf"),
                            passive=["wrist_1_joint"])
    except ConfigError:
        pytest.skip("example-robot-data is not installed: pip install -e '.[test]'")


def planar3_mjcf():
    pytest.importorskip("mujoco")
    return pa.load_mjcf(path("planar3_rrp.xml"))


ARMS = {"planar2": planar2, "planar3": planar3, "spatial6-urdf": spatial6, "ur5-urdf": ur5,
        "planar3-mjcf": planar3_mjcf}


def _rel(got, want):
    return float(np.abs(got - want).max() / max(1.0, np.abs(want).max()))


def _plant(arm, locked):
    """The simulator's xdot (free joints' state) and its step, as functions of (x, u)."""
    n, act = arm.n, list(arm.actuation.active)
    free = np.flatnonzero(~locked)
    nf = free.size

    def full(x, q_ref):
        q, qd = q_ref.copy(), np.zeros(n)
        q[free], qd[free] = x[:nf], x[nf:]
        return q, qd

    def xdot(x, u, q_ref):
        q, qd = full(x, q_ref)
        tau = np.zeros(n)
        tau[act] = u
        qdd = forward_dynamics(arm, q, qd, tau, locked)
        return np.concatenate([qd[free], qdd[free]])

    sim = Simulator(arm, dt_control=DT, substeps=SUB, limits=False)

    def step(x, u, q_ref):
        q, qd = full(x, q_ref)
        sim.reset(q, qd, locked=locked)
        q, qd = sim.step(np.asarray(u, float))
        return np.concatenate([q[free], qd[free]])

    return xdot, step


def _fd(g, x, u):
    """Central differences of g(x, u): (dg/dx, dg/du)."""
    Ax = np.column_stack([(g(x + EPS * e, u) - g(x - EPS * e, u)) / (2 * EPS)
                          for e in np.eye(x.size)])
    Bu = np.column_stack([(g(x, u + EPS * e) - g(x, u - EPS * e)) / (2 * EPS)
                          for e in np.eye(u.size)])
    return Ax, Bu


def _check(arm, locked, q_ref, rng, states=2):
    dyn = arm_dynamics(arm, locked, q_ref)
    xdot, step = _plant(arm, dyn.locked)
    worst = 0.0
    for _ in range(states):
        q = q_ref + rng.uniform(-0.5, 0.5, arm.n)
        qd = rng.uniform(-1.0, 1.0, arm.n)
        x = dyn.state(q, qd)
        u = rng.uniform(-2.0, 2.0, dyn.nu)
        np.testing.assert_allclose(dyn.xdot(x, u), xdot(x, u, q_ref), rtol=0,
                                   atol=1e-10 * max(1.0, np.abs(xdot(x, u, q_ref)).max()))
        np.testing.assert_allclose(dyn.step(x, u, DT, SUB), step(x, u, q_ref), rtol=0,
                                   atol=1e-12 * max(1.0, np.abs(x).max()))
        A, B = dyn.jacobians(x, u)
        A_fd, B_fd = _fd(lambda xx, uu: xdot(xx, uu, q_ref), x, u)
        Ad, Bd = dyn.discrete_jacobians(x, u, DT, SUB)
        Ad_fd, Bd_fd = _fd(lambda xx, uu: step(xx, uu, q_ref), x, u)
        errs = [_rel(A, A_fd), _rel(B, B_fd), _rel(Ad, Ad_fd), _rel(Bd, Bd_fd)]
        assert max(errs) < REL, errs
        worst = max(worst, *errs)
    return dyn, worst


@pytest.mark.parametrize("name", list(ARMS))
def test_dynamics_and_jacobians_match_the_simulators_plant(name):
    arm = ARMS[name]()
    rng = np.random.default_rng(7)
    dyn, worst = _check(arm, None, rng.uniform(-1.0, 1.0, arm.n), rng)
    assert dyn.nx == 2 * arm.n and dyn.nu == arm.actuation.r
    assert worst < REL


@pytest.mark.parametrize("name", ["planar3", "planar3-mjcf"])
def test_locked_brake_is_the_constrained_plant(name):
    """A locked passive joint: the state is the free joints' (q_f, qd_f); the map and the
    Jacobians match the simulator run with that brake engaged (qd_L = 0, q_L held)."""
    arm = ARMS[name]()
    j = arm.actuation.brakes[0]
    rng = np.random.default_rng(3)
    q_ref = rng.uniform(-1.0, 1.0, arm.n)
    mask = np.zeros(arm.n, bool)
    mask[j] = True
    dyn, _ = _check(arm, mask, q_ref, rng)
    assert dyn.nx == 2 * (arm.n - 1) and list(dyn.locked) == list(mask)
    q, qd = dyn.joint_state(dyn.state(q_ref, np.ones(arm.n)))
    assert q[j] == q_ref[j] and qd[j] == 0.0
    by_name = arm_dynamics(arm, [arm.joint_names[j]], q_ref)
    np.testing.assert_array_equal(by_name.locked, mask)


def test_rollout_and_mapped_jacobians_are_the_single_steps():
    arm = planar2()
    dyn = arm_dynamics(arm)
    rng = np.random.default_rng(0)
    U = rng.uniform(-3, 3, (12, 1))
    X = dyn.rollout(dyn.state([0.3, -0.2], [0.1, 0.0]), U, DT, SUB)
    assert X.shape == (13, 4)
    for k in range(12):
        np.testing.assert_allclose(X[k + 1], dyn.step(X[k], U[k], DT, SUB), rtol=0, atol=1e-14)
    A, B = dyn.jacobians_along(X, U, DT, SUB)
    for k in (0, 5, 11):
        Ak, Bk = dyn.discrete_jacobians(X[k], U[k], DT, SUB)
        np.testing.assert_allclose(A[k], Ak, rtol=0, atol=1e-14)
        np.testing.assert_allclose(B[k], Bk, rtol=0, atol=1e-14)


def test_equilibria_hold_and_the_unholdable_posture_is_refused():
    arm = planar3()
    dyn = arm_dynamics(arm)
    up = np.array([math.pi / 2, 0.0, 0.0])
    eq = dyn.equilibrium(up)
    # held: zero acceleration in the simulator's plant under u*
    tau = np.zeros(3)
    tau[list(arm.actuation.active)] = eq.u
    np.testing.assert_allclose(forward_dynamics(arm, up, np.zeros(3), tau), 0, atol=1e-12)
    np.testing.assert_allclose(dyn.xdot(eq.x, eq.u), 0, atol=1e-12)
    assert abs(eq.residual[0]) < 1e-12
    # an elbow-bent posture loads the passive joint 1 with gravity: nothing holds it
    bent = np.array([math.pi / 2, 0.4, -0.4])
    with pytest.raises(NotAnEquilibriumError, match="q2"):
        dyn.equilibrium(bent)
    # with its brake locked there, the brake takes that torque
    locked = arm_dynamics(arm, [1], bent)
    eqb = locked.equilibrium(bent)
    _, b = arm.mass_and_bias(bent, np.zeros(3))
    np.testing.assert_allclose(eqb.brake, [b[1]], rtol=1e-12)
    assert abs(eqb.brake[0]) > 0.1
    with pytest.raises(ConfigError, match="locked joints"):
        locked.equilibrium(up)


def test_bad_inputs_are_one_line_errors():
    arm = planar2()
    with pytest.raises(ConfigError, match="q_locked"):
        arm_dynamics(arm, [1])
    with pytest.raises(ActuationError, match="no brake"):
        arm_dynamics(arm, [0], [0.0, 0.0])
    with pytest.raises(UnknownNameError, match="unknown joint"):
        arm_dynamics(arm, ["elbow"], [0.0, 0.0])
    with pytest.raises(InputError, match="booleans"):
        arm_dynamics(arm, [False, True, False], [0.0, 0.0])
    dyn = arm_dynamics(arm)
    with pytest.raises(InputError, match="shape"):
        dyn.xdot([0.0, 0.0], [0.0])
    with pytest.raises(ConfigError, match="substeps"):
        dyn.discrete(0.01, 0)
    with pytest.raises(pa.NonFiniteError):
        dyn.step([0.0, np.nan, 0.0, 0.0], [0.0], 0.01)
