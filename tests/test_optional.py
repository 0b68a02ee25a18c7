"""Optional dependencies: without them, one line naming the extra and exit status 2.

The absence is simulated in a fresh interpreter (``sys.modules[name] = None`` makes ``import
name`` raise ImportError), so the installed Pinocchio and MuJoCo do not mask the message.
"""

import subprocess
import sys
import textwrap

import pytest

from passivearm._optional import require
from passivearm.errors import MissingDependencyError, PassiveArmError


def _run(code: str, blocked=("mujoco", "pinocchio"), timeout: float = 300):
    prelude = "import sys\n" + "".join(f"sys.modules[{m!r}] = None\n" for m in blocked)
    return subprocess.run([sys.executable, "-c", prelude + textwrap.dedent(code)],
                          capture_output=True, text=True, timeout=timeout)


def test_require_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "casadi_absent_for_test", None)
    with pytest.raises(MissingDependencyError) as e:
        require("casadi_absent_for_test", "codegen", "passivearm codegen")
    msg = str(e.value)
    assert msg == ("passivearm codegen needs the 'codegen' extra: "
                   "python3 -m pip install 'passivearm[codegen]'")
    assert isinstance(e.value, PassiveArmError) and isinstance(e.value, ImportError)
    assert e.value.extra == "codegen" and "\n" not in msg


def test_require_returns_the_module():
    import numpy

    assert require("numpy") is numpy


def test_crosscheck_without_models_extra_is_one_line_and_exit_2():
    p = _run("from passivearm.cli import main\nsys.exit(main(['crosscheck']))")
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert lines == ["passivearm: error: passivearm crosscheck needs the 'models' extra: "
                     "python3 -m pip install 'passivearm[models]'"]


def test_crosscheck_model_file_without_mujoco(tmp_path):
    p = _run("from passivearm.cli import main\n"
             "sys.exit(main(['crosscheck', '--model', 'arm.xml']))", blocked=("mujoco",))
    assert p.returncode == 2
    assert "'models' extra" in p.stderr and "Traceback" not in p.stderr


@pytest.mark.parametrize("name, what", [
    ("load_urdf", "loading a URDF file"), ("load_mjcf", "loading an MJCF file"),
    ("simulate_mujoco", "the MuJoCo engine"), ("MjcfArm", "loading an MJCF file")])
def test_lazy_names_without_models_extra(name, what):
    p = _run(f"""
        import passivearm
        from passivearm.data.models import path as model_path
        try:
            f = getattr(passivearm, {name!r})
            if {name!r} == "load_urdf":
                f(model_path("arai_tachi.urdf"))
        except passivearm.PassiveArmError as e:
            print(type(e).__name__, e)
            sys.exit(2)
        sys.exit(0)
        """)
    assert p.returncode == 2, p.stderr
    assert p.stdout.startswith("MissingDependencyError " + what), p.stdout
    assert "python3 -m pip install 'passivearm[models]'" in p.stdout


def test_load_without_models_extra():
    p = _run("""
        import passivearm
        from passivearm.data.models import path as model_path
        try:
            passivearm.load(model_path("arai_tachi.xml"))
        except passivearm.PassiveArmError as e:
            print(e)
            sys.exit(2)
        """)
    assert p.returncode == 2 and "'models' extra" in p.stdout, (p.stdout, p.stderr)


def test_every_subcommand_help_works_without_optional_dependencies():
    p = _run("""
        import contextlib, io
        from passivearm.cli import build_parser, main
        import argparse
        parser = build_parser()
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
        for name in sub.choices:
            with contextlib.redirect_stdout(io.StringIO()):
                try:
                    main([name, "--help"])
                except SystemExit as e:
                    assert e.code == 0, name
        print(sorted(sub.choices))
        """)
    assert p.returncode == 0, p.stderr
    assert "crosscheck" in p.stdout


def test_core_needs_no_optional_dependency():
    p = _run("""
        import numpy as np, passivearm as pa
        arm = pa.paper_arm()
        q0 = arm.inverse_kinematics(0.4, 0.0)
        c = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
        r = pa.simulate(arm, c, q0=q0, duration=0.05)
        print(len(r.t))
        """, timeout=1500)  # may compile the numba kernels (cold cache: minutes on CI)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "51"


def test_benchmarks_without_the_bench_extra():
    import os
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    p = subprocess.run(
        [sys.executable, "-c", "import sys\nsys.modules['mujoco'] = None\n"
         "from benchmarks.run import main\nsys.exit(main(['--quick']))"],
        capture_output=True, text=True, timeout=300, cwd=root,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(
            [str(root), str(root / "src"), os.environ.get("PYTHONPATH", "")])})
    assert p.returncode == 2, p.stderr
    assert p.stderr.strip() == ("benchmarks: error: python -m benchmarks needs the 'bench' "
                                "extra: python3 -m pip install 'passivearm[bench]'")
