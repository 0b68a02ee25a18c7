"""``passivearm goto X Y --planner optimal``: the minimum-time plan executed, its outputs and
its refusals (one line, exit 2, nothing written)."""

import json

from tests.cli_checks import one_line_exit_2

from passivearm.cli import main


def test_goto_planner_optimal_reaches_the_goal_sooner(tmp_path, capsys):
    out = tmp_path / "opt"
    rc = main(["goto", "0.3", "0.3", "--planner", "optimal", "--holding-torque", "6",
               "--no-plot", "--quiet", "--out", str(out)])
    assert rc == 0, capsys.readouterr().err
    assert "reached" in capsys.readouterr().out
    s = json.loads((out / "summary.json").read_text())
    m = s["metrics"]
    assert m["success"] and m["tip_error"] < 1e-4
    assert m["time_to_goal"] <= 1.3 * m["optimal_duration"]
    assert m["time_to_goal"] < 0.5 * m["heuristic_time_to_goal"]
    assert s["planned_schedule"][-1]["kind"] in ("lock", "couple")
    assert abs(s["planned_schedule"][-1]["t_end"] - m["optimal_duration"]) < 1e-9


def test_refusals(tmp_path, capsys):
    one_line_exit_2(capsys, ["goto", "0.3", "0.3", "--planner", "heuristic",
                             "--holding-torque", "5", "--out", str(tmp_path / "a")],
                    "--holding-torque needs --planner optimal")
    one_line_exit_2(capsys, ["goto", "0.3", "0.3", "--planner", "optimal",
                             "--holding-torque", "-1", "--out", str(tmp_path / "b")],
                    "--holding-torque must be positive")
    one_line_exit_2(capsys, ["goto", "--model", "arm.urdf", "--passive", "j", "--goal",
                             "joints", "0", "--planner", "optimal", "--out",
                             str(tmp_path / "c")], "for the paper's arm")
    assert not any((tmp_path / d).exists() for d in "abc")


def test_the_default_planner_is_the_optimiser_where_casadi_is(tmp_path, monkeypatch, capsys):
    """``--planner auto`` (the default) picks the minimum-time optimiser on the paper's arm
    when CasADi imports, and says in one line that it falls back to the heuristic when not."""
    import importlib.util

    from passivearm.cli.goto import auto_planner

    assert auto_planner() == "optimal"
    out = tmp_path / "default"
    assert main(["goto", "0.3", "0.3", "--no-plot", "--quiet", "--out", str(out)]) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["command"]["planner"] == "optimal" and s["metrics"]["success"]
    assert s["metrics"]["time_to_goal"] <= 1.3 * s["metrics"]["optimal_duration"]
    capsys.readouterr()
    real = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec",
                        lambda name, *a: None if name == "casadi" else real(name, *a))
    assert auto_planner() == "heuristic"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "codegen" in err[0]
    assert auto_planner(quiet=True) == "heuristic" and capsys.readouterr().err == ""
