"""Zero dynamics and advice on physics: the failed joint of a vertical two-link arm is a
pendulum whose frequency and growth rate are known in closed form."""

import math

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("mujoco")

from passivearm.analysis.advise import advise, axis_frames  # noqa: E402
from passivearm.analysis.zero_dynamics import zero_dynamics  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402

# link 2 (mass m, centre of mass l_c below joint 2 when q2 = 0, inertia I_c about it) hangs
# from joint 2 at the end of link 1; both axes along y, gravity -z
M2, LC, IC, L1 = 0.8, 0.25, 0.01, 0.4
URDF = f"""<robot name="pendulum2">
  <link name="base"/>
  <joint name="shoulder" type="continuous"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/></joint>
  <link name="upper"><inertial><origin xyz="0 0 {-L1 / 2}"/><mass value="1.2"/>
    <inertia ixx="0.02" iyy="0.02" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="elbow" type="continuous"><parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 {-L1}"/><axis xyz="0 1 0"/></joint>
  <link name="fore"><inertial><origin xyz="0 0 {-LC}"/><mass value="{M2}"/>
    <inertia ixx="{IC}" iyy="{IC}" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="tool_fix" type="fixed"><parent link="fore"/><child link="tool"/>
    <origin xyz="0 0 -0.5"/></joint>
  <link name="tool"/>
</robot>"""

W2 = M2 * 9.81 * LC / (IC + M2 * LC**2)  # omega^2 of link 2 about the held elbow


def arm():
    return load_urdf(URDF, passive=["elbow"])


def test_holding_the_shoulder_leaves_the_elbow_a_pendulum_of_known_frequency():
    a = arm()
    hang = zero_dynamics(a, ["shoulder"], np.array([0.0, 0.0]), horizon=0.5)
    assert hang.kind == "oscillatory"
    np.testing.assert_allclose(hang.frequencies, [np.sqrt(W2) / (2 * np.pi)], rtol=1e-6)
    np.testing.assert_allclose(hang.drift, 0.0, atol=1e-9)  # hanging: an equilibrium
    up = zero_dynamics(a, ["shoulder"], np.array([0.0, np.pi]), horizon=0.0)
    assert up.kind == "divergent"
    assert up.growth_rate == pytest.approx(np.sqrt(W2), rel=1e-6)  # inverted pendulum
    # the motor holds the shoulder against link 2's weight: torque = weight x moment arm
    tilted = zero_dynamics(a, ["shoulder"], np.array([0.3, 0.0]), horizon=0.0)
    g_shoulder = 9.81 * (1.2 * L1 / 2 + M2 * L1) * np.sin(0.3)  # link 2 hangs straight down
    eq = zero_dynamics(a, ["shoulder"], np.array([0.3, -0.3]), horizon=0.0)
    assert eq.hold_torque[0] == pytest.approx(g_shoulder, rel=1e-9)
    assert abs(tilted.drift[0]) > 1.0  # link 2 not vertical: it accelerates from rest


def test_holding_the_tool_makes_the_same_arm_unstable_where_mu_is_far_from_zero():
    # tool.x held: the elbow's motion is fixed by the shoulder's; hanging down is still a
    # pendulum, but holding a point beyond the centre of link 2 inverts it
    a = arm()
    q = np.array([0.2, 0.3])
    zd = zero_dynamics(a, ["tool.x"], q, horizon=0.0)
    assert abs(zd.measure) > 0.05  # 50 x the law's threshold
    assert zd.kind == "divergent"
    # hanging straight down (an equilibrium, mu = -0.1) it is divergent too, and the closed
    # loop confirms it: nudged by 1e-7 rad, the elbow runs away at the predicted rate while
    # tool.x is held
    eq = zero_dynamics(a, ["tool.x"], np.zeros(2), horizon=0.0)
    np.testing.assert_allclose(eq.drift, 0.0, atol=1e-12)
    assert eq.kind == "divergent" and abs(eq.measure) > 0.05
    eq = type(eq)(**{**eq.__dict__, "q_eq": np.zeros(2)})
    lam = eq.growth_rate
    from passivearm.control import CouplingController, Step
    from passivearm.sim import simulate

    x0 = a.coordinates(["tool.x"]).value(eq.q_eq)
    ctrl = CouplingController(a.with_actuation(torque_limit=np.inf), ["tool.x"],
                              reference=Step(x0))
    free = a.with_actuation(torque_limit=np.inf)
    res = simulate(free, ctrl, q0=eq.q_eq + [0.0, 1e-7],  # whole control periods
                   duration=math.ceil(5.5 / lam / 1e-3) * 1e-3, dt_control=1e-3)
    dev = np.abs(res.q[:, 1] - eq.q_eq[1])
    k1, k2 = np.searchsorted(res.t, [3.0 / lam, 5.0 / lam])
    rate = np.log(dev[k2] / dev[k1]) / (res.t[k2] - res.t[k1])
    assert rate == pytest.approx(lam, rel=0.05)
    assert np.abs(res.coord("tool.x") - x0).max() < 1e-6  # y held throughout
    # the elbow's own axis point: moved only by the shoulder, so holding it is the shoulder
    near = axis_frames(a, q, 1)
    assert near and near[0][1] == pytest.approx(0.0, abs=1e-12)


def test_advise_prefers_the_set_whose_zero_dynamics_do_not_diverge():
    a = arm()
    adv = advise(a, q0=np.array([0.2, 0.3]), frame="tool", horizon=0.5, verify_horizon=0.5)
    best = adv.best
    assert best.tier == 0 and best.zd.kind != "divergent"
    kinds = {c.controlled: c.zd.kind for c in adv.candidates if c.zd is not None}
    assert kinds[("tool.x",)] == "divergent"
    assert ("tool.x",) in kinds and best.controlled != ("tool.x",)
    assert "wins" in adv.why


def test_zero_dynamics_and_advice_save_and_read_back(tmp_path):
    """to_npz / from_npz keep every field (complex eigenvalues, nested candidates) exactly:
    the read-back pendulum frequency is still sqrt(W2) / 2 pi; to_csv ranks like the
    advice."""
    import csv

    from passivearm.analysis.advise import Advice
    from passivearm.analysis.zero_dynamics import ZeroDynamics
    from passivearm.errors import ConfigError

    a = arm()
    hang = zero_dynamics(a, ["shoulder"], np.array([0.0, 0.0]), horizon=0.5)
    back = ZeroDynamics.from_npz(hang.to_npz(tmp_path / "zd.npz"))
    np.testing.assert_array_equal(back.eigenvalues, hang.eigenvalues)
    assert back.eigenvalues.dtype == hang.eigenvalues.dtype
    np.testing.assert_allclose(back.frequencies, [np.sqrt(W2) / (2 * np.pi)], rtol=1e-6)
    assert back.kind == hang.kind and back.controlled == hang.controlled
    assert back.describe() == hang.describe()
    adv = advise(a, q0=np.array([0.2, 0.3]), frame="tool", horizon=0.5, verify_horizon=0.5)
    got = Advice.from_npz(adv.to_npz(tmp_path / "advice.npz"))
    assert got.table() == adv.table() and got.why == adv.why
    assert got.best.controlled == adv.best.controlled
    np.testing.assert_array_equal(got.best.zd.eigenvalues, adv.best.zd.eigenvalues)
    rows = list(csv.DictReader(adv.to_csv(tmp_path / "advice.csv").open()))
    assert [r["controlled"] for r in rows] == [" ".join(c.controlled) for c in adv.candidates]
    assert float(rows[0]["score"]) == adv.best.score
    with pytest.raises(ConfigError, match="holds no Advice"):
        Advice.from_npz(tmp_path / "zd.npz")
