"""The hardware loop makes the same controller call as the simulator."""

import numpy as np
import pytest

from passivearm import CouplingController, NonFiniteError, Simulator, Step, paper_arm, simulate
from passivearm.hardware import ControlLoop, simulated_io


def test_loop_on_simulated_hardware_equals_simulate():
    arm = paper_arm(torque_limit=20.0)
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    ref = simulate(arm, ctrl, q0=q0, duration=0.5)
    sim = Simulator(arm)
    sim.reset(q0)
    read, write = simulated_io(sim)
    stats = ControlLoop(ctrl, read=read, write=write).run(0.5, realtime=False)
    assert stats.steps == 500
    np.testing.assert_array_equal(sim.q, ref.q[-1])
    assert np.abs(ref.tau).max() == 20.0  # saturation and anti-windup took part


def test_loop_sends_zero_torque_when_the_controller_fails():
    arm = paper_arm()
    sent = []
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    states = iter([(np.array([0.1, 1.0]), np.zeros(2), np.zeros(2, bool)),
                   (np.array([0.1, np.nan]), np.zeros(2), np.zeros(2, bool))])
    loop = ControlLoop(ctrl, read=lambda: next(states), write=lambda tau, lk: sent.append(tau))
    with pytest.raises(NonFiniteError, match="not finite"):
        loop.run(0.01, realtime=False)
    assert sent[-1][0] == 0.0 and sent[0][0] != 0.0


def test_a_period_without_a_fresh_reading_holds_and_calls_no_controller():
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    readings = iter([(q, np.zeros(2), np.zeros(2, bool)), None, None,
                     (q, np.zeros(2), np.zeros(2, bool))])
    calls, sent, held, seen, stopped = [], [], [], [], []

    class Counting(CouplingController):
        def compute(self, t, *a, **k):
            calls.append(t)
            return super().compute(t, *a, **k)

    ctrl = Counting(arm, ["y"], reference=Step([0.05]))
    loop = ControlLoop(ctrl, read=lambda: next(readings), write=lambda tau, lk: sent.append(tau),
                       hold=lambda: held.append(1), stop=lambda: stopped.append(1),
                       monitor=lambda k, t, q, qd, p: seen.append((k, p.saturated)),
                       torque_limit=[20.0])
    stats = loop.run(4e-3, realtime=False)
    assert calls == [0.0, 3e-3] and len(sent) == 2 and held == [1, 1] and stopped == [1]
    assert [k for k, _ in seen] == [0, 3] and stats.held == 2 and stats.steps == 4


def test_an_overrun_is_caught_up_or_skipped():
    arm = paper_arm()
    q = arm.inverse_kinematics(0.4, 0.0)
    now = [0.0]
    ts = {"catch_up": [], "skip": []}

    def clock():
        return now[0]

    def sleep(s):
        now[0] += s

    for mode in ts:
        now[0] = 0.0
        ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))

        def read(mode=mode):
            if len(ts[mode]) == 2:
                now[0] += 3.5e-3          # the third period takes 3.5 periods
            return q, np.zeros(2), np.zeros(2, bool)

        loop = ControlLoop(ctrl, read=read, write=lambda tau, lk: None, clock=clock,
                           sleep=sleep, overrun=mode,
                           monitor=lambda k, t, q, qd, p, mode=mode: ts[mode].append(t))
        stats = loop.run(8e-3)
        # catching up, the periods at 3 and 4 ms start late too (at 5.5 ms)
        assert stats.misses == {"catch_up": 3, "skip": 1}[mode]
    assert np.allclose(ts["catch_up"], np.arange(8) * 1e-3)
    assert np.allclose(ts["skip"], [0, 1e-3, 2e-3, 6e-3, 7e-3])
