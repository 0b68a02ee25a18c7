"""Brake point-to-point motion: the tip reaches the goal at rest, passive joints get no motor
torque, locked brakes hold, the coupling phases stay out of the singular band, bad input."""

import json
import math

import numpy as np
import pytest

from passivearm import PlanarArm, paper_arm, simulate
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    KinematicSingularityError,
    UnreachableError,
)
from passivearm.motion import NotAtRestError, PTPController, PTPOptions, plan_ptp
from passivearm.motion.ptp import growth_index
from passivearm.motion.ptp.planner import _passive_measure
from passivearm.motion.reference import Quintic
from passivearm.motion.run import GOAL_TOL, REST_SPEED, goto

LIMIT = 30.0
PSI_SING = math.acos(-2.0 / 3.0)  # 131.8 deg: M_21 = 0, y = psi is singular
R_SING = 2 * 0.3 * math.cos(PSI_SING / 2)  # 0.245 m


@pytest.fixture(scope="module")
def arm():
    return paper_arm(torque_limit=LIMIT)


def _pairs():
    """Seeded (start tip, branch, goal) pairs covering: no crossing, crossing the band
    folding and unfolding, a goal inside the band, a start inside the band."""
    rng = np.random.default_rng(2024)
    out = []
    for _ in range(3):
        r, th = 0.6 * np.sqrt(rng.uniform(0.2, 1)), rng.uniform(-np.pi, np.pi)
        r2, th2 = 0.6 * np.sqrt(rng.uniform(0.05, 1)), rng.uniform(-np.pi, np.pi)
        out.append(((r * np.cos(th), r * np.sin(th)), int(rng.choice([-1, 1])),
                    (r2 * np.cos(th2), r2 * np.sin(th2))))
    out += [((0.4, 0.0), +1, (0.1, 0.05)),            # folds across cos(psi) = -2/3
            ((0.05, -0.1), -1, (-0.3, 0.35)),          # unfolds across it
            ((0.4, 0.0), -1, (0.0, R_SING + 1e-4)),    # goal inside the band: caught
            ((R_SING, 0.0), +1, (0.2, 0.3))]           # start on the singular set
    return out


@pytest.fixture(scope="module")
def runs(arm):
    return [(s, b, g, goto(arm, g, q0=arm.inverse_kinematics(*s, branch=b)))
            for s, b, g in _pairs()]


def test_reaches_goal_within_0p1_mm_at_rest(runs):
    for s, b, g, run in runs:
        m = run.metrics
        tip = run.result.p[-1]
        assert np.hypot(*(tip - np.asarray(g))) < GOAL_TOL, (s, b, g, m)
        assert np.abs(run.result.qd[-1]).max() < REST_SPEED, (s, b, g, m)
        assert m["success"] and m["peak_torque"] <= LIMIT, (s, b, g, m)
        assert np.isfinite(m["time_to_goal"])


def test_crossing_uses_the_brake_and_a_coast(runs):
    kinds = [[p.kind for p in run.executed] for *_, run in runs]
    assert "launch" in kinds[3] and "launch" in kinds[4]
    # the goal in the band was reached (caught) without a coupling phase ending there
    assert "launch" in kinds[5]
    assert "escape" in kinds[6]


def test_passive_joint_receives_no_motor_torque(arm, runs):
    """Inverse dynamics of the simulated trajectory: tau_full = M qdd + b (midpoint rule).
    Released, the passive joint's generalised force is zero; the active joint's equals the
    commanded torque; locked, the brake supplies a non-zero torque."""
    _, _, _, run = runs[3]
    res = run.result
    dt = res.t[1] - res.t[0]
    free, held = [], []
    for k in range(0, len(res.t) - 1, 7):
        if res.locked[k, 1] != res.locked[k + 1, 1]:
            continue
        qm = 0.5 * (res.q[k] + res.q[k + 1])
        vm = 0.5 * (res.qd[k] + res.qd[k + 1])
        M, b = arm.mass_and_bias(qm, vm)
        tau_full = M @ ((res.qd[k + 1] - res.qd[k]) / dt) + b
        scale = max(1e-3, abs(res.tau[k, 0]))
        if not res.locked[k, 1]:
            assert abs(tau_full[1]) < 1e-3 * scale + 1e-5
            assert abs(tau_full[0] - res.tau[k, 0]) < 1e-3 * scale + 1e-5
            free.append(k)
        else:
            held.append(abs(tau_full[1]))
    assert len(free) > 100 and max(held) > 1e-2


def test_locked_brake_holds(runs):
    for *_, run in runs:
        res = run.result
        lk = res.locked[:, 1]
        starts = np.flatnonzero(lk[1:] & ~lk[:-1]) + 1
        if lk[0]:
            starts = np.r_[0, starts]
        for a in starts:
            e = a + int(np.argmax(~lk[a:])) if (~lk[a:]).any() else len(lk)
            psi = res.q[a:e, 1]
            assert np.ptp(psi) == 0.0
            assert np.all(res.qd[a:e, 1] == 0.0)


def test_coupling_phases_stay_out_of_the_band(arm, runs):
    """Every executed phase with y = psi keeps |mu| above the switching threshold."""
    opt = PTPOptions()
    for *_, run in runs:
        res = run.result
        for ph in run.executed:
            if ph.kind != "couple" or ph.controlled != ("psi",):
                continue
            k = (res.t >= ph.t_start) & (res.t < ph.t_end)
            assert np.abs(res.measure[k]).min() >= opt.mu_switch
    # and the measure of y = psi depends on psi alone, vanishing at cos(psi) = -2/3
    for phi in (-2.0, 0.0, 1.3):
        assert abs(_passive_measure(arm, np.array([phi, PSI_SING]), 1)) < 1e-9
        assert abs(_passive_measure(arm, np.array([phi, 1.0]), 1)) == pytest.approx(
            abs(_passive_measure(arm, np.array([0.0, 1.0]), 1)))


def test_folding_by_coupling_runs_away_unfolding_does_not(arm):
    """Why folding moves are launched: under y = psi the motor's zero dynamics grow with
    the folding distance (growth index), and a direct coupling fold from 96 to 125 deg hits
    the torque limit, while the reverse (unfolding) move is gentle."""
    from passivearm.control import CouplingController
    from passivearm.control.reference import Trapezoid

    q_a = np.array([0.0, math.radians(96.0)])
    q_b = np.array([0.0, math.radians(125.0)])
    assert growth_index(arm, q_a, 1, q_b[1]) > 1.0
    assert growth_index(arm, q_b, 1, q_a[1]) == 0.0
    peaks = []
    for start, end in ((q_a, q_b), (q_b, q_a)):
        ref = Trapezoid([start[1]], [end[1]], vmax=0.4, amax=1.0)
        ctrl = CouplingController(arm, ["psi"], reference=ref)
        res = simulate(arm, ctrl, q0=start, duration=round(ref.duration + 1.0, 3))
        peaks.append(np.abs(res.tau).max())
    assert peaks[0] >= LIMIT - 1e-9 and peaks[1] < 0.5 * LIMIT


def test_released_r_variant(arm):
    opt = PTPOptions(released="r")
    run = goto(arm, (0.1, 0.45), q0=arm.inverse_kinematics(0.35, -0.1, branch=1),
               options=opt)
    assert run.metrics["success"]
    assert any(p.controlled == ("r",) for p in run.executed)


@pytest.mark.parametrize("passive", [[2], [1, 2]], ids=["2 motors + 1 braked",
                                                        "1 motor + 2 braked"])
def test_three_link_arms(passive):
    arm = PlanarArm([2.0, 1.0, 0.5], [0.3, 0.3, 0.2], rotor_inertia=[0.24, 0.1, 0.0],
                    viscous=[2.2, 1.0 if passive == [2] else 0.0, 0.0], passive=passive,
                    torque_limit=LIMIT)
    q0 = np.array([0.3, 1.9, 2.4])  # folded: the goal is out of reach without moving q3
    goal = (-0.45, 0.4)
    run = goto(arm, goal, q0=q0)
    m = run.metrics
    assert m["success"], m
    assert np.hypot(*(arm.tip(run.result.q[-1]) - goal)) < GOAL_TOL
    released = {j for p in run.executed for j in arm.joint_names if j not in p.locked
                and arm.joint_index(j) in arm.actuation.passive}
    assert "q3" in released
    # at most one passive joint is released at any time
    assert np.all(run.result.locked[:, passive].sum(axis=1) >= len(passive) - 1)


def test_runs_in_simulate_unchanged(arm):
    """The executor is an ordinary controller: simulate() drives its brakes."""
    q0 = arm.inverse_kinematics(0.3, 0.3, branch=-1)
    ctrl = PTPController(arm, (0.45, -0.1), q0=q0)
    res = simulate(arm, ctrl, q0=q0, duration=round(ctrl.plan.duration + 2.0, 3))
    assert np.hypot(*(res.p[-1] - (0.45, -0.1))) < GOAL_TOL
    assert res.locked[:, 1].any() and (~res.locked[:, 1]).any()


def test_bad_input(arm):
    q0 = arm.inverse_kinematics(0.4, 0.0)
    with pytest.raises(UnreachableError, match="outside the workspace"):
        plan_ptp(arm, q0, (0.7, 0.0))
    with pytest.raises(NotAtRestError, match="at rest"):
        plan_ptp(arm, q0, (0.3, 0.1), qd0=[0.1, 0.0])
    with pytest.raises(DynamicSingularityError, match="singular"):
        plan_ptp(arm, q0, (R_SING, 0.0), options=PTPOptions(catch=False))
    with pytest.raises(KinematicSingularityError):
        plan_ptp(arm, q0, (0.6, 0.0), options=PTPOptions(released="r"))
    with pytest.raises(ActuationError, match="no brake"):
        plan_ptp(paper_arm(brakes=()), q0, (0.3, 0.1))
    with pytest.raises(ActuationError, match="joint 1 is passive"):
        plan_ptp(paper_arm(passive=("phi",)), q0, (0.3, 0.1))
    for err in (UnreachableError, NotAtRestError):
        assert issubclass(err, ValueError)


def test_coupling_phase_is_the_joint_space_controller(arm):
    """The executor's released phase computes the same torque as
    joint_space_controller (controlled = psi) given the same reference and memory."""
    from passivearm.control import joint_space_controller

    q0 = arm.inverse_kinematics(0.4, 0.0, branch=1)
    ctrl = PTPController(arm, (0.3, 0.3), q0=q0)
    mem = ctrl.reset()
    q, qd = q0.copy(), np.zeros(2)
    tau, mem, mu = ctrl.compute(0.0, q, qd, mem, np.zeros(2, bool))
    base = joint_space_controller(arm, reference=mem.ref)
    bmem = base.reset()
    for t, qq, vv in [(0.0, q, qd), (0.01, q + [0.001, 0.002], np.array([0.1, 0.2]))]:
        tb, bmem, mub = base.compute(t, qq, vv, bmem, np.zeros(2, bool))
        if t > 0:
            tau, mem, mu = ctrl.compute(t, qq, vv, mem, np.zeros(2, bool))
        np.testing.assert_allclose(tau, tb, rtol=1e-12, atol=1e-12)
        assert mu == pytest.approx(mub)


def test_ptp_run_saves_and_reads_back_the_same_motion(arm, tmp_path):
    """to_npz / from_npz / to_csv / from_csv of a PTPRun: the trajectory bit for bit (NPZ)
    or to the CSV's digits, the plan and the executed quintics rebuilt exactly (same
    reference values at every sample), the metrics equal."""
    from passivearm.motion import PTPRun
    from passivearm.sim import SimResult

    run = goto(arm, (0.1, 0.05), q0=arm.inverse_kinematics(0.4, 0.0, branch=1))
    assert run.to_npz(tmp_path / "r.npz") == tmp_path / "r.npz"
    back = PTPRun.from_npz(tmp_path / "r.npz")
    for f in ("t", "q", "qd", "tau", "measure", "p", "locked"):
        np.testing.assert_array_equal(getattr(back.result, f), getattr(run.result, f))
    assert back.metrics == run.metrics
    assert repr(back.plan.segments) == repr(run.plan.segments)  # NaN targets: compare text
    np.testing.assert_array_equal(back.plan.q_goal, run.plan.q_goal)
    assert json.dumps(back.summary()) == json.dumps(run.summary())
    quintics = [(a.reference, b.reference) for a, b in zip(run.executed, back.executed,
                                                           strict=True)
                if isinstance(a.reference, Quintic)]
    assert quintics
    for a, b in quintics:
        for t in run.result.t[::50]:
            for x, y in zip(a(t), b(t), strict=True):
                np.testing.assert_array_equal(x, y)
    # the tip error recomputed from the read-back joint angles is the saved metric
    tip = arm.tip(back.result.q[-1])
    assert np.hypot(*(tip - back.plan.goal)) == pytest.approx(back.metrics["tip_error"],
                                                              rel=1e-9, abs=1e-15)
    # the NPZ is also a plain run file
    np.testing.assert_array_equal(SimResult.from_npz(tmp_path / "r.npz").q, run.result.q)
    assert run.to_csv(tmp_path / "r.csv") == tmp_path / "r.csv"
    csv = PTPRun.from_csv(tmp_path / "r.csv")
    np.testing.assert_allclose(csv.result.q, run.result.q, rtol=1e-9, atol=1e-12)
    assert csv.metrics == run.metrics and len(csv.executed) == len(run.executed)
    assert "[rad]" in (tmp_path / "r.csv").read_text().splitlines()[1]
    run.result.to_npz(tmp_path / "plain.npz")
    with pytest.raises(ConfigError, match="no point-to-point plan"):
        PTPRun.from_npz(tmp_path / "plain.npz")
