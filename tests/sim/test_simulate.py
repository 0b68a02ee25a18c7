"""The simulator: energy, work, brakes, closed-loop error dynamics (eq 10), the paper's step
responses, results on disk, bad input."""

import numpy as np
import pytest

from passivearm import (
    BrakeEvent,
    ConfigError,
    CouplingController,
    NonFiniteError,
    PIDGains,
    PlanarArm,
    SimResult,
    Simulator,
    Step,
    paper_arm,
    simulate,
)
from passivearm.errors import ActuationError
from passivearm.sim import brake_impact


def frictionless_paper_arm(**kw):
    return paper_arm(viscous=[0.0, 0.0], **kw)


@pytest.mark.parametrize("arm", [
    frictionless_paper_arm(),
    PlanarArm([1.0, 0.7, 0.4], [0.4, 0.3, 0.2], passive=[1, 2]),
], ids=["paper", "3link"])
def test_unforced_run_conserves_energy(arm):
    """Relative energy drift of a 10 s unforced run at 1 ms RK4 below 1e-10."""
    q0 = np.linspace(0.3, 1.1, arm.n)
    qd0 = np.linspace(1.0, -1.5, arm.n)
    res = simulate(arm, lambda t, q, qd: np.zeros(arm.actuation.r), q0=q0, qd0=qd0,
                   duration=10.0, log=[])
    E = np.array([arm.kinetic_energy(q, qd) for q, qd in zip(res.q, res.qd, strict=True)])
    assert np.max(np.abs(E - E[0])) / E[0] < 1e-10
    assert np.ptp(res.q[:, -1]) > 1.0  # it really moved


def test_work_of_held_torque_equals_energy_gain():
    """dE/dt = qd . S_a^T tau: with tau held over each period, E(T) - E(0) = sum tau_k dq_a."""
    arm = frictionless_paper_arm()
    rng = np.random.default_rng(2)
    taus = 1.0 + rng.uniform(-1, 1, 2001)
    res = simulate(arm, lambda t, q, qd: taus[[int(round(t * 1000))]], q0=[0.1, 1.0],
                   duration=2.0, log=[])
    E = np.array([arm.kinetic_energy(q, qd) for q, qd in zip(res.q, res.qd, strict=True)])
    work = np.sum(res.tau[:-1, 0] * np.diff(res.q[:, 0]))
    assert E[-1] - E[0] == pytest.approx(work, rel=1e-9)
    assert abs(work) > 1e-2


def test_locked_joint_stays_locked_and_arm_is_fully_actuated():
    arm = paper_arm()
    q0 = np.array([0.2, 1.3])
    res = simulate(arm, lambda t, q, qd: np.array([3.0 * np.sin(5 * t)]), q0=q0,
                   duration=1.0, locked=["psi"], log=[])
    assert np.all(res.q[:, 1] == 1.3) and np.all(res.qd[:, 1] == 0.0)
    assert np.ptp(res.q[:, 0]) > 0.05
    assert res.locked[:, 1].all()


def test_engaging_a_brake_is_an_impact_that_keeps_free_momentum():
    arm = paper_arm()
    rng = np.random.default_rng(4)
    locked = np.array([False, True])
    for _ in range(20):
        q = rng.uniform(-np.pi, np.pi, 2)
        qd = rng.uniform(-3, 3, 2)
        qd_plus = brake_impact(arm, q, qd, locked)
        M = arm.mass_matrix(q)
        assert qd_plus[1] == 0.0
        assert (M @ qd_plus)[0] == pytest.approx((M @ qd)[0], rel=1e-13)
        assert arm.kinetic_energy(q, qd_plus) <= arm.kinetic_energy(q, qd) + 1e-15


def test_brake_schedule_locks_and_releases():
    arm = paper_arm()
    res = simulate(arm, lambda t, q, qd: np.array([2.0]), q0=[0.0, 1.0], duration=1.0,
                   brake_schedule=[BrakeEvent(0.3, "psi", True), BrakeEvent(0.7, "psi", False)],
                   log=[])
    held = (res.t >= 0.3) & (res.t < 0.7)
    assert res.locked[held, 1].all() and not res.locked[~held, 1].any()
    assert np.ptp(res.q[held, 1]) == 0.0 and res.qd[held, 1].max() == 0.0
    assert np.ptp(res.q[res.t < 0.3, 1]) > 1e-3  # coupling moved psi before the lock


def test_closed_loop_error_obeys_eq10():
    """With the law fed eq (9), e = y_d - y follows edd + K_v ed + K_p e = 0; for a double
    pole at -w from rest: e(t) = e0 (1 + w t) exp(-w t). The sample-and-hold error shrinks
    with the control period."""
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    w, e0 = 8.0, 0.02
    devs = []
    for dt in (1e-3, 1e-4):
        ctrl = CouplingController(arm, ["y"], reference=Step([e0]),
                                  gains=PIDGains.critically_damped(w, integral=False))
        res = simulate(arm, ctrl, q0=q0, duration=1.0, dt_control=dt, log=["y"])
        e = e0 - res.coord("y")
        exact = e0 * (1 + w * res.t) * np.exp(-w * res.t)
        devs.append(np.max(np.abs(e - exact)) / e0)
    assert devs[0] < 1e-2
    assert devs[1] < devs[0] / 5


@pytest.mark.parametrize("branch", [+1, -1])
@pytest.mark.parametrize("ctrl, target", [("y", 0.05), ("x", 0.45)])
def test_paper_step_responses_converge(branch, ctrl, target):
    """docs/method.md section 6, Fig. 4, from both IK branches. 2 s: on the psi < 0 branch with y
    controlled the compensating x keeps drifting (the passive joint never comes to rest) and
    crosses the dynamic singularity near t = 2.6 s (see the next test)."""
    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=branch)
    c = CouplingController(arm, [ctrl], reference=Step([target]))
    res = simulate(arm, c, q0=q0, duration=2.0)
    y = res.coord(ctrl)
    assert abs(y[-1] - target) < 1e-6
    other = res.coord("x" if ctrl == "y" else "y")
    assert abs(other[-1] - other[0]) > 1e-3  # the compensating coordinate moved
    assert np.all(np.isfinite(res.tau))
    assert np.abs(res.measure).min() > 1e-3


def test_compensating_drift_reaches_the_singular_set_on_one_branch():
    """y controlled from the psi < 0 posture: y settles but x drifts into the singular set; the
    'raise' policy stops there, and 'damped' passes through with a bounded excursion."""
    from passivearm import SingularityPolicy
    from passivearm.errors import DynamicSingularityError

    arm = paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=-1)
    with pytest.raises(DynamicSingularityError) as e:
        simulate(arm, CouplingController(arm, ["y"], reference=Step([0.05])), q0=q0,
                 duration=4.0)
    run = e.value.result  # the run up to the singularity is kept
    assert 2.0 < run.t[-1] < 3.0 and np.all(np.isfinite(run.q))
    pol = SingularityPolicy("damped", threshold=0.01, damping=0.05)
    res = simulate(arm, CouplingController(arm, ["y"], reference=Step([0.05]), policy=pol),
                   q0=q0, duration=4.0)
    assert np.sign(res.measure[0]) != np.sign(res.measure[-1])  # crossed
    err = np.abs(res.coord("y") - 0.05)
    assert err[res.t > 2.4].max() < 1e-3 and err[-1] < 1e-6


def test_result_roundtrips_through_csv_and_npz(tmp_path):
    arm = paper_arm()
    c = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, c, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.2)
    for name in ("run.csv", "run.npz"):
        back = SimResult.load(res.to_csv(tmp_path / name) if name.endswith("csv")
                              else res.to_npz(tmp_path / name))
        np.testing.assert_allclose(back.q, res.q, rtol=1e-9)
        np.testing.assert_allclose(back.p, res.p, rtol=1e-9)
        np.testing.assert_allclose(back.ref, res.ref, rtol=1e-9)
        assert back.coord_names == ("x", "y") and back.controlled == ("y",)
        assert back.meta["dt_control"] == 1e-3
    header = (tmp_path / "run.csv").read_text().splitlines()[1]
    assert "t [s]" in header and "x [m]" in header and "tau_0 [N m]" in header
    assert not list(tmp_path.glob("*.part"))


def test_torque_limit_is_respected():
    arm = paper_arm(torque_limit=5.0)
    c = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, c, q0=arm.inverse_kinematics(0.4, 0.0), duration=3.0)
    assert np.abs(res.tau).max() <= 5.0 and np.isclose(np.abs(res.tau).max(), 5.0)
    assert abs(res.coord("y")[-1] - 0.05) < 1e-4  # anti-windup lets it still arrive


def test_bad_simulation_input():
    arm = paper_arm()
    f = lambda t, q, qd: np.zeros(1)  # noqa: E731
    with pytest.raises(ConfigError, match="whole number"):
        simulate(arm, f, q0=[0, 1], duration=1.0, dt=3e-4)
    with pytest.raises(NonFiniteError, match="not finite"):
        simulate(arm, f, q0=[0, np.nan], duration=1.0)
    with pytest.raises(ConfigError, match="duration"):
        simulate(arm, f, q0=[0, 1], duration=-1)
    with pytest.raises(ActuationError, match="no brake"):
        simulate(paper_arm(brakes=[]), f, q0=[0, 1], duration=1.0, locked=["psi"])
    with pytest.raises(ActuationError, match="choose exactly 1"):
        CouplingController(arm, ["x", "y"], reference=Step([0.0, 0.0]))
    s = Simulator(arm)
    s.reset([0, 1])
    for bad in (np.nan, np.inf):
        with pytest.raises(NonFiniteError, match="torque is not finite"):
            s.step(np.array([bad]))
