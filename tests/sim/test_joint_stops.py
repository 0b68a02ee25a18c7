"""Joint stops: the built-in engine stops a joint at its range as MuJoCo's limit does (an
inelastic stop), the compiled chain rollout runs the same stops, and a run that reaches a
stop, lets the free motion grow or lets a brake slip is NOT achieved (the verdict is true
to the arrays)."""

import numpy as np
import pytest

import passivearm as pa
from passivearm.sim.result import SimResult
from passivearm.sim.status import GROWTH_FLOOR, SLIP_TOL, assess

pytest.importorskip("pinocchio")


def _inertial(m, x):
    return (f'<inertial><origin xyz="{x} 0 0"/><mass value="{m}"/><inertia ixx="1e-3" '
            'iyy="1e-2" izz="1e-2" ixy="0" ixz="0" iyz="0"/></inertial>')


# two links in a vertical plane; the elbow (no motor) may turn +-0.6 rad
URDF = f"""<robot name="two_stop">
  <link name="base"/>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="upper">{_inertial(1.0, 0.15)}</link>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0.3 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.6" effort="0" velocity="5"/></joint>
  <link name="fore">{_inertial(0.5, 0.12)}</link>
  <joint name="tip_mount" type="fixed"><parent link="fore"/><child link="tip"/>
    <origin xyz="0.25 0 0"/></joint>
  <link name="tip"/>
</robot>"""


def hold_shoulder(t, q, qd):
    return np.array([-20.0 * q[0] - 2.0 * qd[0]])


def test_the_builtin_stop_is_inelastic_and_holds_the_joint_while_pushed():
    arm = pa.load_urdf(URDF, passive=["elbow"])
    res = pa.simulate(arm, hold_shoulder, q0=np.zeros(2), duration=0.5, substeps=4)
    e = res.q[:, 1]
    assert e.max() == 0.6 and np.all(e <= 0.6)  # put on the stop, never through it
    k = int(np.argmax(e >= 0.6))
    assert np.all(e[k:] == 0.6)  # gravity keeps pushing it: held there
    assert np.all(res.qd[k:, 1] == 0.0)  # the velocity into the stop removed
    hit = res.meta["joint_stops"][0]
    assert hit["joint"] == "elbow" and hit["side"] == "upper"
    assert res.t[k - 1] < hit["t"] <= res.t[k] and hit["speed"] > 5.0
    # and off the stop again once pushed away (the shoulder swung back up)
    def swing(t, q, qd):
        return np.array([-20.0 * (q[0] + 1.2 * (t > 0.3)) - 2.0 * qd[0]])
    back = pa.simulate(arm, swing, q0=np.zeros(2), duration=0.6, substeps=4)
    assert back.q[-1, 1] < 0.6 - 1e-3
    free = pa.simulate(arm, hold_shoulder, q0=np.zeros(2), duration=0.5, substeps=4,
                       limits=False)
    assert free.q[:, 1].max() > 0.8 and "joint_stops" not in free.meta
    assert free.status.status == "joint_limit"  # through the stop: judged on the arrays


def test_both_engines_stop_the_joint_alike_and_give_the_same_verdict():
    pytest.importorskip("mujoco")
    from passivearm.sim.mujoco_engine import simulate_mujoco

    arm = pa.load_urdf(URDF, passive=["elbow"])
    b = pa.simulate(arm, hold_shoulder, q0=np.zeros(2), duration=0.5, substeps=4)
    m = simulate_mujoco(arm, hold_shoulder, q0=np.zeros(2), duration=0.5, substeps=4)
    for r in (b, m):
        assert r.status.status == "joint_limit" and not r.achieved
        ev = next(e for e in r.events if e.kind == "joint_limit")
        assert ev.detail["joint"] == "elbow" and ev.detail["passive"]
        assert ev.detail["side"] == "upper" and "elbow reached its upper stop" in r.status.message
    eb = next(e for e in b.events if e.kind == "joint_limit")
    em = next(e for e in m.events if e.kind == "joint_limit")
    assert em.t == pytest.approx(eb.t, abs=2e-3)
    assert em.detail["speed"] == pytest.approx(eb.detail["speed"], rel=0.03)
    # MuJoCo's limit is soft (solref 0.02 s): it lets the joint in by a few centiradians
    # for a few periods; the built-in stop is its hard limit
    assert np.abs(b.q - m.q).max() < 0.06
    np.testing.assert_allclose(b.q[-1], m.q[-1], atol=5e-3)
    assert np.abs(b.q[:, 0] - m.q[:, 0]).max() < 0.02


def test_the_chain_rollout_runs_the_same_stops():
    pytest.importorskip("casadi")
    from passivearm.sim.chain_rollout import chain_rollout

    arm = pa.load_urdf(URDF, passive=["elbow"])
    ctrl = pa.CouplingController(arm, ["shoulder"], reference=pa.Step([0.8]))
    a = chain_rollout(ctrl, q0=np.zeros(2), duration=0.3, substeps=2)
    s = pa.simulate(arm, ctrl, q0=np.zeros(2), duration=0.3, substeps=2)
    np.testing.assert_allclose(a.q, s.q, rtol=0, atol=1e-9)
    assert np.abs(a.q[:, 1]).max() == 0.6
    assert a.status.status == s.status.status == "joint_limit"
    assert a.meta["joint_stops"][0]["t"] == pytest.approx(s.meta["joint_stops"][0]["t"])


def _result(t, q, qd, *, locked=None, ref=None, active=(0,)):
    n = q.shape[1]
    N = t.size
    return SimResult(t=t, q=q, qd=qd, tau=np.zeros((N, len(active))),
                     locked=np.zeros((N, n), bool) if locked is None else locked,
                     measure=np.full(N, np.nan), p=q[:, :1].copy(),
                     ref=np.zeros((N, 1)) if ref is None else ref,
                     joint_names=("a", "p"), coord_names=("a",), controlled=("a",),
                     active=active, meta={"duration": float(t[-1]), "t_settle": 0.1})


def test_a_growing_free_motion_is_not_achieved_and_a_decaying_one_is():
    t = np.linspace(0.0, 4.0, 401)
    for sigma, grows in ((0.8, True), (-0.8, False)):
        p = 0.01 * np.exp(sigma * t) * np.sin(8 * t)
        qd = np.gradient(p, t)
        st = assess(_result(t, np.column_stack([np.zeros_like(t), p]),
                            np.column_stack([np.zeros_like(t), qd])))
        assert ("free_motion" in st.kinds()) is grows
        assert st.achieved is (not grows)
        if grows:
            ev = next(e for e in st.events if e.kind == "free_motion")
            assert ev.detail["joint"] == "p" and ev.detail["peak_last"] > GROWTH_FLOOR
            assert st.status == "free_motion" and "free motion of p grows" in st.message


def test_a_slipping_brake_is_a_slip_with_its_angle_not_a_singularity():
    t = np.linspace(0.0, 1.0, 101)
    p = np.where(t > 0.5, 0.02 * (t - 0.5), 0.0)  # braked, then creeping
    locked = np.zeros((t.size, 2), bool)
    locked[:, 1] = True
    res = _result(t, np.column_stack([np.zeros_like(t), 0.3 + p]), np.zeros((t.size, 2)),
                  locked=locked)
    st = assess(res, error=pa.DynamicSingularityError("the law met mu = 0", measure=0.0))
    assert st.status == "brake_slip" and not st.achieved
    ev = next(e for e in st.events if e.kind == "brake_slip")
    assert ev.detail["slipped"] == pytest.approx(0.01) and ev.detail["joint"] == "p"
    assert 0.5 < ev.t <= 0.5 + SLIP_TOL / 0.02 + 0.011
    held = _result(t, np.column_stack([np.zeros_like(t), np.full_like(t, 0.3)]),
                   np.zeros((t.size, 2)), locked=locked)
    assert assess(held).status == "achieved"


@pytest.mark.parametrize("factor", [0.7, 1.3])
def test_a_finite_brake_that_slips_is_reported_with_the_slipped_angle(factor):
    from test_effects import braked_arm, const, holding_load

    from passivearm.sim.effects import Brake, Effects

    arm = braked_arm()
    H = factor * holding_load(arm, 2.0)
    res = pa.simulate(arm, const(arm, 2.0), q0=[0.0, 0.5], duration=0.05, locked=["p"],
                      effects=Effects(brake=Brake(holding_torque=H)), log=[])
    travel = float(np.abs(res.q[:, 1] - 0.5).max())
    if factor < 1:
        assert res.status.status == "brake_slip" and not res.achieved
        ev = next(e for e in res.events if e.kind == "brake_slip")
        assert ev.detail["joint"] == "p" and ev.detail["slipped"] == pytest.approx(travel)
        assert "brake slipped" in res.status.message
    else:
        assert travel == 0.0 and res.status.status == "ran" and res.achieved
