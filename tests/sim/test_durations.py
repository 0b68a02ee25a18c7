"""A duration that is not a whole number of control periods runs to exactly that time: the
last period is held for what remains (simulate, simulate_mujoco, any engine with
``step(hold=)``); the compiled rollouts run the whole periods up to it and say so."""

import math

import numpy as np
import pytest

from passivearm import paper_arm
from passivearm.control import CouplingController, Step
from passivearm.errors import ConfigError, InputError, NonFiniteError
from passivearm.sim import simulate
from passivearm.sim.loop import run_loop
from passivearm.sim.rollout import rollout
from passivearm.sim.simulator import Simulator
from passivearm.sim.timing import control_plan, whole_steps

DT = 1e-3


@pytest.fixture(scope="module")
def arm():
    return paper_arm(torque_limit=30.0)


@pytest.fixture(scope="module")
def q0(arm):
    return arm.inverse_kinematics(0.4, 0.0, branch=+1)


def zero_torque(t, q, qd):
    return np.zeros(1)


@pytest.mark.parametrize("duration, steps, last", [
    (1.2345, 1235, 0.0005), (0.011, 11, DT), (0.0105, 11, 0.0005), (3e-4, 1, 3e-4),
    (1.0 + 1e-13, 1000, DT), (2.0000001, 2001, 1e-7)])
def test_a_run_is_ceil_duration_over_dt_periods_the_last_one_shortened(duration, steps,
                                                                      last):
    k, h = control_plan(duration, DT)
    assert (k, h) == (steps, pytest.approx(last, rel=1e-6, abs=1e-15))
    assert (k - 1) * DT + h == pytest.approx(duration, rel=1e-15)
    assert whole_steps(duration, DT) == (k if h == DT else k - 1)


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan, math.inf, "1"])
def test_a_duration_that_is_not_a_positive_finite_time_is_refused(bad):
    with pytest.raises((ConfigError, InputError, NonFiniteError), match="duration"):
        control_plan(bad, DT)


def test_simulate_ends_at_the_duration_asked_and_the_controller_runs_there(arm, q0):
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, ctrl, q0=q0, duration=0.0105, dt_control=DT)
    assert res.t.size == 12 and res.t[-1] == 0.0105
    np.testing.assert_array_equal(res.t[:-1], np.arange(11) * DT)
    assert res.meta["last_period"] == pytest.approx(0.0005)
    assert res.meta["duration"] == 0.0105
    # the last sample is a control instant: the controller's torque there is logged
    assert np.isfinite(res.tau[-1]).all() and np.isfinite(res.measure[-1])
    exact = simulate(arm, ctrl, q0=q0, duration=0.011, dt_control=DT)
    assert "last_period" not in exact.meta and exact.t[-1] == pytest.approx(0.011)
    # the same run up to the last whole instant
    np.testing.assert_array_equal(res.q[:-1], exact.q[:-1])


def test_the_shortened_last_hold_is_the_physics_of_that_interval(arm, q0):
    # held zero torque: a run of 10.5 periods of 1 ms (4 RK4 steps each, the last 4 of
    # 0.125 ms) against 21 whole periods of 0.5 ms (2 RK4 steps of 0.25 ms): the same
    # motion to RK4's error
    qd0 = np.array([1.0, -2.0])
    a = simulate(arm, zero_torque, q0=q0, qd0=qd0, duration=0.0105, dt_control=DT,
                 substeps=4)
    b = simulate(arm, zero_torque, q0=q0, qd0=qd0, duration=0.0105, dt_control=5e-4,
                 substeps=2)
    assert a.t[-1] == b.t[-1] == pytest.approx(0.0105)
    np.testing.assert_allclose(a.q[-1], b.q[-1], atol=1e-11)
    np.testing.assert_allclose(a.qd[-1], b.qd[-1], atol=1e-9)
    # and it moved: the shortened hold is not skipped
    c = simulate(arm, zero_torque, q0=q0, qd0=qd0, duration=0.010, dt_control=DT,
                 substeps=4)
    assert np.abs(a.q[-1] - c.q[-1]).max() > 1e-4


@pytest.mark.parametrize("velocity", ["difference", "kalman"])
def test_the_velocity_estimate_after_the_shortened_hold_is_over_that_hold(arm, q0, velocity):
    # coasting (no torque, no gravity in the plane): the estimate at the last instant,
    # 0.5 ms after the one before, is as good as at the instants before it (a difference
    # over the full 1 ms would halve it)
    from passivearm.sim.effects import Sensor

    res = simulate(arm, zero_torque, q0=q0, qd0=[1.0, -2.0], duration=0.0305, dt_control=DT,
                   sensor=Sensor(velocity=velocity, resolution=2 * np.pi / 2**20))
    err = np.abs(res.signals["qd_meas"] - res.qd).max(axis=1)
    assert err[-1] <= 2 * err[-6:-1].max() + 1e-9, err[-6:]
    assert err[-1] < 0.05


def test_an_engine_that_cannot_hold_a_shorter_period_is_refused_in_one_line(arm, q0):
    class WholePeriods(Simulator):
        def step(self, tau):  # noqa: D102  (no hold=)
            return super().step(tau)

    sim = WholePeriods(arm, dt_control=DT)
    with pytest.raises(ConfigError, match=r"cannot hold a shorter last period.*0\.01 s or"):
        run_loop(sim, zero_torque, q0=q0, duration=0.0105)
    res = run_loop(sim, zero_torque, q0=q0, duration=0.011)
    assert res.t[-1] == pytest.approx(0.011)


def test_the_compiled_rollout_runs_whole_periods_and_says_so(arm, q0):
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = rollout(ctrl, q0=q0, duration=0.0505)
    assert res.t[-1] == pytest.approx(0.050) and res.t.size == 51
    assert res.meta["t_end"] == pytest.approx(0.050)
    assert "0.0505" in res.meta["note"] and "whole" in res.meta["note"]
    ref = simulate(arm, ctrl, q0=q0, duration=0.0505, dt_control=DT)
    np.testing.assert_allclose(res.q, ref.q[:-1], atol=1e-12)
    whole = rollout(ctrl, q0=q0, duration=0.05)
    assert "note" not in whole.meta and "t_end" not in whole.meta


def test_a_scenario_whose_duration_is_not_a_multiple_of_dt_runs(tmp_path):
    from passivearm.scenario import load_scenario

    p = tmp_path / "s.toml"
    p.write_text('name = "s"\n[arm]\nmodel = "paper"\ntorque_limit = 40.0\n[initial]\n'
                 'tip = [0.4, 0.0]\n[control]\ncontrolled = ["y"]\n[reference]\n'
                 'type = "step"\ntarget = [0.05]\n[simulation]\nduration = 0.0505\n'
                 'dt = 0.001\n')
    res, _ = load_scenario(p).run()
    assert res.t[-1] == 0.0505
