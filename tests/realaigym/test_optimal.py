"""LQR from the symbolic model (linearisation = finite differences of the benchmark plant;
balancing into the epsilon box), and the optimised swing-up scored on the benchmark."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

pytest.importorskip("casadi")

from passivearm.cli import main  # noqa: E402
from passivearm.realaigym import build_controller  # noqa: E402
from passivearm.realaigym.lqr import LQRController, discrete_map, linearisation  # noqa: E402
from passivearm.realaigym.plant import GOAL, Parameters, rk4_step  # noqa: E402
from passivearm.realaigym.robustness import final_state_success  # noqa: E402
from passivearm.realaigym.score import PUBLISHED_BEST, criteria, realai_score  # noqa: E402
from passivearm.realaigym.sim import read_csv, simulate  # noqa: E402
from passivearm.realaigym.swingup import SwingUpController  # noqa: E402

SYSTEMS = ["pendubot", "acrobot"]


def _full(p, u):
    tau = np.zeros(2)
    tau[p.actuated] = u
    return tau


@pytest.mark.parametrize("system", SYSTEMS)
def test_symbolic_map_and_linearisation_match_the_plant(system):
    p = Parameters(system=system)
    F, AB = discrete_map(p), linearisation(p)
    rng = np.random.default_rng(1)
    for x, u in [(GOAL, 0.0), (rng.uniform(-3, 3, 4), 1.3), (rng.uniform(-3, 3, 4), -4.0)]:
        np.testing.assert_allclose(np.array(F(x, u)).ravel(), rk4_step(p, x, _full(p, u)),
                                   rtol=0, atol=1e-12)
        A, B = (np.array(m) for m in AB(x, u))
        eps = 1e-6
        A_fd = np.column_stack([(rk4_step(p, x + eps * e, _full(p, u))
                                 - rk4_step(p, x - eps * e, _full(p, u))) / (2 * eps)
                                for e in np.eye(4)])
        B_fd = (rk4_step(p, x, _full(p, u + eps)) - rk4_step(p, x, _full(p, u - eps))) / (2 * eps)
        np.testing.assert_allclose(A, A_fd, rtol=0, atol=1e-8)
        np.testing.assert_allclose(B.ravel(), B_fd, rtol=0, atol=1e-8)


@pytest.mark.parametrize("system", SYSTEMS)
def test_lqr_balances_into_the_epsilon_box(system):
    p = Parameters(system=system)
    ctrl = LQRController(p)
    assert np.all(np.abs(np.linalg.eigvals(ctrl.A - ctrl.B @ ctrl.K)) < 1)
    # from a small offset (and angles a full turn away) to the box, and held there
    x0 = [3 * math.pi - 0.15, 0.1, 0.3, -0.3]
    tr = simulate(ctrl, p, x0=x0)
    assert final_state_success(tr.x_final)
    np.testing.assert_allclose(tr.x_final[2:], 0, atol=1e-6)
    # open loop (u = 0) the top is unstable: the same start falls out of the box
    class Zero:
        def reset(self):
            pass

        def __call__(self, x, t):
            return np.zeros(2)

    assert not final_state_success(simulate(Zero(), p, x0=x0).x_final)


@pytest.fixture(scope="module", params=SYSTEMS)
def swingup(request):
    p = Parameters(system=request.param)
    return p, SwingUpController(p)


def test_swingup_tracks_its_plan_exactly_and_scores(swingup):
    p, ctrl = swingup
    plan = ctrl.plan
    assert np.abs(plan["u"]).max() <= p.torque_limit
    np.testing.assert_allclose(plan["x"][-1], GOAL, atol=1e-6)
    tr = simulate(ctrl, p)
    n = len(plan["u"])
    # nominal: the closed loop stays on the optimised 2 ms trajectory
    np.testing.assert_allclose(tr.x[:n], plan["x"][:n], atol=1e-9)
    np.testing.assert_allclose(tr.u[:n, p.actuated], plan["u"], atol=1e-8)
    assert np.all(tr.u[:, 1 - p.actuated] == 0)
    c = criteria(tr.t, tr.x, tr.u, p)
    assert c["success"] == 1 and final_state_success(tr.x_final)
    score = realai_score(c)
    # the measured score (docs/optimal.md) is above the published best on both systems
    assert score > PUBLISHED_BEST[p.system]["performance"][0]


def test_cli_benchmark_writes_csv_and_summary(tmp_path, capsys):
    out = tmp_path / "rag"
    assert main(["benchmark", "realaigym", "--system", "pendubot", "--robustness",
                 "--values", "2", "--repetitions", "1", "--perturbations", "1", "--workers", "2",
                 "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "published best 0.682" in text and "REDUCED sweep" in text
    summary = json.loads((out / "summary.json").read_text())
    tr = read_csv(out / "sim_swingup.csv")
    assert len(tr.t) == 5000
    c = criteria(tr.t, tr.x, tr.u)
    assert summary["realai_score"] == pytest.approx(realai_score(c), abs=1e-12)
    rob = summary["robustness"]
    assert rob["runs"] == 10 * 2 + 2 + 2 + 2 + 2 + 1 and not rob["full_board"]
    assert 0 <= rob["overall"] <= 1


@pytest.mark.parametrize("argv, msg", [
    (["--controller", "nope"], "--controller 'nope'"),
    (["--workers", "0"], "--workers"),
    (["--values", "1"], "--values"),
])
def test_cli_bad_input_exits_2_and_writes_nothing(tmp_path, capsys, argv, msg):
    out = tmp_path / "rag"
    assert main(["benchmark", "realaigym", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert msg in err and len(err.strip().splitlines()) == 1
    assert not out.exists() or not any(out.iterdir())


def test_unknown_controller_name():
    with pytest.raises(Exception, match="unknown controller"):
        build_controller("nope", Parameters())
