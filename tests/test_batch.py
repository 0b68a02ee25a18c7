"""Batched measure, law and rollouts equal the single-state readable API and obey physics."""

import numpy as np
import pytest

from passivearm.analysis.batch import law_batch, measure_batch, rollout_batch
from passivearm.control import (
    CouplingController,
    PIDGains,
    Ramp,
    SingularityPolicy,
    Step,
    coupling_law,
    singularity_measure,
)
from passivearm.control.law import measure_scales
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.model.planar import PlanarArm, paper_arm
from passivearm.sim.rollout import rollout
from passivearm.sim.simulate import simulate

RTOL = 1e-12


def three_link():
    return PlanarArm([1.0, 2.0, 0.7], [0.3, 0.4, 0.25], passive=[1], gravity=(0.0, -9.81),
                     viscous=[0.5, 0.1, 0.2], coulomb=[0.3, 0.05, 0.1],
                     coulomb_velocity=[0.01, 0.0, 0.02])


def _states(arm, N, seed=0):
    rng = np.random.default_rng(seed)
    return rng.uniform(-3, 3, (N, arm.n)), rng.normal(0, 2, (N, arm.n))


@pytest.mark.parametrize("make,names", [(paper_arm, ["y"]), (paper_arm, ["x"]),
                                        (paper_arm, ["psi"]), (three_link, ["x", "theta"]),
                                        (three_link, ["link3.angle", "r"])])
@pytest.mark.parametrize("parallel", [True, False])
def test_measure_batch_equals_singularity_measure(make, names, parallel):
    arm = make()
    Q, Qd = _states(arm, 300)
    mu = measure_batch(arm, names, Q, Qd, parallel=parallel)
    c = arm.coordinates(names)
    ref = [singularity_measure(arm.mass_matrix(q), c.jacobian(q), passive=arm.actuation.passive,
                               row_scale=measure_scales(c)) for q in Q]
    np.testing.assert_allclose(mu, ref, rtol=RTOL, atol=1e-14)
    assert np.all(np.abs(mu) <= 1 + 1e-12)


def test_measure_batch_locked_rows():
    """A locked passive joint is a unit row: controlling a joint angle is then regular."""
    arm = paper_arm()
    Q, _ = _states(arm, 50)
    mu = measure_batch(arm, ["phi"], Q, locked=["psi"])
    np.testing.assert_allclose(np.abs(mu), 1.0, rtol=1e-14)
    free = measure_batch(arm, ["psi"], Q)  # psi controlled through the coupling: M_21 row
    assert np.all(np.abs(free) > 0.0)


@pytest.mark.parametrize("make,names", [(paper_arm, ["y"]), (three_link, ["x", "y"])])
@pytest.mark.parametrize("parallel", [True, False])
def test_law_batch_equals_coupling_law_and_physics(make, names, parallel):
    arm = make()
    Q, Qd = _states(arm, 200, seed=3)
    Y = np.random.default_rng(4).normal(0, 1, (200, arm.actuation.r))
    pol = SingularityPolicy("damped", threshold=0.05)
    out = law_batch(arm, names, Q, Qd, Y, policy=pol, parallel=parallel)
    c = arm.coordinates(names)
    pas = list(arm.actuation.passive)
    act = list(arm.actuation.active)
    for k in range(200):
        M, b = arm.mass_and_bias(Q[k], Qd[k])
        _, Jy, ay = c.evaluate(Q[k], Qd[k])
        ref = coupling_law(M, b, Jy, ay, Y[k], passive=pas, policy=pol,
                           torque_limit=arm.actuation.torque_limit_array,
                           row_scale=measure_scales(c))
        np.testing.assert_allclose(out.tau[k], ref.tau, rtol=RTOL, atol=1e-11)
        np.testing.assert_allclose(out.qdd[k], ref.qdd, rtol=RTOL, atol=1e-11)
        assert out.measure[k] == pytest.approx(ref.measure, rel=RTOL, abs=1e-14)
        if abs(out.measure[k]) > pol.threshold:
            # physics: the passive rows get no torque, and y gets exactly the commanded ydd
            gen = M @ out.qdd[k] + b
            np.testing.assert_allclose(gen[pas], 0.0, atol=1e-9 * (1 + np.abs(b).max()))
            np.testing.assert_allclose(gen[act], out.tau[k], rtol=1e-10, atol=1e-9)
            np.testing.assert_allclose(Jy @ out.qdd[k] + ay, Y[k], rtol=1e-9, atol=1e-8)
    assert not out.singular.any()


def test_law_batch_flags_singular_states_under_raise():
    arm = paper_arm()
    Q = np.array([[np.pi / 2, np.pi / 2], [0.3, 1.0]])  # the first is on the y-singular set
    out = law_batch(arm, ["y"], Q, np.zeros((2, 2)), [1.0])
    assert out.singular.tolist() == [True, False]
    assert np.all(out.tau[0] == 0.0) and np.all(np.isfinite(out.tau))


def test_batch_input_errors():
    arm = paper_arm()
    with pytest.raises(NonFiniteError):
        measure_batch(arm, ["y"], np.zeros((3, 3)))
    with pytest.raises(NonFiniteError):
        measure_batch(arm, ["y"], [[np.nan, 0.0]])
    with pytest.raises(ConfigError):
        rollout_batch(arm, ["y"], np.zeros((2, 2)))  # neither target nor reference
    with pytest.raises(ConfigError):
        rollout_batch(arm, ["y"], np.zeros((2, 2)), target=[0.1], keep="all")
    with pytest.raises(ConfigError):
        rollout_batch(arm, ["y"], np.zeros((2, 2)), target=[[0.1], [0.2], [0.3]])


def test_rollout_batch_equals_simulate_per_rollout():
    """Row k of the batch (own q0, target, omega) is simulate() of that controller."""
    arm = paper_arm(torque_limit=[22.0])
    q0 = np.array([arm.inverse_kinematics(0.4, 0.0, branch=b) for b in (1, -1, 1)])
    qd0 = np.array([[0.0, 0.0], [0.1, -0.2], [0.0, 0.3]])
    targets = np.array([[0.05], [-0.03], [0.02]])
    omega = np.array([10.0, 8.0, 12.0])
    res = rollout_batch(arm, ["y"], q0, qd0=qd0, target=targets, omega=omega, duration=1.0,
                        keep="trajectories", tol=1e-3)
    met = rollout_batch(arm, ["y"], q0, qd0=qd0, target=targets, omega=omega, duration=1.0,
                        parallel=False)
    tr = res.trajectories
    for k in range(3):
        ctrl = CouplingController(arm, ["y"], reference=Step(targets[k]),
                                  gains=PIDGains.critically_damped(omega[k], 1))
        sim = simulate(arm, ctrl, q0=q0[k], qd0=qd0[k], duration=1.0)
        np.testing.assert_allclose(tr["q"][k], sim.q, rtol=RTOL, atol=1e-13)
        np.testing.assert_allclose(tr["qd"][k], sim.qd, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(tr["tau"][k], sim.tau, rtol=RTOL, atol=1e-11)
        np.testing.assert_allclose(tr["measure"][k], sim.measure, rtol=RTOL, atol=1e-14)
        np.testing.assert_allclose(tr["tip"][k], sim.p, rtol=RTOL, atol=1e-14)
        # the metrics are those of the trajectory
        err = np.abs(tr["ref"][k, :, 0] - tr["y"][k, :, 0])
        assert res.final_error[k] == pytest.approx(err[-1], rel=RTOL, abs=1e-15)
        assert res.max_error[k] == pytest.approx(err.max(), rel=RTOL)
        assert res.peak_torque[k] == pytest.approx(np.abs(sim.tau).max(), rel=RTOL)
        assert res.min_measure[k] == pytest.approx(np.abs(sim.measure).min(), rel=RTOL)
        assert res.measure_drop[k] == pytest.approx(
            abs(sim.measure[0]) - np.abs(sim.measure).min(), rel=1e-9, abs=1e-15)
        band = 0.02 * abs(targets[k, 0] - tr["y"][k, 0, 0])
        assert res.band[k] == pytest.approx(band, rel=RTOL)
        outside = np.flatnonzero(err > band)
        assert res.settling_time[k] == pytest.approx(tr["t"][outside[-1] + 1], abs=1e-12)
    for f in ("final_error", "settling_time", "peak_torque", "min_measure", "status", "steps"):
        np.testing.assert_array_equal(getattr(met, f), getattr(res, f))
    assert met.trajectories is None
    assert res.success.all() and res.peak_torque.max() == pytest.approx(22.0)  # clipped


def test_rollout_batch_shared_reference_and_failures():
    arm = paper_arm()
    qa = arm.inverse_kinematics(0.4, 0.0)
    q0 = np.array([qa, [np.pi / 2, np.pi / 2]])  # the second starts on the singular set
    ref = Ramp([0.0], [0.1], 0.3)
    res = rollout_batch(arm, ["y"], q0, reference=ref, duration=1.0,
                        gains=PIDGains.critically_damped(10.0, 1))
    assert res.status.tolist() == [0, 1]
    assert res.steps[1] == 0 and not res.success[1]
    one = rollout(CouplingController(arm, ["y"], reference=ref), q0=qa, duration=1.0)
    assert res.final_error[0] == pytest.approx(one.meta["metrics"]["final_error"], rel=RTOL)
    assert res.peak_torque[0] == pytest.approx(np.abs(one.tau).max(), rel=RTOL)


def test_rollout_batch_per_rollout_gains_with_integral_limit():
    """A list of PIDGains (one per rollout, with anti-windup bounds) under a tight torque
    limit equals simulate() of each controller."""
    arm = paper_arm(torque_limit=[8.0])
    q0 = np.array([arm.inverse_kinematics(0.4, 0.0)] * 2)
    gl = [PIDGains.critically_damped(12.0, 1, integral_limit=0.2),
          PIDGains(kp=[200.0], kv=[25.0], ki=[0.0])]
    res = rollout_batch(arm, ["y"], q0, target=[0.04], gains=gl, duration=1.5,
                        keep="trajectories")
    for k in range(2):
        ctrl = CouplingController(arm, ["y"], reference=Step([0.04]), gains=gl[k])
        sim = simulate(arm, ctrl, q0=q0[k], duration=1.5)
        np.testing.assert_allclose(res.trajectories["q"][k], sim.q, rtol=RTOL, atol=1e-13)
        np.testing.assert_allclose(res.trajectories["tau"][k], sim.tau, rtol=RTOL, atol=1e-11)
        assert np.abs(sim.tau).max() == pytest.approx(8.0)  # saturated: anti-windup active
    with pytest.raises(ConfigError):
        rollout_batch(arm, ["y"], q0, target=[0.04], gains=gl[:1])


def test_many_rollouts_parallel_equals_serial():
    arm = paper_arm()
    rng = np.random.default_rng(7)
    N = 64
    q0 = np.array([arm.inverse_kinematics(0.4, 0.0, branch=b) for b in rng.choice([1, -1], N)])
    tg = rng.uniform(-0.05, 0.05, (N, 1))
    a = rollout_batch(arm, ["y"], q0, target=tg, duration=0.5)
    b = rollout_batch(arm, ["y"], q0, target=tg, duration=0.5, parallel=False)
    for f in ("final_error", "max_error", "peak_torque", "min_measure", "status"):
        np.testing.assert_array_equal(getattr(a, f), getattr(b, f))
    assert (a.status == 0).all() and np.all(a.final_error < a.max_error)  # converging


def test_rollout_batch_saves_and_reads_back(tmp_path):
    """to_npz / from_npz keep every metric and trajectory bit for bit; to_csv is one row per
    rollout with units (errors in m for a tip coordinate)."""
    from passivearm.analysis.batch import RolloutBatch

    arm = paper_arm(torque_limit=20.0)
    q0 = np.array([arm.inverse_kinematics(0.4, 0.0), arm.inverse_kinematics(0.35, 0.1)])
    res = rollout_batch(arm, ["y"], q0, target=[[0.05], [0.12]], duration=0.5,
                        keep="trajectories", parallel=False)
    assert res.to_npz(tmp_path / "b.npz") == tmp_path / "b.npz"
    back = RolloutBatch.from_npz(tmp_path / "b.npz")
    for k, v in res.as_dict().items():
        np.testing.assert_array_equal(getattr(back, k), v)
        assert getattr(back, k).dtype == v.dtype
    for k, v in res.trajectories.items():
        np.testing.assert_array_equal(back.trajectories[k], v)
    assert back.controlled == ("y",)
    # the physics: the final error is |target - y(end)| of the saved trajectory
    y_end = back.trajectories["y"][:, -1, 0]
    np.testing.assert_allclose(back.final_error, np.abs([0.05, 0.12] - y_end), rtol=1e-12)
    path = res.to_csv(tmp_path / "b.csv")
    lines = path.read_text().splitlines()
    assert lines[0] == "# controlled: y"
    head = lines[1].split(",")
    assert head[:4] == ["rollout", "final_error [m]", "settling_time [s]", "peak_torque [N m]"]
    table = np.loadtxt(path, delimiter=",", skiprows=2, ndmin=2)
    np.testing.assert_array_equal(table[:, 1], res.final_error)  # %.17g: exact
    np.testing.assert_array_equal(table[:, 3], res.peak_torque)
    assert np.all(table[:, 3] <= 20.0)
    res.to_npz(tmp_path / "c.npz")
    np.savez(tmp_path / "other.npz", x=np.zeros(2))
    with pytest.raises(ConfigError, match="not a passivearm rollout batch"):
        RolloutBatch.from_npz(tmp_path / "other.npz")
