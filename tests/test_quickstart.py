"""The README quickstart: the Python snippet runs as written and does what the text says."""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

DOC = Path(__file__).resolve().parents[1] / "README.md"


def test_quickstart_snippet_runs_and_settles(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) == 1, "README.md should have exactly one python block"
    monkeypatch.chdir(tmp_path)
    scope = {"__name__": "quickstart"}
    exec(compile(blocks[0], str(DOC), "exec"), scope)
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
