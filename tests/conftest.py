"""Fixtures shared by several test files.

``quick_reproduction``: ``passivearm reproduce --out DIR --quick`` through the CLI entry point,
run ONCE per test session even when pytest-xdist spreads the files over several workers (the
first worker to need it runs it under a lock file in the session's shared temporary directory;
the others wait for it and read the same directory). Tests must not modify that directory.

Under pytest-xdist each numba compilation runs under a lock file named after the kernel, in
the session's shared temporary directory (:func:`passivearm.kernels.cache.share_compilations`,
inherited by the tests' subprocesses): on a cold cache, a process that needs a kernel another
one is compiling waits for it and then loads it from the on-disk cache, instead of compiling
the same kernel a second time on the same cores.

Work units (``--dist loadgroup``, pyproject): a test file is one unit, run by one worker, as
``--dist loadfile`` makes it (its module-scoped fixtures run once, the kernels its tests share
compile in one worker), except tests that name their own ``xdist_group`` (the documents of
tests/test_docs_blocks.py, each run in its own interpreter: minutes of CPU in one file); the
units are handed out largest first (:func:`pytest_collection_modifyitems`).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
from pathlib import Path

import pytest


def pytest_configure(config):
    """Under pytest-xdist: :func:`passivearm.kernels.cache.share_compilations`, with its lock
    files in the session's temporary directory (the parent of this worker's ``popen-gwN``);
    the subprocesses the tests start (the CLI, the documents' blocks, Dask workers) inherit
    it through ``PASSIVEARM_COMPILE_LOCKS``."""
    if not os.environ.get("PYTEST_XDIST_WORKER") or not config.option.basetemp:
        return
    from passivearm.kernels.cache import share_compilations

    share_compilations(Path(config.option.basetemp).parent / "numba-compile-locks")


def pytest_collection_modifyitems(config, items):
    """The pytest-xdist work units (module doc): each test without an ``xdist_group`` mark
    gets its file's; the units are then ordered so that the tests that chose their own group
    (one heavy subprocess each) come first, then the files with the most tests, as
    pytest-xdist orders files (``--no-loadscope-reorder`` keeps this order): the long single
    tests start while the other worker has files to run, and the end of the session holds
    the smallest units, which the two workers share out evenly. Within a unit the tests keep
    their order, so a module's fixtures are set up once. Only in a pytest-xdist worker (a
    run with ``-n 0`` keeps the files' order)."""
    if not os.environ.get("PYTEST_XDIST_WORKER"):
        return
    units: dict[str, list] = {}
    own: set[str] = set()
    for item in items:
        mark = item.get_closest_marker("xdist_group")
        if mark is None:
            name = item.nodeid.split("::", 1)[0]
            item.add_marker(pytest.mark.xdist_group(name))
        else:
            name = str(mark.args[0] if mark.args else mark.kwargs.get("name", "default"))
            own.add(name)
        units.setdefault(name, []).append(item)
    order = sorted(units, key=lambda u: (u not in own, -len(units[u])))
    items[:] = [item for u in order for item in units[u]]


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
