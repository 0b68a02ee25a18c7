"""Friction compensation does not push resting joints: the controller's Coulomb term is
regularised below a stated velocity threshold, so velocity noise at rest is not taken for
motion (docs/models.md)."""

import numpy as np
import pytest

pytest.importorskip("mujoco")

from passivearm.control import CouplingController, Step  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.sim.mujoco_engine import simulate_mujoco  # noqa: E402

# a 3-link arm in a vertical plane whose last motor failed, the failed link hanging straight
# down; the two motors hold their links against gravity through gearboxes with MuJoCo dry
# friction 0.05 N m (a loaded joint at rest only creeps, by MuJoCo's soft constraint)
ARM = """
<mujoco>
  <option gravity="0 0 -9.81"/>
  <compiler inertiafromgeom="false"/>
  <default><joint axis="0 1 0" frictionloss="0.05" damping="0.01"/></default>
  <worldbody>
    <body name="l1"><joint name="j1"/>
      <inertial pos="0.15 0 0" mass="1.0" diaginertia="1e-3 0.008 0.008"/>
      <body name="l2" pos="0.3 0 0"><joint name="j2"/>
        <inertial pos="0.12 0 0" mass="0.7" diaginertia="1e-3 0.004 0.004"/>
        <body name="l3" pos="0.25 0 0"><joint name="j3" frictionloss="0"/>
          <inertial pos="0.08 0 0" mass="0.3" diaginertia="1e-4 0.001 0.001"/>
          <site name="tip" pos="0.16 0 0"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="j1" ctrllimited="true" ctrlrange="-20 20"/>
    <motor joint="j2" ctrllimited="true" ctrlrange="-20 20"/>
  </actuator>
</mujoco>"""


def hold(friction_velocity):
    arm = load_mjcf(ARM, friction_velocity=friction_velocity)
    assert arm.actuation.passive == (2,)
    q0 = np.array([-0.3, -0.8, 1.1 + np.pi / 2])  # link 3 hangs: -0.3 - 0.8 + 1.1 = 0
    names = ["j1", "j2"]  # hold the two motors where they are
    ctrl = CouplingController(arm, names, reference=Step(q0[:2]))
    res = simulate_mujoco(arm, ctrl, q0=q0, duration=2.0, substeps=2)
    return res, q0


def test_creep_at_rest_is_not_compensated_as_motion():
    res, q0 = hold(None)  # the default threshold, 0.01 rad/s
    assert np.abs(res.q - q0).max() < 1e-9  # nothing moves
    assert res.achieved
    # the bare sgn(qd) of a ~1e-15 rad/s creep adds the full 0.05 N m from the second sample
    bare, _ = hold(0.0)
    kick = np.abs(bare.tau[1] - res.tau[1])
    assert kick.max() == pytest.approx(0.05, rel=0.05)
    drift = np.abs(bare.q - q0).max(axis=0)
    assert drift.min() > 1e-3  # every joint, the failed one too, is pushed off
    assert not bare.achieved and bare.status.status == "tracking_lost"
