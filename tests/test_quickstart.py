"""The README quickstart: the Python snippet runs as written and does what the text says."""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

DOC = Path(__file__).resolve().parents[1] / "README.md"


def _block(marker: str) -> str:
    """The README's python block that contains ``marker`` (exactly one)."""
    blocks = [b for b in re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
              if marker in b]
    assert len(blocks) == 1, f"README.md should have one python block with {marker!r}"
    return blocks[0]


def test_every_python_block_is_tested():
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 2 and all(any(m in b for m in ("pa.paper_arm()", "pa.load("))
                                    for b in blocks)


def test_quickstart_snippet_runs_and_settles(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    scope = {"__name__": "quickstart"}
    exec(compile(_block("pa.paper_arm()"), str(DOC), "exec"), scope)
    res, tau, mu = scope["res"], scope["tau"], scope["mu"]
    # y settled on its target; x (compensating) moved through the coupling
    assert abs(res.coord("y")[-1] - 0.05) < 1e-6
    assert abs(res.coord("x")[-1] - 0.4) > 1e-3
    # the first torque accelerates y upwards from rest: the paper arm needs ~25 N m
    assert tau.shape == (1,) and 20.0 < tau[0] < 30.0
    assert abs(mu) > 0.1
    out = capsys.readouterr().out
    assert "tau = " in out and "y(T) = 0.050000 m" in out
    assert (tmp_path / "step_y.png").stat().st_size > 1000
    assert (tmp_path / "step_y.csv").stat().st_size > 1000


def test_any_arm_snippet_runs_as_written(tmp_path, monkeypatch, capsys):
    """The "Any arm" block: a URDF arm on the built-in simulator and on MuJoCo; the hand
    reaches its target, the failed wrist swings, and the two engines agree."""
    import numpy as np
    import pytest

    pytest.importorskip("pinocchio")
    pytest.importorskip("mujoco")
    monkeypatch.chdir(tmp_path)
    scope = {"__name__": "anyarm"}
    exec(compile(_block("pa.load("), str(DOC), "exec"), scope)
    res, mj, y0 = scope["res"], scope["mj"], scope["y0"]
    target = y0 + np.array([0.03, -0.02, 0.04, 0.0, 0.0])
    np.testing.assert_allclose(res.p[-1], target, atol=1e-4)
    assert np.ptp(res.q[:, 4]) > 0.3                  # the failed wrist swings
    assert np.abs(res.p - mj.p)[:, :3].max() < 1e-8   # Pinocchio vs MuJoCo physics
    assert "hand moved by [ 0.03 -0.02  0.04] m" in capsys.readouterr().out


def test_quickstart_commands_name_real_subcommands():
    from passivearm.cli import build_parser

    text = DOC.read_text()
    assert "python3 -m pip install . && passivearm reproduce --out passivearm-out" in text
    assert "python3 -m pip install -e '.[test]' && python3 -m pytest" in text
    parser = build_parser()
    for cmd in (["reproduce", "--out", "x", "--quick"],
                ["simulate", "examples/step_y.toml", "--out", "y"]):
        args = parser.parse_args(cmd)
        assert callable(args.func)
    assert (DOC.parent / "examples" / "step_y.toml").exists()
