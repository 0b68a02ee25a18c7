"""kernels.cache.share_compilations: processes that share the cache compile a kernel one at a
time (lock files named after the kernel), and a child process inherits it through
PASSIVEARM_COMPILE_LOCKS."""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

fcntl = pytest.importorskip("fcntl")

SRC = str(Path(__file__).resolve().parents[2] / "src")

CHILD = textwrap.dedent("""
    import sys, time
    import passivearm.kernels.cache as cache
    from numba import njit
    from numba.core.dispatcher import Dispatcher

    assert getattr(Dispatcher.compile, "_passivearm_locked", False), "not shared"

    @njit
    def shared_probe(x):
        return 2.0 * x

    print("ready", flush=True)
    assert shared_probe(1.5) == 3.0  # its first call compiles it
    print(time.monotonic_ns(), flush=True)
""")


def _lock_path(lock_dir: Path) -> Path:
    name = "__main__.shared_probe"
    return lock_dir / (hashlib.sha1(name.encode()).hexdigest()[:16] + ".lock")


def test_a_child_inherits_the_locks_and_waits_for_a_compilation_held_elsewhere(tmp_path):
    """While another process holds the kernel's lock, the child's compilation waits; it
    compiles (and returns the right number) once the lock is released."""
    lock_dir = tmp_path / "locks"
    lock_dir.mkdir()
    env = dict(os.environ, PYTHONPATH=SRC, PASSIVEARM_COMPILE_LOCKS=str(lock_dir),
               PASSIVEARM_NUMBA_CACHE=str(tmp_path / "cache"), PASSIVEARM_COMPILE_NOTICE="0")
    with open(_lock_path(lock_dir), "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        child = subprocess.Popen([sys.executable, "-c", CHILD], env=env, text=True,
                                 stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        assert child.stdout is not None
        first = child.stdout.readline()  # the child is about to compile
        assert first.strip() == "ready", child.communicate()
        try:
            child.wait(timeout=1.0)
        except subprocess.TimeoutExpired:
            pass
        assert child.poll() is None, child.communicate()  # waiting for the lock
        released = time.monotonic_ns()
        fcntl.flock(fh, fcntl.LOCK_UN)
    out, err = child.communicate(timeout=120)
    assert child.returncode == 0, err
    assert int(out.split()[-1]) > released  # it compiled after the lock was released


def test_without_the_variable_nothing_is_patched(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "PASSIVEARM_COMPILE_LOCKS"}
    env.update(PYTHONPATH=SRC, PASSIVEARM_NUMBA_CACHE=str(tmp_path / "cache"))
    code = ("import passivearm.kernels.cache\n"
            "from numba.core.dispatcher import Dispatcher\n"
            "print(getattr(Dispatcher.compile, '_passivearm_locked', False))")
    out = subprocess.run([sys.executable, "-c", code], env=env, text=True,
                         capture_output=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "False"
