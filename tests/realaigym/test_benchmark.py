"""The RealAIGym benchmark as its protocol states it: the plant equals passivearm's PlanarArm,
the loop's timing, clip and record order, the robustness effects, the height rule, every
criterion and the v2 score (the published worked examples), the robustness pass rules."""

from __future__ import annotations

import math

import numpy as np
import pytest

from passivearm.realaigym.plant import (
    DT,
    Parameters,
    end_effector_height,
    forward_dynamics,
    mass_matrix,
    plant_arm,
    rk4_step,
    to_arm_angles,
)
from passivearm.realaigym.robustness import (
    MODEL_PARAMETERS,
    final_state_success,
    model_grid,
    random_perturbation,
    robustness_runs,
    scores,
)
from passivearm.realaigym.score import CRITERIA, NORMALISATION, criteria, realai_score, swingup_time
from passivearm.realaigym.sim import COLUMNS, Effects, read_csv, simulate


class Constant:
    """u = const; records what it measured."""

    def __init__(self, u):
        self.u = np.asarray(u, float)
        self.seen = []

    def reset(self):
        self.seen = []

    def __call__(self, x, t):
        self.seen.append((t, np.array(x)))
        return self.u


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_plant_at_nominal_is_passivearms_planar_arm(system):
    p = Parameters(system=system)
    arm = plant_arm(p)
    assert arm.actuation.passive == (1 - p.actuated,)
    rng = np.random.default_rng(3)
    for _ in range(20):
        x = rng.uniform(-4, 4, 4)
        tau = np.zeros(2)
        tau[p.actuated] = rng.uniform(-6, 6)
        M_pa, b_pa = arm.mass_and_bias(to_arm_angles(x), x[2:])
        np.testing.assert_allclose(mass_matrix(p, x[:2]), M_pa, rtol=0, atol=1e-12)
        qdd_pa = np.linalg.solve(M_pa, tau - b_pa)
        np.testing.assert_allclose(forward_dynamics(p, x, tau)[2:], qdd_pa, rtol=0, atol=1e-12)
    # q = 0 hangs down: the tip height is -(l1 + l2), and arm.tip agrees
    assert end_effector_height(p, np.zeros(4)) == pytest.approx(-0.5)
    x = np.array([0.7, -0.4, 0, 0])
    assert arm.tip(to_arm_angles(x))[1] == pytest.approx(end_effector_height(p, x), abs=1e-14)


def test_passive_torque_has_no_effect_and_friction_is_atan():
    p = Parameters(system="pendubot")
    x = np.array([0.3, 0.2, 0.1, -0.5])
    np.testing.assert_array_equal(forward_dynamics(p, x, [1.0, 0.0]),
                                  forward_dynamics(p, x, [1.0, 5.0]))
    pf = p.with_(b2=0.1, cf2=0.2)
    M = mass_matrix(pf, x[:2])
    d = forward_dynamics(pf, x, [1.0, 0.0])[2:] - forward_dynamics(p, x, [1.0, 0.0])[2:]
    np.testing.assert_allclose(M @ d, [0.0, -(0.1 * -0.5 + 0.2 * math.atan(100 * -0.5))],
                               atol=1e-12)
    with pytest.raises(Exception, match="unknown system"):
        Parameters(system="cartpole")


def test_loop_timing_clip_and_record_order(tmp_path):
    p = Parameters(system="acrobot")
    c = Constant([9.0, -9.0])
    tr = simulate(c, p)
    assert tr.t.shape == (5000,) and tr.x.shape == (5000, 4) and tr.u.shape == (5000, 2)
    assert tr.t[0] == 0.0 and tr.t[-1] == pytest.approx(9.998, abs=1e-9)
    # t accumulated in floating point, as the benchmark's loop
    acc = 0.0
    for _ in range(5000):
        acc += DT
    assert c.seen[-1][0] + DT == acc and acc > 10.0
    np.testing.assert_array_equal(tr.u, np.tile([0.0, -6.0], (5000, 1)))
    # row i is (t_i, x_i, u_i): u_i takes x_i to x_{i+1}
    np.testing.assert_array_equal(rk4_step(p, tr.x[10], tr.u[10]), tr.x[11])
    np.testing.assert_array_equal(rk4_step(p, tr.x[-1], tr.u[-1]), tr.x_final)
    path = tmp_path / "sim_swingup.csv"
    tr.write_csv(path)
    assert path.read_text().splitlines()[0] == ",".join(COLUMNS)
    back = read_csv(path)
    np.testing.assert_array_equal(back.x, tr.x)
    np.testing.assert_array_equal(back.u, tr.u)


def test_effects_delay_noise_response_and_perturbation():
    p = Parameters(system="pendubot")
    c = Constant([2.0, 0.0])
    tr = simulate(c, p, Effects(delay=0.01))
    seen = np.array([x for _, x in c.seen])
    np.testing.assert_array_equal(seen[:5], np.zeros((5, 4)))
    np.testing.assert_array_equal(seen[5:], tr.x[:-5])
    with pytest.raises(Exception, match="Generator"):
        simulate(c, p, Effects(sigma_u=0.1))
    e = Effects(sigma_meas=(0, 0, 0.3, 0.3), sigma_u=0.5)
    a = simulate(c, p, e, np.random.default_rng(7))
    b = simulate(c, p, e, np.random.default_rng(7))
    np.testing.assert_array_equal(a.x, b.x)
    seen = np.array([x for _, x in c.seen])
    np.testing.assert_array_equal(seen[:, :2], a.x[:, :2])  # positions noise-free
    assert np.std(seen[1:, 2] - a.x[1:, 2]) == pytest.approx(0.3, rel=0.05)
    assert np.std(a.u[:, 0] - 2.0) == pytest.approx(0.5, rel=0.05)
    # responsiveness: u_app = u_prev + k (u - u_prev), from 0
    r = simulate(c, p, Effects(responsiveness=0.5))
    np.testing.assert_allclose(r.u[:3, 0], [1.0, 1.5, 1.75])
    # the perturbation is added after the clip, sampled at int(t / dt)
    pert = np.zeros((2, 5000))
    pert[0, 100:110] = 3.0
    big = Constant([10.0, 0.0])
    q = simulate(big, p, Effects(perturbation=pert))
    assert q.u[:, 0].max() == 9.0
    idx = [min(int(t / DT), 4999) for t in q.t]
    np.testing.assert_array_equal(q.u[:, 0], 6.0 + pert[0, idx])


def _record(heights_up):
    """A record whose samples are up (tip at the top) or down by the mask."""
    n = len(heights_up)
    t = np.linspace(0, 9.998, n)
    x = np.zeros((n, 4))
    x[np.asarray(heights_up, bool), 0] = math.pi
    return t, x


def test_height_rule():
    up = np.zeros(100, bool)
    up[40:] = True
    t, x = _record(up)
    assert swingup_time(t, x) == t[40]
    up[99] = False  # the last sample is never examined
    assert swingup_time(*_record(up)) == t[40]
    up[98] = False  # sample N-2 down: failure, the time is t[N-1]
    assert swingup_time(*_record(up)) == t[99]
    assert criteria(*_record(up), np.zeros((100, 2)))["success"] == 0
    assert swingup_time(*_record(np.ones(100, bool))) == t[1]
    assert swingup_time(np.linspace(0, 9.0, 10), np.zeros((10, 4))) == math.inf
    # the line is 0.45 m, strictly
    p = Parameters()
    q1 = math.acos(-0.45 / 0.5)
    assert end_effector_height(p, [q1, 0, 0, 0]) == pytest.approx(0.45)


def test_criteria_definitions():
    t = np.array([0.0, 0.5, 1.5, 2.0])
    x = np.array([[0, 0, 1, 2], [1, 0, 1, 1], [3, 1, 0, 2], [3, 1, 0, 0]], float)
    u = np.array([[2, 0], [-1, 0], [4, 0], [0, 0]], float)
    c = criteria(t, x, u)
    assert c["energy"] == 2 * 1 + 1 * 2 + 0
    assert c["torque_cost"] == 4 * 0.5 + 1 * 1.0 + 16 * 0.5
    assert c["velocity_cost"] == 5 * 0.5 + 2 * 1.0 + 4 * 0.5
    assert c["torque_smoothness"] == pytest.approx(np.std([-3, 5, -4]))
    assert c["max_torque"] == 4 and c["integrated_torque"] == 2 * 0.5 + 1 + 4 * 0.5


def test_v2_score_worked_examples():
    mcpilco = {"success": 1, "swingup_time": 1.138, "energy": 8.346, "torque_cost": 2.4245,
               "torque_smoothness": 0.05389, "velocity_cost": 114.26}
    assert realai_score(mcpilco) == pytest.approx(0.47979, abs=5e-5)
    # without pi the formula would give 0.783: the pi is what reproduces the table
    no_pi = 1 - sum(math.tanh(mcpilco[k] / NORMALISATION[k]) for k in CRITERIA) / 5
    assert no_pi == pytest.approx(0.783, abs=1e-3)
    # the published rows (rounded criteria) give the published scores to rounding
    history_sac = {"success": 1, "swingup_time": 1.15, "energy": 7.67, "torque_cost": 2.36,
                   "torque_smoothness": 0.007, "velocity_cost": 62.07}
    assert realai_score(history_sac) == pytest.approx(0.682, abs=2e-3)
    assert realai_score({**mcpilco, "success": 0}) == 0.0


def test_robustness_pass_rules_and_overall():
    assert final_state_success([3 * math.pi + 0.3, 2 * math.pi - 0.3, 0.9, -0.9])
    assert not final_state_success([math.pi + 0.36, 0, 0, 0])
    assert not final_state_success([math.pi, 0, 1.0, 0])
    # the published mcpilco example: 52/210, 16/21 levels, 13/21, 20/21, 6/21, 41/50
    res = [("model", i, i < 52) for i in range(210)]
    for lv in range(21):
        res += [("velocity_noise", lv, r < (6 if lv < 16 else 5)) for r in range(10)]
        res += [("torque_noise", lv, r < (6 if lv < 13 else 5)) for r in range(10)]
    res += [("torque_response", k, k > 0) for k in range(21)]
    res += [("delay", d, d < 6) for d in range(21)]
    res += [("perturbation", j, j < 41) for j in range(50)]
    s = scores(res)
    assert s["velocity_noise"] == 16 / 21 and s["torque_noise"] == 13 / 21
    assert f"{s['overall']:.3f}" == "0.614"


def test_robustness_grids_and_profiles():
    p = Parameters()
    for name in MODEL_PARAMETERS:
        grid = model_grid(p, name)
        assert len(grid) == 21 and p in grid
    assert model_grid(p, "m1r1")[0].r1 == pytest.approx(0.75 * p.r1)
    assert model_grid(p, "m2")[-1].r2 == p.r2
    runs = robustness_runs(p, np.random.default_rng(0))
    assert len(runs) == 722
    rng = np.random.default_rng(5)
    t = np.arange(0, 10, DT)
    for _ in range(20):
        prof = random_perturbation(rng)
        assert prof.shape == (2, 5000)
        peaks = []
        for j in range(2):
            loc = [i for i in range(1, 4999) if abs(prof[j, i]) >= abs(prof[j, i - 1])
                   and abs(prof[j, i]) > abs(prof[j, i + 1]) and abs(prof[j, i]) > 0.3]
            peaks += [t[i] for i in loc]
            assert abs(prof[j]).max() <= 3 * 5.0 + 1e-9
        peaks = np.sort(peaks)
        assert len(peaks) == 6 and 1.0 <= peaks[0] and peaks[-1] <= 9.0 + 1e-9
        assert np.all(np.diff(peaks) >= 1.0 - 2 * DT) and np.all(np.diff(peaks) <= 1.5 + 2 * DT)
