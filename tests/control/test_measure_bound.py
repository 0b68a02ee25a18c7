"""Issue 9, defect 2: the measure sees a vanishing controlled row, and every policy bounds the
torque by design; the compiled paths agree with the readable law to 1e-12 where the bound acts.
"""

import numpy as np
import pytest

import passivearm as pa
from passivearm.control.law import coupling_law, measure_scales, singularity_measure, torque_bound
from passivearm.errors import DynamicSingularityError, UnboundedTorqueError


@pytest.mark.parametrize("coord", ["r", "x", "y"])
def test_the_measure_goes_to_zero_as_a_controlled_row_vanishes(coord):
    """r: J_r -> 0 as psi -> 0 at any phi; x, y: at the stretched arm along y resp. x."""
    arm = pa.paper_arm()
    c = arm.coordinates([coord])
    phi = {"r": 0.7, "x": 0.0, "y": np.pi / 2}[coord]
    mus, norms = [], []
    for psi in (1e-1, 1e-3, 1e-6, 1e-9, 1e-12):
        q = np.array([phi, psi])
        J = c.jacobian(q)
        mus.append(abs(singularity_measure(arm.mass_matrix(q), J, passive=[1],
                                           row_scale=measure_scales(c))))
        norms.append(np.linalg.norm(J))
    assert norms[-1] < 1e-10 * norms[0] or coord != "r"
    assert mus[-1] < 1e-9 and all(a > b for a, b in zip(mus, mus[1:], strict=False))
    # the unit-row ratio does not see it (the trial's 0.39-0.93)
    q = np.array([phi, 1e-12])
    if coord == "r":
        assert abs(singularity_measure(arm.mass_matrix(q), c.jacobian(q), passive=[1])) > 0.3


def test_row_scales_are_a_tenth_of_the_rows_largest_norm():
    arm = pa.paper_arm()
    s = measure_scales(arm.coordinates(["y"]))
    # 0.1 max |J_y| = 0.1 L max |(cos phi + cos(phi+psi), cos(phi+psi))| <= 0.1 L sqrt(5)
    assert s.shape == (1,) and 0.06 < s[0] <= 0.1 * 0.3 * np.sqrt(5) + 1e-12
    assert measure_scales(arm.coordinates(["psi"]))[0] == pytest.approx(0.1)


@pytest.mark.parametrize("policy", ["damped", "saturate"])
@pytest.mark.parametrize("limit", [None, 30.0])
def test_no_policy_returns_a_torque_beyond_the_bound(policy, limit):
    arm = pa.paper_arm(torque_limit=limit)
    q, qd = np.array([0.7, 1e-12]), np.array([0.3, -0.2])
    for threshold in (0.0, 1e-3, 0.3):
        c = pa.CouplingController(arm, ["r"], reference=pa.Step([0.59]),
                                  policy=pa.SingularityPolicy(policy, threshold))
        tau, _, mu = c.compute(0.0, q, qd, c.reset())
        bound = torque_bound(arm.mass_matrix(q), arm.actuation.torque_limit_array)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= bound)
        if policy == "saturate" and limit:
            assert abs(tau[0]) <= limit
        # the compiled step and the readable law give the same numbers
        f = c.fast()
        np.testing.assert_allclose(f.step(0.0, q, qd), tau, rtol=1e-12, atol=1e-12)
        M, b = arm.mass_and_bias(q, qd)
        y, Jy, ay = c.coords.evaluate(q, qd)
        from passivearm.control.pid import pid_acceleration

        ydd, _ = pid_acceleration(c.gains, 0.0, c.reference(0.0), y, Jy @ qd, c.reset())
        ref = coupling_law(M, b, Jy, ay, ydd, passive=[1], policy=c.policy,
                           torque_limit=arm.actuation.torque_limit_array,
                           row_scale=measure_scales(c.coords))
        np.testing.assert_allclose(ref.tau, tau, rtol=1e-12, atol=1e-12)
        assert ref.measure == pytest.approx(mu, rel=1e-12, abs=1e-15)


def test_raise_policy_raises_on_a_torque_beyond_the_bound():
    arm = pa.paper_arm()
    c = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    q = np.array([0.3, 1.0])
    m = c.compute(0.0, q, np.zeros(2), c.reset())[1]
    with pytest.raises(UnboundedTorqueError) as ei:
        c.compute(1e300, q, np.zeros(2), m)
    assert isinstance(ei.value, DynamicSingularityError)
    assert np.all(np.abs(ei.value.torque) > ei.value.bound)


def test_a_long_damped_y_step_stays_bounded():
    """The trial: a y step under "damped" with no torque limit diverged at t = 56.94 s."""
    from passivearm.sim.rollout import rollout

    arm = pa.paper_arm()
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=-1)
    c = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]),
                              policy=pa.SingularityPolicy("damped"))
    res = rollout(c, q0=q0, duration=60.0)
    assert np.all(np.isfinite(res.q)) and np.all(np.isfinite(res.tau))
    bound = torque_bound(arm.mass_matrix(np.zeros(2)), arm.actuation.torque_limit_array)
    assert np.abs(res.tau).max() <= bound[0]


def test_chunked_rollouts_equal_one_call(monkeypatch):
    import passivearm.analysis.batch as batch
    import passivearm.sim.rollout as ro

    arm = pa.paper_arm(torque_limit=40.0)
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=1)
    c = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    one = ro.rollout(c, q0=q0, duration=1.0)
    monkeypatch.setattr(ro, "CHUNK", 7)
    chunked = ro.rollout(c, q0=q0, duration=1.0)
    np.testing.assert_array_equal(one.q, chunked.q)
    np.testing.assert_array_equal(one.tau, chunked.tau)
    assert one.meta["metrics"] == chunked.meta["metrics"]
    Q0 = np.array([q0, q0 + [0.01, -0.02], q0 + [0.02, 0.01]])
    whole = batch.rollout_batch(arm, ["y"], Q0, target=[0.05], duration=0.5)
    monkeypatch.setattr(batch, "CHUNK_WORK", 1)
    grouped = batch.rollout_batch(arm, ["y"], Q0, target=[0.05], duration=0.5)
    np.testing.assert_array_equal(whole.final_error, grouped.final_error)
    np.testing.assert_array_equal(whole.peak_torque, grouped.peak_torque)


SPATIAL_TIP = ["tool_tip.x", "tool_tip.y", "tool_tip.z", "j4", "j6"]
Q0_SPATIAL = np.array([0.2, -0.6, 1.4, 0.1, 0.5, 0.0])


def _spatial(torque_limit):
    pytest.importorskip("pinocchio")
    from passivearm.data.models import path

    return pa.load(path("spatial6_failed.urdf"), torque_limit=torque_limit)


def test_spatial_far_tip_step_stops_or_stays_bounded_instead_of_nan():
    """The 6-joint arm's tool tip (beyond the failed wrist) with unlimited motors: before the
    torque bound the run's torque grew without bound until the state was NaN (NonFiniteError,
    t = 0.247 s). Now "raise" stops with the law's error and "damped" runs on, every torque
    finite and within the bound (docs/method.md section 5)."""
    from passivearm.errors import NonFiniteError

    arm = _spatial(None)
    y0 = np.asarray(arm.coordinates(SPATIAL_TIP).value(Q0_SPATIAL))
    ref = pa.Step(y0 + np.array([0.03, -0.02, 0.04, 0.0, 0.0]), t0=0.25)
    c = pa.CouplingController(arm, SPATIAL_TIP, reference=ref)
    with pytest.raises(DynamicSingularityError) as ei:
        pa.simulate(arm, c, q0=Q0_SPATIAL, duration=1.0)
    assert not isinstance(ei.value, NonFiniteError)
    run = ei.value.result
    assert run.t.size > 100 and np.all(np.isfinite(run.q)) and np.all(np.isfinite(run.tau))
    d = pa.CouplingController(arm, SPATIAL_TIP, reference=ref,
                              policy=pa.SingularityPolicy("damped"))
    res = pa.simulate(arm, d, q0=Q0_SPATIAL, duration=1.0, record_every=5)
    assert res.t[-1] == pytest.approx(1.0) and np.all(np.isfinite(res.tau))
    for q, tau in zip(res.q, res.tau, strict=True):
        assert np.all(np.abs(tau) <= torque_bound(arm.mass_matrix(q), np.full(5, np.inf)))
    assert res.status.status != "achieved"  # the far tip cannot be held: it says so


@pytest.mark.parametrize("limit", ["file", None])
def test_no_policy_returns_nan_or_beyond_the_bound_on_a_urdf_arm(limit):
    """Random states of the spatial URDF arm, on and off its singular sets (j3 = 0, j5 = 0):
    a finite torque within the bound, or a DynamicSingularityError under "raise"."""
    arm = _spatial(limit)
    rng = np.random.default_rng(7)
    tmax = arm.actuation.torque_limit_array
    seen = set()
    for policy in ("raise", "damped", "saturate"):
        c = pa.CouplingController(arm, SPATIAL_TIP, reference=pa.Step(np.zeros(5)),
                                  policy=pa.SingularityPolicy(policy))
        for k in range(60):
            q = rng.uniform(-np.pi, np.pi, 6)
            q[4] = 0.0 if k % 3 == 0 else q[4]
            q[2] = 0.0 if k % 5 == 0 else q[2]
            qd = rng.normal(0.0, 3.0, 6) * (k % 2)
            try:
                tau = c.compute(0.0, q, qd, c.reset()).tau
            except DynamicSingularityError as e:
                assert policy == "raise"
                seen.add(type(e).__name__)
                continue
            assert np.all(np.isfinite(tau))
            assert np.all(np.abs(tau) <= torque_bound(arm.mass_matrix(q), tmax) * (1 + 1e-12))
            if policy == "saturate":
                assert np.all(np.abs(tau) <= tmax)
    assert seen == {"DynamicSingularityError", "UnboundedTorqueError"}
