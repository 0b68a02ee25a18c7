"""The reference and the controlled coordinates' kinematics are evaluated once per control
period (PeriodInputs) and shared by the controller and the record: counted on a stub arm
whose coordinate sets count their evaluations and a reference that counts its calls."""

import numpy as np
import pytest

from passivearm.control import CouplingController, Step
from passivearm.control.interface import Tracker
from passivearm.model.base import CoordinateSet
from passivearm.model.planar import PlanarArm, paper_arm
from passivearm.sim import Effects, Sensor, simulate

DT, DURATION = 1e-3, 0.02
INSTANTS = 21  # 20 periods: the controller runs at t = 0, 1 ms, ..., 20 ms


class CountingCoords(CoordinateSet):
    """The planar arm's own coordinates, counting every evaluation on the arm's counter."""

    def __init__(self, inner, counter):
        self.inner, self.counter = inner, counter
        self.names, self.arm = inner.names, inner.arm

    def evaluate(self, q, qd):
        self.counter["kinematics"] += 1
        return self.inner.evaluate(q, qd)


class CountingArm(PlanarArm):
    """A planar arm whose coordinate sets count (so the controller takes its generic path,
    the one that evaluates the coordinates in Python)."""

    def __init__(self, *a, **k):
        super().__init__(*a, **k)
        self.counter = {"kinematics": 0}

    def coordinates(self, names):
        return CountingCoords(super().coordinates(names), self.counter)


class CountingStep:
    """Step([y]) counting its calls."""

    def __init__(self, target):
        self.step, self.calls = Step([target]), 0

    def __call__(self, t):
        self.calls += 1
        return self.step(t)


def _arm():
    base = paper_arm()
    arm = CountingArm.from_table(base.params, gravity=base.gravity,
                                 passive=base.actuation.passive)
    np.testing.assert_array_equal(arm.params, base.params)
    return arm


@pytest.fixture
def setup():
    arm = _arm()
    q0 = arm.inverse_kinematics(0.4, 0.0)
    ref = CountingStep(0.05)
    ctrl = CouplingController(arm, ["y"], reference=ref)
    assert isinstance(ctrl, Tracker) and ctrl.takes_kinematics
    ref.calls, arm.counter["kinematics"] = 0, 0
    return arm, q0, ref, ctrl


def test_reference_and_kinematics_once_per_period(setup):
    arm, q0, ref, ctrl = setup
    res = simulate(arm, ctrl, q0=q0, duration=DURATION, dt_control=DT, log=["y"])
    assert res.t.size == INSTANTS
    assert ref.calls == INSTANTS  # not twice: the controller and the record share it
    assert arm.counter["kinematics"] == INSTANTS
    # the record holds what was shared: y of the true state, and y_d
    plain = paper_arm()
    y = np.array([plain.coordinates(["y"]).value(q)[0] for q in res.q])
    np.testing.assert_allclose(res.p[:, 0], y, rtol=0, atol=1e-14)
    np.testing.assert_array_equal(res.ref[:, 0], 0.05)
    # and the run is the fused planar path's (the same numbers through the other path)
    fused = simulate(plain, CouplingController(plain, ["y"], reference=Step([0.05])), q0=q0,
                     duration=DURATION, dt_control=DT, log=["y"])
    np.testing.assert_allclose(res.q, fused.q, rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.tau, fused.tau, rtol=0, atol=1e-9)
    assert res.p[-1, 0] > res.p[0, 0]  # it moved toward the step


def test_a_thinned_record_still_evaluates_once_per_period(setup):
    arm, q0, ref, ctrl = setup
    res = simulate(arm, ctrl, q0=q0, duration=DURATION, dt_control=DT, log=["y"],
                   record_every=5)
    assert res.t.size == 5
    assert ref.calls == INSTANTS and arm.counter["kinematics"] == INSTANTS


def test_under_sensor_effects_the_record_reads_the_true_state(setup):
    """The controller's kinematics are on the sensed state; the record's coordinates are the
    plant's, on the true state: a second evaluation, of a different state."""
    arm, q0, ref, ctrl = setup
    res = simulate(arm, ctrl, q0=q0, duration=DURATION, dt_control=DT, log=["y"],
                   effects=Effects(sensor=Sensor(noise=1e-3)), rng=np.random.default_rng(3))
    assert ref.calls == INSTANTS
    assert arm.counter["kinematics"] == 2 * INSTANTS
    plain = paper_arm()
    y = np.array([plain.coordinates(["y"]).value(q)[0] for q in res.q])
    np.testing.assert_allclose(res.p[:, 0], y, rtol=0, atol=1e-14)
    ys = np.array([plain.coordinates(["y"]).value(q)[0] for q in res.signals["q_meas"]])
    assert np.abs(ys - y).max() > 1e-5  # the sensed state is not the true one
