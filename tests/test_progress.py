"""Progress lines (passivearm/_progress.py): on a terminal one line rewritten in place, off
it one line per tenth, none under --quiet; excite, animate, goto and crosscheck show them on
stderr and not under --quiet, and a run that fails on bad input prints only its error."""

import io
import re

import pytest

from passivearm import CouplingController, Step, _progress, paper_arm, simulate
from passivearm._progress import Progress
from passivearm.cli import main


class Tty(io.StringIO):
    def isatty(self):
        return True


def test_terminal_line_is_rewritten_in_place_and_ends_with_a_newline(monkeypatch):
    monkeypatch.setattr(_progress, "REDRAW", 0.0)
    out = Tty()
    with Progress("work", 4, "items", stream=out) as bar:
        for _ in range(4):
            bar.step(note="x")
    text = out.getvalue()
    assert text.startswith("\rwork [") and text.endswith("\n") and text.count("\n") == 1
    assert text.count("\r") == 6  # the start, 4 steps, the close
    assert "4/4 items" in text.rsplit("\r", 1)[1]


def test_off_a_terminal_one_line_per_tenth_and_nothing_when_disabled():
    out = io.StringIO()
    with Progress("work", 100, "items", stream=out) as bar:
        for _ in range(100):
            bar.step()
    lines = out.getvalue().splitlines()
    assert [ln.split("] ")[1].split()[0] for ln in lines] == [f"{k}/100" for k in
                                                             range(0, 101, 10)]
    quiet = io.StringIO()
    with Progress("work", 100, "items", stream=quiet, enabled=False) as bar:
        bar.step(100)
    assert quiet.getvalue() == ""


def test_deferred_line_waits_for_the_first_step_and_the_heartbeat_fills_gaps(monkeypatch):
    out = io.StringIO()
    with Progress("work", 3, "items", stream=out, defer=True):
        pass  # failed before its first step: nothing was said
    assert out.getvalue() == ""
    monkeypatch.setattr(_progress, "GAP", 0.05)
    import time

    out = io.StringIO()
    with Progress("work", 2, "items", stream=out, heartbeat=True) as bar:
        time.sleep(0.4)
        bar.step()
    lines = out.getvalue().splitlines()
    assert len(lines) >= 4 and all("0/2 items" in ln for ln in lines[:3])


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, ctrl, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.3)
    return res.to_npz(tmp_path_factory.mktemp("run") / "run.npz")


def _progress_lines(err: str, what: str) -> list[str]:
    return [ln for ln in err.splitlines() if ln.startswith(what)]


@pytest.mark.parametrize("quiet", [False, True])
def test_excite_and_animate_show_progress_unless_quiet(tmp_path, capsys, run_file, quiet):
    q = ["--quiet"] if quiet else []
    assert main(["excite", "--arm", "paper", "--duration", "0.5", "--out",
                 str(tmp_path / "rec.csv"), *q]) == 0
    lines = _progress_lines(capsys.readouterr().err, "excite: simulating")
    if quiet:
        assert lines == []
    else:
        assert lines[0].split("] ")[1].startswith("0/0.5 s") and "0.5/0.5 s" in lines[-1]
        assert len(lines) >= 3
    assert main(["animate", str(run_file), "--out", str(tmp_path / "a.gif"), "--fps", "10",
                 "--width", "160", "--height", "120", *q]) == 0
    lines = _progress_lines(capsys.readouterr().err, "animate a.gif")
    if quiet:
        assert lines == []
    else:
        assert re.search(r"\] 0/4 frames", lines[0]) and "4/4 frames" in lines[-1]


def test_goto_progress_and_a_bad_goal_prints_only_its_error(tmp_path, capsys):
    assert main(["goto", "0.9", "0", "--no-plot", "--out", str(tmp_path / "bad")]) == 2
    assert capsys.readouterr().err.count("\n") == 1  # no progress line before the error
    assert main(["goto", "0.35", "0.05", "--no-plot", "--out", str(tmp_path / "g")]) in (0, 1)
    lines = _progress_lines(capsys.readouterr().err, "goto: simulated")
    assert len(lines) >= 2 and float(lines[-1].split()[2]) > 0.5
    assert main(["goto", "0.35", "0.05", "--no-plot", "--quiet", "--out",
                 str(tmp_path / "q")]) in (0, 1)
    assert _progress_lines(capsys.readouterr().err, "goto") == []


@pytest.mark.parametrize("quiet", [False, True])
def test_crosscheck_counts_its_checks_unless_quiet(monkeypatch, capsys, quiet):
    """crosscheck's line counts the CHECKS checks run_crosscheck reports (the checks
    themselves are tests/model/test_crosscheck.py's; here a stand-in reports them)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    from passivearm.validation import crosscheck

    def fake(out=None, *, states, seed, progress=None):
        for k in range(crosscheck.CHECKS):
            progress(f"check {k}")
        return {"models": {}, "finite_differences": {}, "step_responses": {}, "passed": True}

    monkeypatch.setattr(crosscheck, "run_crosscheck", fake)
    assert main(["crosscheck", *(["--quiet"] if quiet else [])]) == 0
    lines = _progress_lines(capsys.readouterr().err, "crosscheck")
    if quiet:
        assert lines == []
    else:
        assert f"{crosscheck.CHECKS}/{crosscheck.CHECKS} checks" in lines[-1]
        assert lines[-1].endswith(f"check {crosscheck.CHECKS - 1}")


@pytest.mark.parametrize("quiet", [False, True])
def test_crosscheck_of_a_model_file_counts_its_checks_unless_quiet(capsys, quiet):
    """crosscheck --model runs the real checks of the shipped paper-arm URDF and counts the
    MODEL_CHECKS it reports (load, MuJoCo, Pinocchio's MJCF reader, finite differences)."""
    pytest.importorskip("mujoco")
    pytest.importorskip("pinocchio")
    from passivearm.data.models import path
    from passivearm.validation import crosscheck

    argv = ["crosscheck", "--model", str(path("arai_tachi.urdf")), "--states", "5"]
    assert main(argv + (["--quiet"] if quiet else [])) == 0
    captured = capsys.readouterr()
    assert "PASSED" in captured.out
    lines = _progress_lines(captured.err, "crosscheck")
    if quiet:
        assert lines == []
    else:
        done = f"{crosscheck.MODEL_CHECKS}/{crosscheck.MODEL_CHECKS} checks"
        assert done in lines[-1] and lines[-1].endswith("finite differences of the frames")
