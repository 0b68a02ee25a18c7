"""``passivearm goto``: outputs, exit codes, one-line errors; the report's experiments."""

import json

import numpy as np

from passivearm.cli import main
from passivearm.sim.result import SimResult


def test_goto_writes_outputs_and_reaches_the_goal(tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["goto", "0.3", "0.3", "--start-x", "0.4", "--start-y", "0", "--branch", "1",
               "--planner", "heuristic", "--out", str(out)])
    assert rc == 0
    assert "reached" in capsys.readouterr().out
    for name in ("goto.csv", "goto.npz", "summary.json", "goto_stick.png", "goto_stick.svg",
                 "goto_timeseries.png", "goto_timeseries.svg"):
        assert (out / name).stat().st_size > 0
    s = json.loads((out / "summary.json").read_text())
    assert s["metrics"]["success"] and s["metrics"]["tip_error"] < 1e-4
    kinds = [p["kind"] for p in s["executed_schedule"]]
    assert kinds[:2] == ["couple", "lock"]
    assert s["planned_schedule"][0]["controlled"] == ["psi"]
    res = SimResult.load(out / "goto.npz")
    assert np.hypot(res.coord("x")[-1] - 0.3, res.coord("y")[-1] - 0.3) < 1e-4
    assert SimResult.load(out / "goto.csv").q.shape == res.q.shape


def test_goto_bad_input_is_one_line_and_exit_2(tmp_path, capsys):
    assert main(["goto", "0.9", "0", "--no-plot", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "outside the workspace" in err
    assert main(["goto", "0.2", "0.1", "--torque-limit", "-1", "--out", str(tmp_path)]) == 2


def test_report_experiments_are_registered():
    from passivearm.experiments import EXPERIMENTS

    assert "ptp_brake" in EXPERIMENTS and "switching" in EXPERIMENTS
    r = EXPERIMENTS["ptp_brake"](quick=True)
    assert set(r.runs) == {"couple", "cross_band"}
    assert all(m["final_error"] < 1e-4 for m in r.metrics.values())
