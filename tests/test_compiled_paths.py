"""The compiled single-state paths give the readable API's numbers (1e-12 relative).

Readable path here = the public numpy-level functions: arm.mass_and_bias, coords.evaluate,
pid_acceleration, coupling_law, forward_dynamics; compiled = CouplingController.compute's
planar fast path, FastPlanarStep, Simulator.step and the rollout kernel.
"""

import numpy as np
import pytest

from passivearm.control import (
    ConstantVelocity,
    CouplingController,
    PIDGains,
    Ramp,
    SingularityPolicy,
    Step,
    Trapezoid,
    coupling_law,
    pid_acceleration,
)
from passivearm.control.fast import FastPlanarStep
from passivearm.control.law import measure_scales
from passivearm.errors import (
    ConfigError,
    DynamicSingularityError,
    InputError,
    NonFiniteError,
    UnboundedTorqueError,
)
from passivearm.model.planar import PlanarArm, paper_arm
from passivearm.sim.dynamics import forward_dynamics
from passivearm.sim.rollout import rollout
from passivearm.sim.simulate import simulate
from passivearm.sim.simulator import Simulator

RTOL = 1e-12


def readable_step(ctrl, t, q, qd, memory, locked=None, saturated=False):
    """eq (9) + eq (8) from the readable functions."""
    M, b = ctrl.arm.mass_and_bias(q, qd)
    y, Jy, ay = ctrl.coords.evaluate(q, qd)
    ref = ctrl.reference(t)
    if not ctrl.feedforward:
        ref = (ref[0], ref[1], np.zeros_like(ref[2]))
    ydd, memory = pid_acceleration(ctrl.gains, t, ref, y, Jy @ qd, memory, saturated)
    out = coupling_law(M, b, Jy, ay, ydd, passive=ctrl.arm.actuation.passive, locked=locked,
                       policy=ctrl.policy, torque_limit=ctrl.arm.actuation.torque_limit_array,
                       row_scale=measure_scales(ctrl.coords))
    return out.tau, memory, out.measure


def three_link():
    return PlanarArm([1.0, 2.0, 0.7], [0.3, 0.4, 0.25], passive=[1], gravity=(0.0, -9.81),
                     viscous=[0.5, 0.1, 0.2], coulomb=[0.3, 0.05, 0.1],
                     coulomb_velocity=[0.01, 0.0, 0.02], rotor_inertia=[0.1, 0.0, 0.05],
                     torque_limit=[40.0, 30.0])


CASES = [
    (paper_arm, ["y"], Step([0.05]), {}),
    (paper_arm, ["x"], Ramp([0.4], [0.1], 0.2), {"feedforward": False}),
    (paper_arm, ["theta"], ConstantVelocity([0.0], [0.3], t0=0.01), {}),
    (paper_arm, ["r"], Trapezoid([0.4], [0.45], 0.5, 2.0), {}),
    (three_link, ["x", "y"], Step([0.3, 0.4], initial=[0.2, 0.5], t0=0.02),
     {"gains": PIDGains.critically_damped(8.0, 2, integral_limit=0.5)}),
    (three_link, ["link3.angle", "r"], Ramp([1.0, 0.5], [0.2, -0.1], 0.03),
     {"policy": SingularityPolicy("damped", threshold=0.3)}),
]


@pytest.mark.parametrize("make,names,ref,kw", CASES)
def test_compute_and_fast_step_equal_readable(make, names, ref, kw):
    arm = make()
    ctrl = CouplingController(arm, names, reference=ref, **kw)
    fast = ctrl.fast()
    rng = np.random.default_rng(1)
    q = (arm.inverse_kinematics(0.4, 0.05) if arm.n == 2 else np.array([0.3, 1.2, -0.7]))
    qd = rng.normal(0, 0.3, arm.n)
    m_read = m_comp = ctrl.reset()
    fast.reset()
    for k in range(60):
        t = k * 1e-3
        sat = k % 7 == 3  # exercise the anti-windup freeze
        tau_r, m_read, mu_r = readable_step(ctrl, t, q, qd, m_read, saturated=sat)
        tau_c, m_comp, mu_c = ctrl.compute(t, q, qd, m_comp, None, sat)
        tau_f = fast.step(t, q, qd, saturated=sat)
        np.testing.assert_allclose(tau_c, tau_r, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(tau_f, tau_r, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(m_comp.integral, m_read.integral, rtol=RTOL, atol=1e-15)
        np.testing.assert_allclose(fast.memory.integral, m_read.integral, rtol=RTOL,
                                   atol=1e-15)
        assert m_comp.t_prev == m_read.t_prev == fast.memory.t_prev == t
        assert mu_c == pytest.approx(mu_r, rel=RTOL, abs=1e-15)
        assert fast.measure == pytest.approx(mu_r, rel=RTOL, abs=1e-15)
        q = q + 1e-3 * qd
        qd = qd + rng.normal(0, 0.05, arm.n)


@pytest.mark.parametrize("make,names", [(paper_arm, ["y"]), (three_link, ["x", "y"])])
def test_fast_step_runs_the_generated_step_where_it_covers_the_controller(make, names):
    """FastPlanarStep takes the generated step (kernels.straight.call_kernel_for) for a
    compiled reference and covered coordinates, and the generic kernel for other forms of
    the state: the same numbers as each other and as compute, brakes, the anti-windup flag
    and the stops (with their measure) included."""
    arm = make()
    ctrl = CouplingController(arm, names, reference=Step([0.05] * len(names)),
                              policy=SingularityPolicy("damped"))
    fast, other = ctrl.fast(), ctrl.fast()
    assert fast._generated
    rng = np.random.default_rng(4)
    q = arm.inverse_kinematics(0.4, 0.05) if arm.n == 2 else np.array([0.3, 1.2, -0.7])
    m = ctrl.reset()
    fast.reset()
    other.reset()
    for k in range(40):
        locked = np.zeros(arm.n, bool)
        if k >= 20:
            locked[arm.actuation.passive[0]] = True
        fast.set_locked(locked)
        other.set_locked(locked)
        qd = rng.normal(0, 0.3, arm.n)
        sat = k % 5 == 2
        tau_c, m, mu_c = ctrl.compute(k * 1e-3, q, qd, m, locked, sat)
        tau_g = fast.step(k * 1e-3, q, qd, saturated=sat).copy()
        tau_o = other.step(k * 1e-3, q.tolist(), qd.tolist(), saturated=sat)  # generic
        np.testing.assert_allclose(tau_g, tau_c, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(tau_o, tau_c, rtol=RTOL, atol=1e-12)
        np.testing.assert_allclose(fast.memory.integral, m.integral, rtol=RTOL, atol=1e-15)
        assert fast.measure == pytest.approx(mu_c, rel=RTOL, abs=1e-15)
    assert fast._stepper is not None
    with pytest.raises(NonFiniteError):
        fast.step(1.0, np.full(arm.n, np.nan), np.zeros(arm.n))
    if arm.n == 2:  # a stop carries its measure and time, as the generic kernel's
        strict = CouplingController(arm, names, reference=Step([0.05])).fast()
        with pytest.raises(DynamicSingularityError) as e:
            strict.step(1.0, np.array([np.pi / 2, np.pi / 2]), np.zeros(2))
        assert strict._stepper is not None
        assert abs(e.value.measure) < 1e-3 and "at t=1 s" in str(e.value)


def test_locked_phase_is_computed_torque():
    """With the brake locked the fused step is computed torque: the free joint gets the
    commanded acceleration and the law's qdd has qdd_psi = 0."""
    arm = paper_arm()
    ctrl = CouplingController(arm, ["phi"], reference=Step([0.5]))
    locked = np.array([False, True])
    q, qd = np.array([0.2, 1.0]), np.array([0.4, 0.0])
    tau, _, mu = ctrl.compute(0.0, q, qd, ctrl.reset(), locked)
    tau_r, _, mu_r = readable_step(ctrl, 0.0, q, qd, ctrl.reset(), locked=locked)
    np.testing.assert_allclose(tau, tau_r, rtol=RTOL)
    qdd = forward_dynamics(arm, q, qd, [tau[0], 0.0], locked)
    ydd = 3 * 10.0**2 * (0.5 - 0.2) + 3 * 10.0 * (0 - 0.4)
    assert qdd[1] == 0.0
    assert qdd[0] == pytest.approx(ydd, rel=1e-12)
    assert mu == pytest.approx(mu_r, rel=RTOL)


def test_fast_step_errors():
    arm = paper_arm()
    q = np.array([np.pi / 2, np.pi / 2])  # y singular: cos(phi) = 0 and cos(phi + psi) ... = 0
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    fast = ctrl.fast()
    with pytest.raises(DynamicSingularityError) as e:
        fast.step(0.0, q, np.zeros(2))
    assert abs(e.value.measure) < 1e-3
    with pytest.raises(DynamicSingularityError):
        ctrl.compute(0.0, q, np.zeros(2), ctrl.reset())
    with pytest.raises(NonFiniteError):
        fast.step(0.0, np.array([np.nan, 0.1]), np.zeros(2))
    with pytest.raises(NonFiniteError):
        ctrl.compute(0.0, np.array([0.1, np.inf]), np.zeros(2), ctrl.reset())
    with pytest.raises(ConfigError):  # a URDF-style (non-planar) coordinate set
        FastPlanarStep(CouplingController(PlanarArm([1.0], [0.5]), ["q1"],
                                          reference=Step([0.1])))  # one joint: generic only


def _textbook_rk4(arm, q, qd, tau_full, locked, h):
    def f(qq, vv):
        return vv * ~locked, forward_dynamics(arm, qq, vv, tau_full, locked)

    k1q, k1v = f(q, qd)
    k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v)
    k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v)
    k4q, k4v = f(q + h * k3q, qd + h * k3v)
    return (q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q),
            qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v))


@pytest.mark.parametrize("make", [paper_arm, three_link])
def test_simulator_step_equals_textbook_rk4(make):
    arm = make()
    sim = Simulator(arm, dt_control=2e-3, substeps=2)
    q0 = np.linspace(0.2, 1.0, arm.n)
    qd0 = np.linspace(-0.5, 0.8, arm.n)
    sim.reset(q0, qd0)
    q, qd = q0.copy(), qd0.copy()
    lim = arm.actuation.torque_limit_array
    for k in range(20):
        tau = np.full(arm.actuation.r, 60.0 * np.sin(k))  # exceeds the 3-link limits: clipped
        sim.step(tau)
        tf = np.zeros(arm.n)
        tf[list(arm.actuation.active)] = np.clip(tau, -lim, lim)
        for _ in range(2):
            q, qd = _textbook_rk4(arm, q, qd, tf, np.zeros(arm.n, bool), 1e-3)
        np.testing.assert_allclose(sim.q, q, rtol=1e-11, atol=1e-13)
        np.testing.assert_allclose(sim.qd, qd, rtol=1e-11, atol=1e-12)
    assert sim.t == pytest.approx(20 * 2e-3)
    with pytest.raises(NonFiniteError):
        sim.step(np.array([np.nan] * arm.actuation.r))


def _assert_same_run(a, b):
    for f in ("t", "q", "qd", "tau", "measure", "p", "ref", "locked"):
        x, y = getattr(a, f), getattr(b, f)
        assert x.shape == y.shape, f
        if x.dtype == bool:
            assert np.array_equal(x, y)
        else:
            np.testing.assert_allclose(y, x, rtol=RTOL, atol=1e-13, err_msg=f)


@pytest.mark.parametrize("names,ref,q0,kw", [
    (["y"], Step([0.05]), (0.4, 0.0, 1), {}),
    (["y"], Step([0.05]), (0.4, 0.0, -1), {"limit": 12.0}),
    (["x"], Ramp([0.4], [0.1], 0.5), (0.4, 0.0, 1), {"integral_limit": 0.3, "substeps": 3}),
])
def test_rollout_equals_simulate(names, ref, q0, kw):
    arm = paper_arm(torque_limit=[kw.get("limit", 1e9)])
    gains = PIDGains.critically_damped(10.0, 1, integral_limit=kw.get("integral_limit", np.inf))
    ctrl = CouplingController(arm, names, reference=ref, gains=gains)
    q = arm.inverse_kinematics(q0[0], q0[1], branch=q0[2])
    nsub = kw.get("substeps", 1)  # > 1: the generated RK4's later steps (_rk4s_more_n2)
    a = simulate(arm, ctrl, q0=q, duration=1.5, substeps=nsub)
    b = rollout(ctrl, q0=q, duration=1.5, substeps=nsub)
    _assert_same_run(a, b)
    met = b.meta["metrics"]
    err = np.abs(b.ref[:, 0] - ctrl.coords.value(b.q[-1])[0])
    assert met["final_error"] == pytest.approx(err[-1], rel=1e-9, abs=1e-15)
    assert met["peak_torque"] == pytest.approx(np.max(np.abs(a.tau)), rel=RTOL)
    assert met["min_measure"] == pytest.approx(np.min(np.abs(a.measure)), rel=RTOL)
    if "limit" in kw:
        assert np.max(np.abs(a.tau)) == pytest.approx(12.0)  # the limit was reached


@pytest.mark.parametrize("threshold,error", [(0.2, DynamicSingularityError),
                                             (1e-3, UnboundedTorqueError)])
def test_rollout_stops_like_simulate(threshold, error):
    """Driving y to 0.3 m crosses the singular set: with a high threshold the law refuses
    (DynamicSingularityError); with the default one the torque the law would demand passes
    the stated bound before mu reaches the threshold (UnboundedTorqueError; it used to blow
    up until the run diverged); either way rollout stops where simulate does, with the same
    partial run."""
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.3]),
                              policy=SingularityPolicy(threshold=threshold))
    q = arm.inverse_kinematics(0.4, 0.0)
    with pytest.raises(error) as ea:
        simulate(arm, ctrl, q0=q, duration=3.0)
    with pytest.raises(error) as eb:
        rollout(ctrl, q0=q, duration=3.0, generated=False)
    _assert_same_run(ea.value.result, eb.value.result)
    assert type(eb.value) is type(ea.value) is error
    assert eb.value.measure == pytest.approx(ea.value.measure, rel=1e-9)
    # the generated kernels stop at the same sample; their rounding differs from the readable
    # kernels' and is amplified by 1/|mu| as the run crosses the singular set, so compare the
    # samples before it (until |mu| first falls below 0.05) to 1e-12
    with pytest.raises(error) as ec:
        rollout(ctrl, q0=q, duration=3.0)
    a, c = ea.value.result, ec.value.result
    assert c.q.shape == a.q.shape
    low = np.flatnonzero(np.abs(a.measure) < 0.05)
    k = int(low[0]) if low.size else len(a.t)
    np.testing.assert_allclose(c.q[:k], a.q[:k], rtol=RTOL, atol=1e-13)
    np.testing.assert_allclose(c.tau[:k], a.tau[:k], rtol=1e-11, atol=1e-12)
    if error is DynamicSingularityError:
        assert len(eb.value.result.t) > 10
        assert abs(eb.value.measure) < threshold
    else:
        assert np.all(np.abs(eb.value.torque) > eb.value.bound)


def test_rollout_settles_the_paper_step():
    """Paper Fig. 4(a): y from 0 to 0.05 m settles (both branches), error obeys eq (10).

    (On the psi < 0 branch the compensating x keeps drifting after y has settled and meets
    the singular set at t = 2.53 s, so the runs here last 2 s.)"""
    arm = paper_arm()
    for branch in (1, -1):
        ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
        res = rollout(ctrl, q0=arm.inverse_kinematics(0.4, 0.0, branch=branch), duration=2.0)
        m = res.meta["metrics"]
        assert m["final_error"] < 1e-6  # 0.05 m step, 2 s: below a micrometre
        assert 0.5 < m["settling_time"] < 1.0  # triple pole at 10 rad/s: ~0.78 s to 2 %
        # eq (10) with a triple pole at -w, from rest, z(0) = 0: e = e0 (1 + w t - (w t)^2) e^-wt
        t = res.t
        w = 10.0
        y = np.array([ctrl.coords.value(q)[0] for q in res.q[::100]])
        e_pred = 0.05 * (1 + w * t[::100] - (w * t[::100]) ** 2) * np.exp(-w * t[::100])
        np.testing.assert_allclose(0.05 - y, e_pred, atol=3e-4)  # O(w dt) from the 1 ms hold


def test_rollout_follows_a_controller_changed_between_runs():
    """rollout packs a controller once; replacing its gains, reference or policy between
    runs gives the run of a controller built with them, and no two results share their
    arm_spec."""
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    a = rollout(ctrl, q0=q, duration=0.3)
    ctrl.gains = PIDGains.critically_damped(20.0, 1)
    ctrl.reference = Step([0.02])
    ctrl.policy = SingularityPolicy(mode="damped")
    b = rollout(ctrl, q0=q, duration=0.3)
    fresh = CouplingController(arm, ["y"], reference=Step([0.02]),
                               gains=PIDGains.critically_damped(20.0, 1),
                               policy=SingularityPolicy(mode="damped"))
    c = rollout(fresh, q0=q, duration=0.3)
    np.testing.assert_array_equal(b.q, c.q)
    np.testing.assert_array_equal(b.tau, c.tau)
    assert b.ref[-1, 0] == 0.02 and a.ref[-1, 0] == 0.05
    assert not np.allclose(a.tau, b.tau)
    assert b.meta["controller"] == repr(fresh) != a.meta["controller"]
    b.arm_spec["params"][0][0] = -1.0
    assert a.arm_spec["params"][0][0] == c.arm_spec["params"][0][0] == arm.params[0, 0]


def test_rollout_checks_its_input_on_every_call_after_the_fast_paths():
    """rollout's per-call checks have fast paths (a float64 state of the right shape, a
    timing memo per controller for exact float/int triples); they must refuse what the full
    checks refuse, on a call after the same values were accepted, and accept what they
    accept."""
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    ok = rollout(ctrl, q0=q, duration=0.05)
    for bad in (dict(substeps=True), dict(substeps=1.5), dict(dt_control=-1e-3),
                dict(dt_control=np.nan)):
        with pytest.raises((ConfigError, InputError, NonFiniteError)):
            rollout(ctrl, q0=q, duration=0.05, **bad)
    for _ in range(2):  # not a whole number of periods, asked twice (the timing memo)
        part = rollout(ctrl, q0=q, duration=0.0505)
        assert part.t[-1] == pytest.approx(0.05) and "0.0505" in part.meta["note"]
    for bad_q in (np.array([np.nan, 1.0]), np.array([0.1, np.inf]), np.array([0.1, 1.0, 2.0])):
        with pytest.raises((NonFiniteError, InputError)):
            rollout(ctrl, q0=bad_q, duration=0.05)
    with pytest.raises(NonFiniteError):
        rollout(ctrl, q0=q, qd0=np.array([0.0, -np.inf]), duration=0.05)
    # the same run from other types of the same values
    same = rollout(ctrl, q0=q.tolist(), qd0=np.zeros(2, np.float32), duration=np.float64(0.05),
                   dt_control=np.float64(1e-3), substeps=np.int64(1))
    np.testing.assert_array_equal(same.q, ok.q)
    # finite entries whose sum overflows are a finite state (the fast check falls back)
    arm_big = PlanarArm([1.0, 1.0], [0.3, 0.3], passive=[1])
    assert arm_big.check_state(np.array([1e308, 1e308]))[0][0] == 1e308


def test_rollout_times_are_k_dt_after_longer_shorter_and_other_period_runs():
    """t comes from a memo per controller (the longest run of its period): every run's t is
    np.arange(N) * dt bit for bit, its own array, whatever ran before."""
    import passivearm.sim.rollout as ro

    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    seen = []
    for duration, dt in ((0.3, 1e-3), (0.1, 1e-3), (0.5, 1e-3), (0.3, 2e-3), (0.2, 1e-3)):
        t = rollout(ctrl, q0=q, duration=duration, dt_control=dt).t
        ref = np.arange(t.shape[0], dtype=np.float64)
        ref *= dt
        np.testing.assert_array_equal(t, ref)
        assert t.shape[0] == round(duration / dt) + 1
        seen.append(t)
    seen[0][:] = -1.0  # a result's t is its own
    np.testing.assert_array_equal(rollout(ctrl, q0=q, duration=0.3).t, np.arange(301) * 1e-3)
    big = ro.T_MEMO + 5  # past the memo: made for the run, not kept
    assert ro._pack(ctrl).times(big, 1e-3)[-1] == (big - 1) * 1e-3
    assert ro._pack(ctrl)._tmemo[1].shape[0] <= ro.T_MEMO


def test_a_rollout_result_is_freed_when_dropped_and_its_status_still_judged():
    """The deferred status must not hold the result (a cycle would keep every run's arrays
    until the cyclic collector ran); the status is still judged on first read, the same as
    a status judged at once (simulate's)."""
    import gc
    import weakref

    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    gc.disable()
    try:
        res = rollout(ctrl, q0=q, duration=0.5)
        ref = weakref.ref(res)
        del res
        assert ref() is None
    finally:
        gc.enable()
    res = rollout(ctrl, q0=q, duration=0.5)
    sim = simulate(arm, ctrl, q0=q, duration=0.5)
    assert res.status.achieved == sim.status.achieved
    assert [e.kind for e in res.status.events] == [e.kind for e in sim.status.events]
    assert not res.locked.any() and res.locked.shape == res.q.shape
    np.testing.assert_allclose(res.t, sim.t, rtol=0, atol=1e-15)
    ctrl_q = CouplingController(arm, ["phi"], reference=Step([0.3]))  # psi braked throughout
    a = rollout(ctrl_q, q0=q, duration=0.2, locked=[False, True])
    b = simulate(arm, ctrl_q, q0=q, duration=0.2, locked=[False, True])
    np.testing.assert_array_equal(a.locked, b.locked)
    assert a.locked[:, 1].all() and not a.locked[:, 0].any()


def test_rollout_rejects_what_it_cannot_compile():
    arm = paper_arm()
    with pytest.raises(ConfigError):
        rollout(CouplingController(arm, ["y"], reference=Trapezoid([0], [0.1], 1, 1)),
                q0=[0.1, 1.0], duration=1.0)
    with pytest.raises(ConfigError):
        rollout(CouplingController(arm, ["y"], reference=Step([0.1])), q0=[0.1, 1.0],
                duration=-1.0)


def two_link():
    """A 2-link arm with gravity, Coulomb friction and rotor inertia (the paper's has none)."""
    return PlanarArm([1.0, 0.7], [0.3, 0.25], passive=[1], gravity=(0.0, -9.81),
                     viscous=[0.5, 0.2], coulomb=[0.3, 0.1], coulomb_velocity=[0.01, 0.0],
                     rotor_inertia=[0.1, 0.05], torque_limit=[40.0])


@pytest.mark.parametrize("make,names,ref,kw", [
    CASES[0], CASES[1], CASES[2],
    (two_link, ["theta"], Ramp([1.0], [0.2], 0.03),
     {"policy": SingularityPolicy("damped", threshold=0.3)})])
def test_readable_rollout_of_two_link_arms_equals_simulate(make, names, ref, kw):
    """The readable kernel (generated=False; n at run time: the copy specialised on n = 2
    took 82 s to compile for twice its speed, and is gone) gives simulate's run on 2-link
    arms, including one with gravity, Coulomb friction, rotor inertia and a locked brake,
    and the paper's theta, which the generated kernels do not cover."""
    import passivearm.kernels.rollout as ro
    import passivearm.sim.rollout as sro

    arm = make()
    q0 = np.array([0.3, 1.2])
    locked = np.array([False, True])
    for lk in ([None, locked] if make is two_link else [None]):
        # with the brake on the law may demand more than the torque bound (10 x the
        # limits): "raise" would stop there; "damped" runs on within the bound
        kwl = kw if lk is None else {**kw, "policy": SingularityPolicy("damped")}
        ctrl = CouplingController(arm, names, reference=ref, **kwl)
        assert sro._pack(ctrl).kernel(False) is ro.planar_rollout_kernel
        try:
            a = simulate(arm, ctrl, q0=q0, duration=0.4, locked=lk)
        except (DynamicSingularityError, NonFiniteError) as e:
            a = e.result
        ctrl = CouplingController(arm, names, reference=ref, **kwl)
        try:
            b = rollout(ctrl, q0=q0, duration=0.4, locked=lk, generated=False)
        except (DynamicSingularityError, NonFiniteError) as e:
            b = e.result
        assert b.q.shape[0] > 10
        _assert_same_run(a, b)
        assert np.ptp(b.q[:, 0]) > 1e-6  # the arm moved


def test_rollout_of_other_joint_counts_takes_the_generic_kernel():
    """Where the generated kernels do not cover the coordinates (here a 3-link arm's r)
    rollout runs the generic readable kernel, and gives simulate's run."""
    import passivearm.kernels.rollout as ro
    import passivearm.sim.rollout as sro

    arm = three_link()
    ctrl = CouplingController(arm, ["link3.angle", "r"],
                              reference=Ramp([1.0, 0.5], [0.2, -0.1], 0.03),
                              policy=SingularityPolicy("damped", threshold=0.3))
    pk = sro._pack(ctrl)
    assert sro.kernel_for(pk.n, pk.r, pk.kinds, None) is ro.planar_rollout_kernel
    q0 = np.array([0.3, 1.2, -0.4])
    a = simulate(arm, ctrl, q0=q0, duration=0.3)
    b = rollout(ctrl, q0=q0, duration=0.3)
    _assert_same_run(a, b)
    assert np.ptp(b.q[:, 0]) > 1e-6
