"""The README's Python quickstart runs as written and does what it says."""

import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_quickstart_runs(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README has no python block"
    monkeypatch.chdir(tmp_path)
    scope = {}
    exec(compile(blocks[0], "README.md", "exec"), scope)
    res = scope["res"]
    assert abs(res.coord("y")[-1] - 0.05) < 1e-6
    assert abs(res.coord("x")[-1] - 0.4) > 1e-3
    assert (tmp_path / "step.png").stat().st_size > 1000
    assert scope["tau"].shape == (1,) and abs(scope["mu"]) > 0.1
