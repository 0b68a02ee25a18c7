"""The brake-mode trajectory optimiser (passivearm.optimal.modes) on the paper's arm: the
minimum time over a locked-released-locked sequence, its constraints held at the nodes and
by the fine roll-out, and its refusals."""

import json

import numpy as np
import pytest

from passivearm.errors import ConfigError, OptimisationError
from passivearm.model.planar import paper_arm
from passivearm.motion.run import goto
from passivearm.optimal.modes import (
    ModeOptions,
    ModeTrajectory,
    dense,
    optimise_modes,
    warm_from_run,
)

ARM = paper_arm(torque_limit=30.0)
Q0 = ARM.inverse_kinematics(0.4, 0.0, branch=1)
GOAL = (0.3, 0.3)
LRL = (("psi",), (), ("psi",))


@pytest.fixture(scope="module")
def heuristic():
    return goto(ARM, GOAL, q0=Q0)


def test_minimum_time_beats_the_heuristic_and_holds_every_constraint(heuristic):
    warm = warm_from_run(heuristic.result)
    assert warm.modes == ((), ("psi",))  # the heuristic's couple phase, then the lock
    opt = ModeOptions(holding_torque=4.0)
    tr = optimise_modes(ARM, Q0, tip=GOAL, warm=warm, modes=LRL, options=opt)
    assert tr.duration < 0.5 * heuristic.metrics["time_to_goal"]
    assert np.all(tr.durations >= 0)
    xe = tr.x[-1][-1]
    assert np.hypot(*(ARM.tip(xe[:2]) - GOAL)) < 1e-9 and np.abs(xe[2:]).max() < 1e-9
    assert np.allclose(tr.x[0][0], np.r_[Q0, 0, 0], atol=1e-12)
    for k in range(len(LRL) - 1):  # continuity at the phase boundaries
        assert np.allclose(tr.x[k][-1], tr.x[k + 1][0], atol=1e-9)
    bound = 0.85 * 30.0
    for k, mode in enumerate(tr.modes):
        assert np.abs(tr.u[k]).max() <= bound + 1e-6
        if mode:  # locked: psi still, the brake's torque within its holding torque
            assert np.abs(tr.x[k][:, 3]).max() < 1e-9
            assert np.ptp(tr.x[k][:, 1]) < 1e-9
            assert np.abs(tr.brake[k]).max() <= 4.0 + 1e-6
    # some phase used the holding torque's bound or the torque's: the time is not free
    used = max(np.abs(b).max() for b in tr.brake if b.size)
    assert used > 3.9 or max(np.abs(u).max() for u in tr.u) > bound - 1e-3
    # the fine roll-out of the held torques reaches the goal at rest (the RK4 nodes are the
    # model's trajectory, not just a discretisation that agrees with itself)
    t, q, qd, qdd, u, ph = dense(ARM, tr, 2.5e-4)
    assert abs(t[-1] - tr.duration) < 1e-9
    assert np.hypot(*(ARM.tip(q[-1]) - GOAL)) < 1e-5 and np.abs(qd[-1]).max() < 1e-4
    # as plain data and back: the same numbers
    back = ModeTrajectory.from_dict(json.loads(json.dumps(tr.as_dict())))
    assert back.modes == tr.modes and np.array_equal(back.durations, tr.durations)
    assert all(np.array_equal(a, b) for a, b in zip(back.x, tr.x, strict=True))
    assert all(np.array_equal(a, b) for a, b in zip(back.brake, tr.brake, strict=True))


def test_a_weak_brake_bounds_the_locked_phases(heuristic):
    warm = warm_from_run(heuristic.result)
    free = optimise_modes(ARM, Q0, tip=GOAL, warm=warm, modes=LRL)
    tight = optimise_modes(ARM, Q0, tip=GOAL, warm=warm, modes=LRL,
                           options=ModeOptions(holding_torque=1.0))
    peak = [max(np.abs(b).max() for b in tr.brake if b.size) for tr in (free, tight)]
    assert peak[0] > 2.0  # unbounded, the minimum-time plan leans on the brake
    assert 0.99 < peak[1] <= 1.0 + 1e-6  # bounded, the bound is active and held


def test_joint_goal_without_warm_start_and_joint_limits():
    qg = Q0 + np.array([0.6, -0.8])
    lim = np.array([[-np.pi, np.pi], [Q0[1] - 0.85, Q0[1] + 0.05]])
    tr = optimise_modes(ARM, Q0, q_goal=qg, modes=((), ("psi",)),
                        options=ModeOptions(joint_limits=lim, velocity_limit=8.0))
    allx = np.vstack(tr.x)
    assert np.allclose(allx[-1, :2], qg, atol=1e-9)
    assert np.all(allx[:, 1] >= lim[1, 0] - 1e-9) and np.all(allx[:, 1] <= lim[1, 1] + 1e-9)
    assert np.abs(allx[:, 2:]).max() <= 8.0 + 1e-9


def test_refusals(heuristic):
    warm = warm_from_run(heuristic.result)
    with pytest.raises(ConfigError, match="not a joint"):
        optimise_modes(ARM, Q0, tip=GOAL, modes=(("elbow",),), warm=warm)
    with pytest.raises(ConfigError, match="no brake"):
        optimise_modes(ARM, Q0, tip=GOAL, modes=(("phi",),), warm=warm)
    with pytest.raises(ConfigError, match="exactly one goal"):
        optimise_modes(ARM, Q0, modes=LRL, warm=warm)
    with pytest.raises(ConfigError, match="finite motor torque"):
        optimise_modes(paper_arm(), Q0, tip=GOAL, modes=LRL, warm=warm)
    with pytest.raises(ConfigError, match="intervals"):
        ModeOptions(intervals=1)
    with pytest.raises(OptimisationError, match="did not converge.*try another warm start"):
        optimise_modes(ARM, Q0, tip=GOAL, warm=warm, modes=LRL,
                       options=ModeOptions(max_iter=2))
