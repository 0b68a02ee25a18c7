"""The coupling-law energy-pumping swing-up (controller ``coupling_energy``): it swings up
both the pendubot and the acrobot in the protocol's simulation (height rule, final state in
the epsilon box), through passivearm's coupling law, and the CLI runs it."""

from __future__ import annotations

import json

import numpy as np
import pytest

pytest.importorskip("casadi")

from passivearm.cli import main  # noqa: E402
from passivearm.errors import ConfigError  # noqa: E402
from passivearm.realaigym import build_controller  # noqa: E402
from passivearm.realaigym.energy import EnergyPumpingController  # noqa: E402
from passivearm.realaigym.plant import Parameters, forward_dynamics  # noqa: E402
from passivearm.realaigym.robustness import final_state_success  # noqa: E402
from passivearm.realaigym.score import criteria, realai_score  # noqa: E402
from passivearm.realaigym.sim import simulate  # noqa: E402


@pytest.mark.parametrize("system", ["pendubot", "acrobot"])
def test_coupling_energy_swings_up_and_balances(system, capsys):
    p = Parameters(system=system)
    ctrl = build_controller("coupling_energy", p)
    assert isinstance(ctrl, EnergyPumpingController)
    run = simulate(ctrl, p)
    c = criteria(run.t, run.x, run.u, p)
    score = realai_score(c)
    with capsys.disabled():
        print(f"\n{system} coupling_energy: swing-up {c['swingup_time']:.2f} s, "
              f"RealAI score {score:.3f}")
    assert c["swingup_time"] < 10.0 and score > 0.0
    assert final_state_success(run.x[-1])
    assert np.max(np.abs(run.u)) <= p.torque_limit + 1e-12
    assert np.all(run.u[:, 1 - p.actuated] == 0.0)
    # the swing-up is the pumping's, not the LQR's: it starts far outside the LQR's basin
    # and ends balancing inside it
    assert ctrl.cost_to_go(run.x[0]) > 10 * ctrl.gains["leave"]
    assert ctrl.balancing and ctrl.cost_to_go(run.x[-1]) < ctrl.gains["enter"]


def test_pumping_torque_is_the_coupling_laws():
    from passivearm.control.law import coupling_law

    p = Parameters(system="acrobot")
    ctrl = EnergyPumpingController(p)
    x = np.array([0.4, -0.3, 1.2, -0.7])
    M, b = ctrl.arm.mass_and_bias(np.array([x[0] - np.pi / 2, x[1]]), x[2:])
    ydd = ctrl.pump_acceleration(x)
    tau = coupling_law(M, b, [[0.0, 1.0]], [0.0], [ydd], passive=[0]).tau[0]
    assert abs(tau) < 6  # this state is not saturated: the torque is the law's own
    assert ctrl(x, 0.0)[1] == pytest.approx(tau, abs=1e-12)
    # the law's promise on the benchmark's own plant: the elbow gets the commanded acceleration
    assert forward_dynamics(p, x, [0.0, tau])[3] == pytest.approx(ydd, rel=1e-9)


def test_bad_gains_are_config_errors():
    with pytest.raises(ConfigError, match="unknown gain"):
        EnergyPumpingController(Parameters(), alpah=1.0)
    with pytest.raises(ConfigError, match="leave > enter"):
        EnergyPumpingController(Parameters(), enter=10.0, leave=5.0)


def test_cli_runs_coupling_energy(tmp_path, capsys):
    out = tmp_path / "rag"
    assert main(["benchmark", "realaigym", "--system", "acrobot", "--controller",
                 "coupling_energy", "--out", str(out)]) == 0
    assert "acrobot coupling_energy: RealAI score" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "coupling_energy" and summary["realai_score"] > 0


def test_cli_writes_the_report_page_beside_the_summary(tmp_path, capsys):
    out = tmp_path / "rag"
    assert main(["benchmark", "realaigym", "--system", "pendubot", "--controller",
                 "coupling_energy", "--robustness", "--values", "2", "--repetitions", "1",
                 "--perturbations", "1", "--out", str(out)]) == 0
    capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    page = (out / "report.html").read_text(encoding="utf-8")
    assert f"{summary['realai_score']:.3f}" in page
    assert f"{summary['robustness']['overall']:.3f}" in page and "REDUCED sweep" in page
    assert "0.682" in page and "History SAC" in page and "0.913" in page and "AR-EAPO" in page
    assert f"{summary['criteria']['swingup_time']:.3f}" in page
    # the whole published v2 table of the system, each entry with the run's margin
    from passivearm.realaigym.score import PUBLISHED

    perf, rob = page.split("published v2 table: pendubot performance")[1].split(
        "published v2 table: pendubot robustness")
    for board, part, mine in (("performance", perf, summary["realai_score"]),
                              ("robustness", rob, summary["robustness"]["overall"])):
        entries = PUBLISHED["pendubot"][board]
        assert len(entries) == 7 and part.count("<tr>") == 1 + 7 + 1
        for row in entries:
            assert f"<td>{row[0]}</td>" in part
            assert f"<td>{row[-1]:.3f}</td><td>{mine - row[-1]:+.3f}</td>" in part
    assert "<td>68.1</td>" in rob and "<td>211.34</td>" in perf


def test_report_page_escapes_the_summary_text():
    from passivearm.realaigym.report import report_html

    summary = {"benchmark": "b & <c>", "system": "pendubot", "controller": "<script>x</script>",
               "criteria": {"swingup_time": 1.0}, "realai_score": 0.5,
               "published_best": {"performance": {"score": 0.682, "controller": "\"q\" 'p'"}}}
    page = report_html(summary)
    assert "<script" not in page and "&lt;script&gt;" in page
    assert "b &amp; &lt;c&gt;" in page and "&quot;q&quot; &#x27;p&#x27;" in page
    assert "below by 0.182" in page
    entry = {"controller": "<img src=x onerror=alert(1)>", "swingup_time": "<b>",
             "energy": 1.0, "torque_cost": 1.0, "torque_smoothness": 0.01,
             "velocity_cost": 1.0, "score": 0.7}
    page = report_html({**summary, "published_table": {"performance": [entry]}})
    assert "<img" not in page and "<b>" not in page.replace("<b>passivearm", "")
    assert "&lt;img src=x onerror=alert(1)&gt;" in page and "<td>-0.200</td>" in page
