"""Fixtures shared by several test files.

``quick_reproduction``: ``passivearm reproduce --out DIR --quick`` through the CLI entry point,
run ONCE per test session even when pytest-xdist spreads the files over several workers (the
first worker to need it runs it under a lock file in the session's shared temporary directory;
the others wait for it and read the same directory). Tests must not modify that directory.

Under pytest-xdist each numba compilation runs under a lock file named after the kernel, in
the session's shared temporary directory (:func:`_one_compilation_per_kernel`): on a cold
cache, a worker that needs a kernel another worker is compiling waits for it and then loads it
from the on-disk cache, instead of compiling the same kernel a second time on the same cores.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import time
from pathlib import Path

import pytest

#: s: a compilation waits at most this long for another worker's (then compiles anyway)
COMPILE_WAIT = 900.0


def _one_compilation_per_kernel(lock_dir: Path) -> None:
    """Wrap numba's ``Dispatcher.compile`` so that a kernel (module and qualified name)
    compiles in one pytest-xdist worker at a time: the lock file ``lock_dir/<hash>.lock`` is
    held while numba compiles it (or loads it from its on-disk cache, which it checks first),
    so a second worker that needs it meanwhile waits and then loads the first one's result.

    Only a signature the process has not got yet takes the lock. The process's own nested
    compilations of a kernel it holds do not lock again; locks are taken in the order of the
    call graph (a kernel, then its callees), inside numba's process-wide compiler lock, so two
    workers cannot wait for each other; :data:`COMPILE_WAIT` bounds a wait all the same. The
    numbers are numba's own: this changes only who compiles and when."""
    try:
        import fcntl
    except ImportError:  # no POSIX locks: each worker compiles what it needs (correct, slower)
        return
    from numba.core import sigutils
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.dispatcher import Dispatcher

    original = Dispatcher.compile
    if getattr(original, "_passivearm_locked", False):
        return
    held: set[str] = set()

    def compile(self, sig):
        args, _ = sigutils.normalize_signature(sig)
        fn = self.py_func
        name = f"{getattr(fn, '__module__', '')}.{getattr(fn, '__qualname__', fn)}"
        with global_compiler_lock:
            if tuple(args) in self.overloads or name in held:
                return original(self, sig)
            path = lock_dir / (hashlib.sha1(name.encode()).hexdigest()[:16] + ".lock")
            with open(path, "w") as fh:
                deadline = time.monotonic() + COMPILE_WAIT
                while True:
                    try:
                        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
                        break
                    except BlockingIOError:
                        if time.monotonic() > deadline:
                            return original(self, sig)
                        time.sleep(0.05)
                held.add(name)
                try:
                    return original(self, sig)
                finally:
                    held.discard(name)
                    fcntl.flock(fh, fcntl.LOCK_UN)

    compile._passivearm_locked = True
    Dispatcher.compile = compile


def pytest_configure(config):
    """Under pytest-xdist: :func:`_one_compilation_per_kernel`, with its lock files in the
    session's temporary directory (the parent of this worker's ``popen-gwN``)."""
    if not os.environ.get("PYTEST_XDIST_WORKER") or not config.option.basetemp:
        return
    lock_dir = Path(config.option.basetemp).parent / "numba-compile-locks"
    lock_dir.mkdir(parents=True, exist_ok=True)
    _one_compilation_per_kernel(lock_dir)


def pytest_report_header(config):
    """Say up front whether this session starts with a cold numba cache (kernels/cache.py):
    the compilations then happen inside the tests, whose output pytest captures."""
    from passivearm.kernels import cache

    where = cache.CACHE_DIR
    files = sum(1 for _ in Path(where).rglob("*.nbi")) if where and Path(where).is_dir() else 0
    state = (f"{files} cached kernel index files" if files else
             "EMPTY: the first tests compile the kernels (once per machine, minutes)")
    return f"passivearm numba cache {where}: {state}"


@contextlib.contextmanager
def _locked(path: Path):
    try:
        import fcntl
    except ImportError:  # no POSIX locks: each worker runs its own copy (correct, slower)
        yield
        return
    with open(path, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def _shared_root(tmp_path_factory) -> Path:
    """The session's temporary directory shared by its pytest-xdist workers (each worker's
    own base is ``<session>/popen-gwN``)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


@pytest.fixture(scope="session")
def quick_reproduction(tmp_path_factory) -> tuple[Path, list[str]]:
    """(output directory, stdout lines) of one ``passivearm reproduce --quick`` run."""
    from passivearm.cli import main

    root = _shared_root(tmp_path_factory)
    out = root / "quick-reproduce"
    log = root / "quick-reproduce.log.json"
    with _locked(root / "quick-reproduce.lock"):
        if not log.exists():
            buf = io.StringIO()
            with contextlib.redirect_stdout(buf):
                rc = main(["reproduce", "--out", str(out), "--quick"])
            assert rc == 0, buf.getvalue()
            log.write_text(json.dumps(buf.getvalue().strip().splitlines()))
    return out, json.loads(log.read_text())
