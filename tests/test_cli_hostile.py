"""Issue 9 through the command line: every user error is one line on stderr and exit 2, never a
traceback; --out is checked before the work; outputs are written as one set."""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from cli_checks import one_line_exit_2
from passivearm.cli import main
from passivearm.outdir import MANIFEST, OutputError, OutputSet, check_out_dir

SCENARIO = """
name = "{name}"
[arm]
model = "paper"
torque_limit = 40.0
[initial]
tip = [0.4, 0.0]
[control]
controlled = ["y"]
{control}
[reference]
type = "step"
target = [0.05]
[simulation]
duration = {duration}
dt = 0.001
{simulation}
"""


def scenario(tmp_path, *, name="s", control="", duration="0.05", simulation="",
             extra="", file="s.toml"):
    p = tmp_path / file
    p.write_text(SCENARIO.format(name=name, control=control, duration=duration,
                                 simulation=simulation) + extra)
    return p




@pytest.mark.parametrize("change, match", [
    (dict(control="omega = " + "9" * 400), "control.omega"),
    (dict(control="omega = 1e200"), "control.omega"),
    (dict(simulation="integrator_dt = 5e-324"), "integrator_dt"),
    (dict(duration="1e7"), "simulation.duration"),
    (dict(duration="-0.0505"), "simulation.duration"),
    (dict(simulation="substeps = 1000000000"), "substeps"),
    (dict(control="threshold = 1.5"), "control.threshold"),
    (dict(extra="[[brake_schedule]]\nt = nan\njoint = 'psi'\nlocked = true\n"), "t"),
])
def test_scenario_values_that_overflow_or_exceed_limits_exit_2(tmp_path, capsys, change, match):
    p = scenario(tmp_path, **change)
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(tmp_path / "o")], match)
    assert not (tmp_path / "o" / "summary.json").exists()


def test_torque_limits_of_the_wrong_length_and_massless_links_exit_2(tmp_path, capsys):
    p = scenario(tmp_path)
    p.write_text(p.read_text().replace("torque_limit = 40.0", "torque_limit = [40, 40]"))
    one_line_exit_2(capsys, ["simulate", str(p)], "torque_limit")
    planar = SCENARIO.format(name="p", control="", duration="0.05", simulation="").replace(
        'model = "paper"\ntorque_limit = 40.0',
        'model = "planar"\nmasses = [1.0, 1.0]\nlengths = [0.3, 0.3]\ncom = [0.15, 0.0]\n'
        'inertia = [0.0075, 0.0]\npassive = [1]')
    (tmp_path / "p.toml").write_text(planar)
    one_line_exit_2(capsys, ["simulate", str(tmp_path / "p.toml")], "positive definite")


def test_scenario_files_that_cannot_be_read_exit_2(tmp_path, capsys):
    bad = tmp_path / "latin.toml"
    bad.write_bytes(b'name = "\xe9"\n')
    one_line_exit_2(capsys, ["simulate", str(bad)], "UTF-8")
    one_line_exit_2(capsys, ["simulate", str(tmp_path)], "directory")
    one_line_exit_2(capsys, ["simulate", "x" * 300 + ".toml"])
    one_line_exit_2(capsys, ["simulate", "a\x00b.toml"], "NUL")


def test_out_that_cannot_be_written_is_refused_before_the_work(tmp_path, capsys, monkeypatch):
    p = scenario(tmp_path)
    afile = tmp_path / "afile"
    afile.write_text("x")
    calls = []
    import passivearm.scenario as scn

    monkeypatch.setattr(scn.Scenario, "run", lambda self: calls.append(1))
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(afile)], "not a directory")
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(afile / "sub")], "cannot write")
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(tmp_path / ("d" * 300))], "255")
    assert calls == []
    # goto: an existing file as --out fails before the motion
    import passivearm.cli.goto as mcli

    monkeypatch.setattr(mcli, "goto", lambda *a, **k: calls.append(1))
    one_line_exit_2(capsys, ["goto", "0.1", "0.05", "--out", str(afile)], "not a directory")
    one_line_exit_2(capsys, ["crosscheck", "--out", str(tmp_path), "--states", "0"], "--states")
    one_line_exit_2(capsys, ["crosscheck", "--out", str(afile / "x.json")], "not a directory")
    assert calls == []


def test_a_full_disk_is_one_line(tmp_path, capsys, monkeypatch):
    import errno

    import passivearm.outdir as od

    def full(fd, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(od.os, "write", full)
    p = scenario(tmp_path)
    one_line_exit_2(capsys, ["simulate", str(p), "--out", str(tmp_path / "o")],
                    "no space left")
    with pytest.raises(OutputError, match="no space left"):
        check_out_dir(tmp_path / "o2")


@pytest.mark.parametrize("states", ["0", "-5"])
def test_crosscheck_with_no_states_is_a_usage_error(capsys, states):
    one_line_exit_2(capsys, ["crosscheck", "--states", states], "--states")


def test_crosscheck_fails_on_nan():
    from passivearm.validation.crosscheck import _worse

    assert np.isnan(_worse(0.0, np.nan)) and np.isnan(_worse(np.nan, 1.0))
    assert _worse(1.0, 2.0) == 2.0


def test_crosscheck_of_a_nan_model_does_not_pass(tmp_path, capsys):
    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    from passivearm.data.models import path

    text = path("arai_tachi.urdf").read_text().replace('armature="0.24"', 'armature="nan"')
    f = tmp_path / "nan.urdf"
    f.write_text(text)
    rc = main(["crosscheck", "--model", str(f), "--states", "3"])
    out = capsys.readouterr()
    assert rc == 2 and "PASSED" not in out.out
    assert "armature" in out.err


# -- output sets (defect 8) ----------------------------------------------------------------
def test_a_rerun_replaces_the_whole_set_and_keeps_parts_it_did_not_write(tmp_path, capsys):
    out = tmp_path / "o"
    # exit 1: the 0.05 s step is not settled (task not achieved); the outputs are complete
    assert main(["simulate", str(scenario(tmp_path, name="first")), "--out", str(out)]) in (0, 1)
    first = json.loads((out / MANIFEST).read_text())["files"]
    assert "first.csv" in first and first[-1] == "summary.json"
    stale = out / ".first.csv.999999999.abcdefgh.part"
    stale.write_text("half")
    mine = out / "notes.txt"
    mine.write_text("the user's own file")
    assert main(["simulate", str(scenario(tmp_path, name="second")), "--out", str(out)]) in (0, 1)
    capsys.readouterr()
    names = {p.name for p in out.iterdir()}
    assert "first.csv" not in names and "first.npz" not in names
    assert {"second.csv", "second.npz", "summary.json", "notes.txt", MANIFEST} <= names
    assert stale.read_text() == "half"  # not provably passivearm's: it stays
    assert not [n for n in names if n.startswith(".passivearm-stage-")]
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scenario"] == "second"
    assert set(summary["files"]) == set(json.loads((out / MANIFEST).read_text())["files"])


def test_an_old_directory_without_manifest_is_left_alone(tmp_path, capsys):
    """A summary.json no manifest of passivearm's vouches for is the user's: the command
    refuses in one line and deletes nothing it lists (tests/test_output_folders.py)."""
    out = tmp_path / "o"
    out.mkdir()
    (out / "old.csv").write_text("x")
    (out / "summary.json").write_text(json.dumps({"files": ["old.csv", "summary.json"]}))
    one_line_exit_2(capsys, ["simulate", str(scenario(tmp_path)), "--out", str(out)],
                    "summary.json, which passivearm did not write")
    assert sorted(p.name for p in out.iterdir()) == ["old.csv", "summary.json"]
    assert (out / "old.csv").read_text() == "x"


def test_interleaved_runs_leave_exactly_one_set(tmp_path):
    out = tmp_path / "o"
    a, b = OutputSet(out), OutputSet(out)
    for name in ("a1.csv", "a2.csv", "summary.json"):
        (a.stage / name).write_text("a")
    for name in ("b1.csv", "summary.json"):
        (b.stage / name).write_text("b")
    a.commit(summary="summary.json")
    b.commit(summary="summary.json")
    visible = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    assert visible == ["b1.csv", "summary.json"]
    assert (out / "summary.json").read_text() == "b"


def test_an_interrupted_run_keeps_the_previous_set(tmp_path):
    out = tmp_path / "o"
    with OutputSet(out) as s:
        (s.stage / "r.csv").write_text("old")
        s.commit()
    with pytest.raises(KeyboardInterrupt), OutputSet(out) as s:
        (s.stage / "r.csv").write_text("new")
        raise KeyboardInterrupt
    assert (out / "r.csv").read_text() == "old"
    assert json.loads((out / MANIFEST).read_text())["files"] == ["r.csv"]
    assert not [p for p in out.iterdir() if p.name.startswith(".passivearm-stage-")]


def test_a_killed_run_leaves_no_stage_after_the_next(tmp_path):
    out = tmp_path / "o"
    code = ("import os, sys; sys.path.insert(0, sys.argv[2]);"
            "from passivearm.outdir import OutputSet;"
            "s = OutputSet(sys.argv[1]); (s.stage / 'x.csv').write_text('x');"
            "os.kill(os.getpid(), 9)")
    src = str(Path(__file__).resolve().parents[1] / "src")
    subprocess.run([sys.executable, "-c", code, str(out), src], check=False)
    assert [p for p in out.iterdir() if p.name.startswith(".passivearm-stage-")]
    with OutputSet(out) as s:
        (s.stage / "y.csv").write_text("y")
        s.commit()
    assert not [p for p in out.iterdir() if p.name.startswith(".passivearm-stage-")]
    assert not (out / "x.csv").exists() and (out / "y.csv").exists()


def test_cli_errors_in_a_subprocess_have_no_traceback(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).resolve().parents[1] / "src"))
    p = subprocess.run([sys.executable, "-m", "passivearm", "goto", "0.1", "0.05",
                        "--time-limit", "0.0001", "--out", str(tmp_path / "g")],
                       capture_output=True, text=True, env=env, timeout=600)
    assert p.returncode == 2 and p.stderr.count("\n") == 1 and "Traceback" not in p.stderr
