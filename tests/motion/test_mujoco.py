"""The PTP executor on MuJoCo's physics (another engine, same controller object)."""

import numpy as np
import pytest

pytest.importorskip("mujoco")

from passivearm import paper_arm  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.motion import PTPController  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402


@pytest.mark.parametrize("goal", [(0.3, 0.3), (0.1, 0.05), (0.25, -0.2)],
                         ids=["couple", "cross band", "below"])
def test_ptp_on_mujoco_reaches_goal_at_rest(goal):
    plant = load_mjcf(path("arai_tachi.xml"))
    arm = paper_arm(torque_limit=30.0)
    q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)
    ctrl = PTPController(arm, goal, q0=q0)
    # the plan's time is not a whole number of control periods: the run ends at it exactly
    duration = ctrl.plan.duration + 2.0
    assert abs(duration / 1e-3 - round(duration / 1e-3)) > 1e-6
    res = simulate_mujoco(plant, ctrl, q0=q0, duration=duration, log=[])
    assert res.t[-1] == duration
    assert np.hypot(*(arm.tip(res.q[-1]) - goal)) < 1e-4
    assert np.abs(res.qd[-1]).max() < 1e-3
    # the brake was used: released, then locked and holding
    lk = res.locked[:, 1]
    assert (~lk).any() and lk[-1]
    k = np.flatnonzero(~lk)[-1] + 1
    assert np.ptp(res.q[k:, 1]) < 1e-9
