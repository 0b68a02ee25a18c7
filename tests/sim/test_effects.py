"""Hardware effects on the physics: friction dissipates at the model's rate and sticks, a
brake below the load slips and above it holds, delays, lag, gear inertia, disturbances,
quantised readings on the count grid, a k-sample computation delay, the estimators, and bad
input (docs/method.md section 12)."""

import math

import numpy as np
import pytest

from passivearm import ConfigError, CouplingController, PlanarArm, Step, paper_arm, simulate
from passivearm.control.estimation import FiniteDifference, ModelKalman
from passivearm.sim import BrakeEvent
from passivearm.sim.effects import (
    Actuator,
    Brake,
    Disturbance,
    Effects,
    Friction,
    Sensor,
    friction_torque,
)


def zero(arm):
    return lambda t, q, qd: np.zeros(arm.actuation.r)


def const(arm, u):
    return lambda t, q, qd: np.full(arm.actuation.r, float(u))


def one_link(**kw):
    """A single active link: I = m l^2 / 3 about the joint (uniform rod)."""
    return PlanarArm([1.5], [0.4], **kw)


def I1(arm):
    return float(arm.mass_matrix(np.zeros(1))[0, 0])


def test_friction_dissipates_energy_at_the_models_rate():
    """dE/dt = -sum qd_i tau_f,i while slipping: Delta E equals the integral of the friction
    power (Simpson on the 0.25 ms samples) to 1e-6 of the energy lost."""
    arm = PlanarArm([1.0, 0.6], [0.4, 0.3], passive=[1])
    fr = Friction(viscous=[0.05, 0.02], coulomb=[0.05, 0.01], static=[0.08, 0.015],
                  stribeck_velocity=[0.5, 0.3])
    q0, qd0 = np.array([0.3, 1.0]), np.array([3.0, -4.0])
    res = simulate(arm, zero(arm), q0=q0, qd0=qd0, duration=0.3, dt_control=2.5e-4,
                   effects=Effects(friction=fr), log=[])
    assert not res.signals["stuck"].any()  # slipping throughout
    E = np.array([arm.kinetic_energy(q, v) for q, v in zip(res.q, res.qd, strict=True)])
    P = np.einsum("ij,ij->i", res.qd, np.array([fr.torque(v) for v in res.qd]))
    from scipy.integrate import simpson

    lost = simpson(P, x=res.t)
    assert E[0] - E[-1] > 0.1 * E[0]
    assert abs((E[0] - E[-1]) - lost) < 1e-6 * (E[0] - E[-1])


def test_coulomb_friction_stops_a_joint_and_it_sticks():
    """A spinning link under Coulomb friction F decelerates at F / I, stops at t = I w0 / F
    and then stays exactly at rest (stiction), not chattering about zero."""
    arm = one_link()
    F, w0 = 0.2, 2.0
    I = I1(arm)
    res = simulate(arm, zero(arm), q0=[0.0], qd0=[w0], duration=1.0,
                   effects=Effects(friction=Friction(coulomb=F)), log=[])
    t_stop = I * w0 / F
    moving = res.t < t_stop - 2e-3
    assert np.allclose(res.qd[moving, 0], w0 - F / I * res.t[moving], atol=1e-9)
    rest = res.t > t_stop + 2e-3
    assert np.all(res.qd[rest, 0] == 0.0)
    assert np.ptp(res.q[rest, 0]) == 0.0
    assert abs(res.q[-1, 0] - 0.5 * I * w0 ** 2 / F) < 1e-2 * res.q[-1, 0]
    assert res.signals["stuck"][rest].all()


@pytest.mark.parametrize("u, moves", [(0.29, False), (0.31, True)])
def test_stiction_breaks_away_above_the_static_limit(u, moves):
    """Static friction 0.3 N m, kinetic 0.1 N m (Stribeck 0.05 rad/s): a motor torque below 0.3
    leaves the link at rest; above it, the link breaks away and accelerates at (u - K(v)) / I."""
    arm = one_link()
    fr = Friction(coulomb=0.1, static=0.3, stribeck_velocity=0.05)
    res = simulate(arm, const(arm, u), q0=[0.0], duration=0.5, effects=Effects(friction=fr),
                   log=[])
    if not moves:
        assert np.all(res.q[:, 0] == 0.0) and np.all(res.qd[:, 0] == 0.0)
        return
    assert res.qd[-1, 0] > 0.5
    # past the Stribeck dip the acceleration is (u - F_c) / I
    late = res.t > 0.3
    acc = np.gradient(res.qd[late, 0], res.t[late])
    assert np.allclose(acc, (u - 0.1) / I1(arm), rtol=1e-3)


def braked_arm():
    return PlanarArm([1.0, 0.8], [0.4, 0.3], passive=[1], joint_names=("a", "p"))


def holding_load(arm, u):
    """|tau_c| the locked brake must supply at rest under motor torque u on joint a."""
    q = np.array([0.0, 0.5])
    M = arm.mass_matrix(q)
    qdd1 = u / M[0, 0]
    return abs(M[1, 0] * qdd1)


@pytest.mark.parametrize("factor, holds", [(0.7, False), (1.3, True)])
def test_brake_below_the_load_slips_above_it_holds(factor, holds):
    """The brake on p holds when its holding torque exceeds the load the motor's acceleration
    puts on it, and slips (p turns, against the kinetic torque) when it is below."""
    arm = braked_arm()
    u = 2.0
    H = factor * holding_load(arm, u)
    res = simulate(arm, const(arm, u), q0=[0.0, 0.5], duration=0.05, locked=["p"],
                   effects=Effects(brake=Brake(holding_torque=H)), log=[])
    travel = abs(res.q[-1, 1] - 0.5)
    if holds:
        assert travel == 0.0
        assert res.signals["stuck"][:, 1].all()
    else:
        assert travel > 1e-4
        ideal = simulate(arm, const(arm, u), q0=[0.0, 0.5], duration=0.05, log=[])
        assert travel < abs(ideal.q[-1, 1] - 0.5)  # the kinetic torque still resists


def test_brake_engage_delay_and_impact():
    """An ideal brake commanded at 0.1 s with a 20 ms engage delay stops the joint at 0.12 s
    (the impact), not at 0.1 s."""
    arm = braked_arm()
    res = simulate(arm, zero(arm), q0=[0.0, 0.5], qd0=[0.5, 1.0], duration=0.2,
                   brake_schedule=[BrakeEvent(0.1, "p", True)],
                   effects=Effects(brake=Brake(engage_delay=0.02)), log=[])
    k_cmd, k_on = 100, 120
    assert np.all(res.qd[k_cmd:k_on, 1] != 0.0)
    assert np.all(res.qd[k_on:, 1] == 0.0)
    assert not res.locked[k_on - 1, 1] and res.locked[k_on, 1]


def test_finite_brake_on_a_moving_joint_decelerates_then_holds():
    """Engaging a finite brake (H = kinetic = 0.5 N m) on a spinning free link: no impact, the
    velocity falls at the kinetic torque's rate and the joint then sticks."""
    arm = braked_arm()
    res = simulate(arm, zero(arm), q0=[0.0, 0.5], qd0=[0.0, 3.0], duration=0.6, locked=["p"],
                   effects=Effects(brake=Brake(holding_torque=0.5)), log=[])
    assert res.qd[1, 1] > 2.5  # no impact
    assert res.qd[-1, 1] == 0.0 and res.qd[-1, 0] != 0.0


def test_quantised_readings_lie_on_the_count_grid():
    arm = paper_arm()
    c = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, c, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.3,
                   effects=Effects(sensor=Sensor(counts_per_rev=4096, bias=[1e-4, -2e-4])))
    res_rad = 2 * math.pi / 4096
    counts = res.signals["q_meas"] / res_rad
    assert np.allclose(counts, np.round(counts), atol=1e-9)
    assert np.all(np.abs(res.signals["q_meas"] - res.q) <= res_rad / 2 + 2e-4 + 1e-12)


@pytest.mark.parametrize("k", [1, 3])
def test_a_k_sample_delay_shifts_the_applied_torque_by_k_samples(k):
    arm = one_link()
    res = simulate(arm, lambda t, q, qd: np.array([math.sin(20 * t) + 0.5]), q0=[0.0],
                   duration=0.2, effects=Effects(delay=k), log=[])
    ta = res.signals["tau_applied"][:, 0]
    assert np.all(ta[:k] == 0.0)
    assert np.array_equal(ta[k:], res.tau[:-k, 0])


def test_actuator_lag_gear_inertia_and_rate_limit():
    """A held command u through a lag T on a link of inertia I + N^2 J_r:
    qd(t) = u / I_eff (t - T (1 - exp(-t / T))); the rate limit bounds the steps of the input."""
    arm = one_link()
    T, N, Jr, u = 5e-3, 20.0, 1e-4, 0.3
    I_eff = I1(arm) + N ** 2 * Jr
    res = simulate(arm, const(arm, u), q0=[0.0], duration=0.05,
                   effects=Effects(actuator=Actuator(lag=T, gear=N, rotor_inertia=Jr)), log=[])
    t = res.t
    assert np.allclose(res.qd[:, 0], u / I_eff * (t - T * (1 - np.exp(-t / T))), atol=1e-10)
    res = simulate(arm, const(arm, u), q0=[0.0], duration=0.05,
                   effects=Effects(actuator=Actuator(rate_limit=10.0)), log=[])
    ta = res.signals["tau_applied"][:, 0]
    assert np.allclose(ta[:30], np.minimum(10.0 * 1e-3 * np.arange(1, 31), u))


def test_torque_noise_and_ripple():
    arm = one_link()
    eff = Effects(actuator=Actuator(noise_std=0.05))
    r1 = simulate(arm, const(arm, 0.1), q0=[0.0], duration=0.5, effects=eff, log=[],
                  rng=np.random.default_rng(3))
    r2 = simulate(arm, const(arm, 0.1), q0=[0.0], duration=0.5, effects=eff, log=[],
                  rng=np.random.default_rng(3))
    assert np.array_equal(r1.q, r2.q)
    dev = r1.signals["tau_applied"][:, 0] - 0.1
    assert abs(np.std(dev) - 0.05) < 0.006
    with pytest.raises(ConfigError, match="rng"):
        simulate(arm, const(arm, 0.1), q0=[0.0], duration=0.1, effects=eff, log=[])
    # ripple at rest: the link sees u + A sin(phase)
    A = 0.05
    res = simulate(arm, const(arm, 0.0), q0=[0.0], duration=0.01, log=[],
                   effects=Effects(actuator=Actuator(ripple=A, ripple_cycles=4,
                                                     ripple_phase=math.pi / 2)))
    assert abs(res.qd[1, 0] - A / I1(arm) * 1e-3) < 1e-3 * A / I1(arm) * 1e-3


def test_disturbance_torque_and_tip_force():
    """A joint torque from 0.1 s accelerates the free link at tau / I; a tip force F normal to
    the link is the torque F l."""
    arm = one_link()
    I = I1(arm)
    res = simulate(arm, zero(arm), q0=[0.0], duration=0.2, log=[],
                   effects=Effects(disturbances=[Disturbance(torque=0.2, joint=0, t0=0.1)]))
    assert np.all(res.qd[res.t <= 0.1, 0] == 0.0)
    assert abs(res.qd[-1, 0] - 0.2 / I * 0.1) < 1e-9
    res = simulate(arm, zero(arm), q0=[0.0], duration=0.001, log=[],
                   effects=Effects(disturbances=[Disturbance(force=[0.0, 0.5])]))
    assert abs(res.qd[-1, 0] - 0.5 * 0.4 / I * 1e-3) < 1e-9


def test_jitter_holds_the_previous_torque_for_the_drawn_time():
    """With jitter J, period k applies u_{k-1} for delta_k = J U_k, then u_k: on a free link
    qd_N = sum_k (u_{k-1} delta_k + u_k (dt - delta_k)) / I, U_k drawn from the seeded rng
    after the sensor and torque noise (Effects.draws order)."""
    arm = one_link()
    f = lambda t, q, qd: np.array([math.sin(30 * t)])  # noqa: E731
    J, dt = 5e-4, 1e-3
    a = simulate(arm, f, q0=[0.0], duration=0.2, log=[], rng=np.random.default_rng(1),
                 effects=Effects(jitter=J))
    N = a.t.size
    d = Effects(jitter=J).draws(np.random.default_rng(1), N, 1, 1)
    u = a.tau[:, 0]
    up = np.concatenate([[0.0], u[:-1]])
    delta = J * d.ujit
    impulse = np.cumsum(up * delta + u * (dt - delta))[:-1]
    assert np.allclose(a.qd[1:, 0], impulse / I1(arm), atol=1e-12)
    b = simulate(arm, f, q0=[0.0], duration=0.2, log=[])
    assert np.abs(a.qd[:, 0] - b.qd[:, 0]).max() > 1e-5


def test_velocity_estimators_on_quantised_positions():
    """Backward difference on 4096-count readings of q = sin(2 pi t): the low-pass (20 Hz)
    cuts the error of the raw difference; the model-based Kalman filter on a link driven by a
    known torque tracks the velocity to better than the raw difference."""
    dt, res = 1e-3, 2 * math.pi / 4096
    t = np.arange(0, 2, dt)
    q = np.sin(2 * math.pi * t)
    qm = np.round(q / res) * res
    v = 2 * math.pi * np.cos(2 * math.pi * t)
    errs = []
    for cutoff in (None, 20.0):
        fd = FiniteDifference(dt, cutoff=cutoff)
        m = fd.reset(qm[:1])
        est = []
        for k in range(1, t.size):
            e, m = fd.step(m, qm[k:k + 1])
            est.append(e[0])
        errs.append(np.sqrt(np.mean((np.array(est)[500:] - v[1:][500:]) ** 2)))
    assert errs[1] < 0.5 * errs[0]
    arm = one_link()
    u = 0.05
    sim = simulate(arm, const(arm, u), q0=[0.0], duration=1.0, log=[])
    kf = ModelKalman(arm, 1e-3, position_std=res / math.sqrt(12), acceleration_std=1.0)
    m = kf.reset(np.round(sim.q[0] / res) * res)
    est = []
    for k in range(1, sim.t.size):
        e, m = kf.step(m, np.round(sim.q[k] / res) * res, [u])
        est.append(e[0])
    raw = np.diff(np.round(sim.q[:, 0] / res) * res) / 1e-3
    err_kf = np.sqrt(np.mean((np.array(est) - sim.qd[1:, 0]) ** 2))
    err_raw = np.sqrt(np.mean((raw - sim.qd[1:, 0]) ** 2))
    assert err_kf < 0.2 * err_raw


def test_closed_loop_with_a_kalman_velocity_reaches_the_step():
    arm = paper_arm()
    c = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, c, q0=arm.inverse_kinematics(0.4, 0.0), duration=2.0,
                   effects=Effects(sensor=Sensor(counts_per_rev=40000, velocity="kalman")))
    assert abs(res.coord("y")[-1] - 0.05) < 2e-5
    assert np.any(res.signals["qd_meas"] != res.qd)


@pytest.mark.parametrize("build, match", [
    (lambda: Actuator(lag=-1e-3), "lag must be >= 0"),
    (lambda: Brake(holding_torque=-1.0), "holding_torque must be >= 0"),
    (lambda: Friction(coulomb=0.3, static=0.2), "static"),
    (lambda: Sensor(velocity="tacho"), "velocity"),
    (lambda: Effects(delay=-1), "delay"),
    (lambda: Effects(delay=1.5), "delay"),
    (lambda: Disturbance(torque=1.0), "joint"),
    (lambda: Friction(viscous=[0.1, 0.2, 0.3]).arrays(2), "one or 2"),
])
def test_bad_effect_values(build, match):
    with pytest.raises(ConfigError, match=match) as e:
        build()
    assert "\n" not in str(e.value)


def test_plant_side_effects_need_an_engine_that_has_them():
    from passivearm.sim import Simulator
    from passivearm.sim.loop import run_loop

    arm = one_link()
    with pytest.raises(ConfigError, match="plant-side"):
        run_loop(Simulator(arm), zero(arm), q0=[0.0], duration=0.01, log=[],
                 effects=Effects(friction=Friction(coulomb=0.1)))


def test_regularised_friction_torque_gives_nothing_at_rest():
    """The compensation form tanh(qd / eps) K: a velocity reading of 1e-8 rad/s gets 1e-8 /
    eps of the friction, not all of it (issue: sgn of noise pushes resting joints)."""
    t = friction_torque(np.array([1e-8, -1e-8, 1.0]), 0.0, 0.01, 0.01, 0.0, smoothing=1e-3)
    assert np.all(np.abs(t[:2]) < 1e-6 * 0.01 * 10)
    assert abs(t[2] - 0.01) < 1e-9
