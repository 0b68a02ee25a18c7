"""The compiled rollout of URDF/MJCF arms (terms generated from the symbolic model) runs what
simulate runs: the same trajectory to 1e-9 over the run, on the files' own arms."""

import numpy as np
import pytest

pytest.importorskip("casadi")
pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.control import CouplingController, Ramp, SingularityPolicy, Step  # noqa: E402
from passivearm.data.models import path  # noqa: E402
from passivearm.errors import ConfigError  # noqa: E402
from passivearm.model.mjcf import load_mjcf  # noqa: E402
from passivearm.model.planar import paper_arm  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402
from passivearm.sim import simulate  # noqa: E402
from passivearm.sim.chain_rollout import chain_rollout  # noqa: E402


def _cases():
    return [
        (lambda: load_mjcf(path("planar3_rrp.xml")), ["tip.x", "tip.y"], [0.0, 0.8, 0.8],
         lambda y0: Step(y0 + np.array([0.0, 0.03])), {}, None),
        (lambda: load_urdf(path("arai_tachi.urdf")), ["tip.y"],
         paper_arm().inverse_kinematics(0.4, 0.0), lambda y0: Ramp(y0, [0.1], 0.2),
         {"policy": SingularityPolicy("damped", threshold=0.05)}, None),
        (lambda: load_urdf(path("arai_tachi.urdf")), ["tip.y"],
         paper_arm().inverse_kinematics(0.4, 0.0), lambda y0: Step(y0 + 0.02), {},
         [False, True]),  # the passive joint's brake held: computed torque on the motor
    ]


@pytest.mark.parametrize("make,names,q0,ref,kw,locked", _cases())
def test_chain_rollout_equals_simulate(make, names, q0, ref, kw, locked):
    arm = make()
    q0 = np.asarray(q0, float)
    y0 = arm.coordinates(names).value(q0)
    ctrl = CouplingController(arm, names, reference=ref(y0), **kw)
    a = chain_rollout(ctrl, q0=q0, duration=0.6, locked=locked)
    b = simulate(arm, ctrl, q0=q0, duration=0.6, locked=locked)
    assert a.q.shape == b.q.shape
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.measure, b.measure, rtol=0, atol=1e-9)
    assert np.ptp(a.q[:, list(arm.actuation.passive)]) > 0 or locked is not None


def test_chain_rollout_refuses_what_it_does_not_run():
    arm = paper_arm()
    with pytest.raises(ConfigError, match="rollout"):
        chain_rollout(CouplingController(arm, ["y"], reference=Step([0.05])),
                      q0=arm.inverse_kinematics(0.4, 0.0), duration=0.1)
    urdf = load_urdf(path("arai_tachi.urdf"))
    ctrl = CouplingController(urdf, ["tip.y"], reference=lambda t: (np.zeros(1), np.zeros(1),
                                                                    np.zeros(1)))
    with pytest.raises(ConfigError, match="Step, Ramp"):
        chain_rollout(ctrl, q0=np.zeros(2), duration=0.1)


def test_chain_rollout_equals_simulate_per_step_with_substeps():
    """4 RK4 substeps a period (the first stage on the control step's M, b): every sample of
    the first periods within 1e-12 of simulate's, the run within 1e-9 (the stops:
    tests/sim/test_joint_stops.py)."""
    arm = load_urdf(path("arai_tachi.urdf"))
    q0 = paper_arm().inverse_kinematics(0.4, 0.0)
    ctrl = CouplingController(arm, ["tip.y"], reference=Step(arm.coordinates(["tip.y"])
                                                             .value(q0) + 0.02))
    a = chain_rollout(ctrl, q0=q0, duration=0.3, substeps=4)
    b = simulate(arm, ctrl, q0=q0, duration=0.3, substeps=4)
    np.testing.assert_allclose(a.q[:6], b.q[:6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.qd[:6], b.qd[:6], rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.q, b.q, rtol=0, atol=1e-9)
    np.testing.assert_allclose(a.tau, b.tau, rtol=1e-9, atol=1e-9)
    assert np.ptp(a.q[:, 1]) > 1e-3  # the passive joint moved
