"""Minimum-time brake point-to-point executed in closed loop: the optimised trajectory tracked
by the coupling law on the built-in engine (goto(planner="optimal")) and replayed on MuJoCo
(the shipped MJCF of the paper's arm), judged from the arrays."""

import numpy as np
import pytest

from passivearm.data.models import path
from passivearm.model.mjcf import load_mjcf
from passivearm.model.planar import paper_arm
from passivearm.motion.run import goto
from passivearm.optimal.modes import ModeOptions, ModeTrajectory
from passivearm.optimal.track import ModeTracker

ARM = paper_arm(torque_limit=30.0)
Q0 = ARM.inverse_kinematics(0.4, 0.0, branch=1)
GOAL = (-0.2, 0.3)  # psi goes from 96 to 106 deg; the heuristic spins, launches and catches


@pytest.fixture(scope="module")
def runs():
    heur = goto(ARM, GOAL, q0=Q0, time_limit=12.0)
    opt = goto(ARM, GOAL, q0=Q0, planner="optimal", mode_options=ModeOptions(
        holding_torque=8.0), time_limit=6.0, margin=0.5)
    return heur, opt


def _brake_torque(arm, q, qd, tau, locked):
    """lambda = M_LF qdd_F + b_L of the locked samples (N m), from the recorded arrays."""
    out = []
    for k in np.flatnonzero(locked[:, 1]):
        M, b = arm.mass_and_bias(q[k], qd[k])
        qdd0 = (tau[k, 0] - b[0]) / M[0, 0]
        out.append(M[1, 0] * qdd0 + b[1])
    return np.abs(out)


def test_optimal_goto_reaches_the_goal_faster_within_the_limits(runs):
    heur, opt = runs
    m = opt.metrics
    assert m["success"] and opt.result.status.achieved
    assert m["tip_error"] <= 1e-4 and m["max_speed"] <= 1e-3
    assert m["peak_torque"] <= 30.0 and np.abs(opt.result.tau).max() <= 30.0
    # the executed time to goal is within 1.3 x the optimised duration and beats the heuristic
    assert m["time_to_goal"] <= 1.3 * m["optimal_duration"]
    assert m["time_to_goal"] < 0.5 * heur.metrics["time_to_goal"]
    res = opt.result
    assert res.locked[-1, 1] and not res.locked[:, 1].all()  # released, then locked at the end
    lam = _brake_torque(ARM, res.q, res.qd, res.tau, res.locked)
    assert lam.max() <= 8.0 * 1.1  # the brake's holding torque (10 % for the tracking)
    assert opt.plan.duration == pytest.approx(m["optimal_duration"])


def test_replayed_on_mujoco(runs):
    from passivearm.sim.mujoco_engine import simulate_mujoco

    heur, opt = runs
    traj = ModeTrajectory.from_dict(opt.result.meta["optimal"]["trajectory"])
    assert traj.duration == pytest.approx(opt.metrics["optimal_duration"], abs=0)
    plant = load_mjcf(path("arai_tachi.xml"), passive=["psi"], brakes=["psi"],
                      torque_limit=[30.0])
    ctrl = ModeTracker(ARM, traj, tip=GOAL)
    res = simulate_mujoco(plant, ctrl, q0=Q0, duration=traj.duration + 0.6, dt_control=1e-3,
                          locked=[False, True])
    tip = np.array([plant.tip(q) if hasattr(plant, "tip") else ARM.tip(q) for q in res.q[-1:]])
    assert np.hypot(*(tip[0] - GOAL)) <= 1e-4
    assert np.abs(res.qd[-1]).max() <= 1e-3
    assert res.meta["max_passive_motor_force"] == 0.0  # no torque on psi, released or not
    assert np.abs(res.tau).max() <= 30.0
    assert res.status.achieved
    assert (~res.locked[:, 1]).any() and res.locked[-1, 1]
    k = np.flatnonzero(res.locked[:, 1] & (res.t > 0.05))
    assert np.abs(res.qd[k, 1]).max() < 1e-6  # locked means still, on MuJoCo's own state


def test_the_coupling_law_variant_tracks_it_too(runs):
    from passivearm.motion.run import measure_run
    from passivearm.sim import simulate

    _, opt = runs
    traj = ModeTrajectory.from_dict(opt.result.meta["optimal"]["trajectory"])
    ctrl = ModeTracker(ARM, traj, tip=GOAL, released="coupling")
    res = simulate(ARM, ctrl, q0=Q0, duration=traj.duration + 0.6, locked=[False, True])
    m = measure_run(res, GOAL, torque_limit=[30.0], peak=res.memory.peak)
    assert m["success"] and m["time_to_goal"] <= 1.3 * traj.duration
    assert any(e[2] == ("psi",) for e in res.memory.events)  # eq 8 on psi while released


def test_goto_refuses_the_optimal_planner_without_a_torque_limit():
    from passivearm.errors import ConfigError

    with pytest.raises(ConfigError, match="finite motor torque limit"):
        goto(paper_arm(), GOAL, q0=Q0, planner="optimal")
    with pytest.raises(ConfigError, match="planner must be"):
        goto(ARM, GOAL, q0=Q0, planner="fastest")
    with pytest.raises(ConfigError, match="released must be"):
        ModeTracker(ARM, None, released="pid")
