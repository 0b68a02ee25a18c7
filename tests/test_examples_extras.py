"""examples/failed_motor.py names every extra it needs at once ('models,robots'), in one line
with exit status 2, on a machine that lacks them (Pinocchio blocked here)."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_failed_motor_names_models_and_robots():
    code = ("import runpy, sys; sys.modules['pinocchio'] = None; sys.argv = ['x', 'ur5']; "
            f"runpy.run_path({str(ROOT / 'examples' / 'failed_motor.py')!r}, "
            "run_name='__main__')")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, env={"PYTHONPATH": str(ROOT / "src"),
                                            "PATH": "/usr/bin:/bin"})
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "'models,robots' extras" in lines[0] and "models" in lines[0].split("(")[1]
    assert "pip install -e '.[models,robots]'" in lines[0]
