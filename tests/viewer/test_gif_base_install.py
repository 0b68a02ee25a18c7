"""A GIF needs only the base install (Pillow, as matplotlib does): ``passivearm animate``
writes one with imageio impossible to import, an MP4 then says which extra it needs, and a
report that cannot animate says so in the report and on the terminal."""

import subprocess
import sys
from pathlib import Path

import pytest

from passivearm import CouplingController, Step, paper_arm, simulate

SRC = Path(__file__).resolve().parents[2] / "src"
#: run the CLI with imageio (and imageio-ffmpeg) blocked: their import raises ImportError
BLOCKED = ("import sys; sys.modules['imageio'] = None; sys.modules['imageio.v2'] = None; "
           "sys.modules['imageio_ffmpeg'] = None; from passivearm.cli import main; "
           "sys.exit(main(sys.argv[1:]))")


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-c", BLOCKED, *args], cwd=cwd,
                          capture_output=True, text=True, timeout=300,
                          env={"PYTHONPATH": str(SRC), "PATH": "/usr/bin:/bin",
                               "HOME": str(Path.home()), "MPLBACKEND": "Agg"})


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    res = simulate(arm, ctrl, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.4)
    return res.to_npz(tmp_path_factory.mktemp("run") / "run.npz")


def test_gif_without_imageio(run_file, tmp_path):
    from PIL import Image

    proc = _cli("animate", str(run_file), "--out", "arm.gif", "--fps", "10", "--width",
                "320", "--height", "240", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    with Image.open(tmp_path / "arm.gif") as im:
        assert im.n_frames == 5  # 0.4 s at 10 frames/s: t = 0, 0.1, ..., 0.4
    # the check that imageio really was blocked: an MP4 cannot be written the same way
    proc = _cli("animate", str(run_file), "--out", "arm.mp4", cwd=tmp_path)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "'viz' extra" in lines[0] and "a .gif does not" in lines[0]
    assert not (tmp_path / "arm.mp4").exists()


def test_report_without_animation_says_so(monkeypatch, tmp_path, capsys):
    from passivearm.errors import MissingDependencyError
    from passivearm.experiments.registry import ExperimentResult
    from passivearm.report import animate as animate_module
    from passivearm.report import output

    arm = paper_arm()
    ctrl = CouplingController(arm, ["y"], reference=Step([0.05]))
    sim = simulate(arm, ctrl, q0=arm.inverse_kinematics(0.4, 0.0), duration=0.1)

    def no_pillow(*a, **k):
        raise MissingDependencyError("an animation needs Pillow: python3 -m pip install "
                                     "pillow")

    monkeypatch.setattr(animate_module, "animate", no_pillow)
    res = ExperimentResult(name="probe", kind="step", caption="probe", runs={"a": sim},
                           metrics={}, notes=[])
    written = output._write_viewers(res, tmp_path)
    assert [p.name for p in written] == ["probe_a_viewer.html"]
    assert res.notes == ["No animation for run a: an animation needs Pillow: python3 -m pip "
                         "install pillow"]
    err = capsys.readouterr().err
    assert "probe: no animation in the report: an animation needs Pillow" in err
