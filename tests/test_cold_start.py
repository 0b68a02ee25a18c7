"""Cold start (issue 11, deliverable 4): the first compilation says what it is doing, a warm
run says nothing, and without a C compiler everything but the C build works with a notice.

The CLI runs in a subprocess with ``PASSIVEARM_NUMBA_CACHE`` pointing at an empty directory
(the project's own cache variable, kernels/cache.py), so the run is cold whatever this
machine's cache holds; ``export-c`` is the command used because it compiles only small
kernels (the arm's checks and the inverse kinematics of its default q0), which keeps the
cold run to seconds.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from numba import njit

from passivearm.kernels import cache

pytest.importorskip("casadi")

EXPORT = ["-m", "passivearm", "export-c", "--arm", "paper", "--passive", "psi",
          "--controlled", "y", "--target", "0.05"]


#: the late notice of one kernel (kernels/cache.py ``_CompileNotice._late``), any module
LATE = re.compile(r"^passivearm: compiling [A-Za-z_]\w*\.[\w.<>]+ \(first use, once per "
                  r"machine\)$")


def _env(tmp_path, *, cold=True, **extra):
    """The subprocess's environment: this checkout's sources first; ``cold``: an empty
    numba cache under tmp_path (else this machine's cache, shared with the rest of the
    suite)."""
    env = {k: v for k, v in os.environ.items() if k != "PASSIVEARM_COMPILE_NOTICE"}
    src = str(Path(cache.__file__).resolve().parents[2])
    env["PYTHONPATH"] = os.pathsep.join([src, env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    if cold:
        env.pop("NUMBA_CACHE_DIR", None)
        env["PASSIVEARM_NUMBA_CACHE"] = str(tmp_path / "numba")
    env["PASSIVEARM_C_CACHE"] = str(tmp_path / "c")
    env.update(extra)
    return env


def _run(args, env, cwd):
    return subprocess.run([sys.executable, *args], env=env, cwd=cwd, capture_output=True,
                          text=True, timeout=900)


def test_a_late_notice_matches_the_form_the_cold_test_accepts(monkeypatch, capsys):
    """The form checked above is the listener's own: a kernel of any module named late."""
    monkeypatch.setattr(cache, "NOTICE_GAP", -1.0)
    listener = cache._CompileNotice()
    listener.first = False
    listener._late("law.some_kernel")
    line = capsys.readouterr().err.strip()
    assert LATE.match(line), line


def _compile_lines(stderr: str) -> list[str]:
    return [ln for ln in stderr.splitlines() if ln.startswith("passivearm: compiling")]


def test_cold_cli_prints_one_notice_and_warm_cli_none(tmp_path):
    env = _env(tmp_path)
    cold = _run([*EXPORT, "--out", str(tmp_path / "a")], env, tmp_path)
    assert cold.returncode == 0, cold.stderr
    lines = _compile_lines(cold.stderr)
    # the header names the first kernel and the cache; a kernel that took longer than
    # NOTICE_GAP to compile (load-dependent) adds a line naming it
    assert lines and lines[0].startswith("passivearm: compiling numba kernels ("), cold.stderr
    assert "once per machine" in lines[0] and "planar." in lines[0]
    hashed = tmp_path / "numba" / cache.kernel_hash()
    assert str(hashed) in lines[0]
    # any later line is the late notice of a kernel that ran past NOTICE_GAP: which ones do
    # depends on the machine's load, so any compiled kernel may be named, in that one form
    assert all(LATE.match(ln) for ln in lines[1:]), lines
    assert any(hashed.rglob("*.nbi")), "the compiled kernel was not cached where the notice says"

    warm = _run([*EXPORT, "--out", str(tmp_path / "b")], env, tmp_path)
    assert warm.returncode == 0, warm.stderr
    assert _compile_lines(warm.stderr) == [], warm.stderr
    assert (tmp_path / "b" / "pa.c").read_text() == (tmp_path / "a" / "pa.c").read_text()


def test_notice_can_be_silenced(tmp_path):
    env = _env(tmp_path, PASSIVEARM_COMPILE_NOTICE="0")
    res = _run([*EXPORT, "--out", str(tmp_path / "a")], env, tmp_path)
    assert res.returncode == 0, res.stderr
    assert _compile_lines(res.stderr) == []
    assert any((tmp_path / "numba").rglob("*.nbi"))  # it did compile, silently on request


def test_listener_names_each_kernel_after_a_gap(monkeypatch, capsys):
    """The first outermost compilation prints the header; a later one that ends within
    NOTICE_GAP prints nothing; one that runs past it is named; a callee compiled inside its
    caller's compilation is not announced on its own."""
    from numba.core import event

    listener = cache._CompileNotice()
    event.unregister("numba:compile", cache.COMPILE_NOTICE)  # only this test's listener
    event.register("numba:compile", listener)
    try:
        @njit
        def inner_kernel(x):
            return x + 1.0

        @njit
        def outer_kernel(x):
            return inner_kernel(x) * 2.0

        @njit
        def second_kernel(x):
            return x - 1.0

        @njit
        def third_kernel(x):
            return x * 3.0

        assert outer_kernel(1.0) == 4.0
        first = capsys.readouterr().err.splitlines()
        assert len(first) == 1 and "outer_kernel" in first[0] and "once per machine" in first[0]
        monkeypatch.setattr(cache, "NOTICE_GAP", 1e9)
        assert second_kernel(1.0) == 0.0
        assert capsys.readouterr().err == ""
        monkeypatch.setattr(cache, "NOTICE_GAP", -1.0)
        assert third_kernel(1.0) == 3.0
        third = capsys.readouterr().err.splitlines()
        assert len(third) == 1 and "third_kernel" in third[0]
        @njit
        def fourth_kernel(x):
            return x * 4.0

        monkeypatch.setattr(cache, "NOTICE_GAP", 1e-4)  # any compilation runs longer
        assert fourth_kernel(1.0) == 4.0
        fourth = capsys.readouterr().err.splitlines()
        assert len(fourth) == 1 and "fourth_kernel" in fourth[0]
        names = [n.rsplit(".", 1)[-1] for n in listener.compiled]
        assert names == ["outer_kernel", "second_kernel", "third_kernel", "fourth_kernel"]
    finally:
        event.unregister("numba:compile", listener)
        event.register("numba:compile", cache.COMPILE_NOTICE)


def _no_compiler_env(tmp_path):
    """PATH holding only the Python interpreter and CC naming a missing binary; the numba
    cache is the machine's (the kernels are the ones the rest of the suite compiles)."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python3").symlink_to(sys.executable)
    return _env(tmp_path, cold=False, PATH=str(bin_dir), CC=str(tmp_path / "no-such-cc"))


def test_without_a_c_compiler_export_and_numba_paths_work(tmp_path):
    env = _no_compiler_env(tmp_path)
    check = ("from passivearm.csource.build import compiler; assert compiler() is None, "
             "compiler()")
    assert _run(["-c", check], env, tmp_path).returncode == 0

    res = _run([*EXPORT, "--out", str(tmp_path / "exp")], env, tmp_path)
    assert res.returncode == 0, res.stderr
    notes = [ln for ln in res.stderr.splitlines() if "no C compiler" in ln]
    assert len(notes) == 1 and notes[0].startswith("passivearm: "), res.stderr
    assert (tmp_path / "exp" / "pa.c").is_file() and (tmp_path / "exp" / "pa.h").is_file()

    # the numba path (controller step and simulation) needs no C compiler; the C controller
    # refuses with one line that says what to install, and the CLI exits 2 on it
    code = (
        "import numpy as np, passivearm as pa\n"
        "from passivearm.codegen import CController\n"
        "from passivearm.csource.build import CompilerError\n"
        "arm = pa.paper_arm(); q0 = arm.inverse_kinematics(0.4, 0.0, branch=+1)\n"
        "ctrl = pa.CouplingController(arm, ['y'], reference=pa.Step([0.05]))\n"
        "res = pa.simulate(arm, ctrl, q0=q0, duration=0.2)\n"
        "print(repr(float(res.coord('y')[-1])))\n"
        f"try:\n    CController({str(tmp_path / 'exp')!r})\n"
        "except CompilerError as e:\n    print('ERR', e)\n"
        "law = ctrl.compiled_law()\n"  # the C backend falls back to numba, with a notice
        "print(law.backend, law(q0, np.zeros(2), np.array([1.0]))[0][0] != 0.0)\n"
    )
    run = _run(["-c", code], env, tmp_path)
    assert run.returncode == 0, run.stderr
    out = run.stdout.splitlines()
    y_end = float(out[0])
    assert 0.02 < y_end < 0.1  # the y step (0 -> 0.05 m) is under way
    import passivearm as pa

    arm = pa.paper_arm()
    ctrl = pa.CouplingController(arm, ["y"], reference=pa.Step([0.05]))
    ref = pa.simulate(arm, ctrl, q0=arm.inverse_kinematics(0.4, 0.0, branch=+1), duration=0.2)
    assert np.isclose(y_end, ref.coord("y")[-1], rtol=0, atol=1e-15)
    assert out[1].startswith("ERR no C compiler") and out[2] == "numba True" and len(out) == 3
    fallback = [ln for ln in run.stderr.splitlines() if "using the numba backend" in ln]
    assert len(fallback) == 1 and "CompiledLaw: no C backend (no C compiler" in fallback[0]
