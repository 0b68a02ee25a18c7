"""The C cache is verified before use (issue 24, deliverable 3): created 0700, refused in one
line when it is another user's or writable by others, and a compiled library is loaded only
if its SHA-256 equals the record written when passivearm built it, checked before the load:
a planted library whose constructor writes a marker file never runs (the marker never
appears), through CController (cffi) and through the CPython extension of compiled_law."""

from __future__ import annotations

import json
import os
import stat
import subprocess
from pathlib import Path

import pytest

from passivearm.csource.build import (
    CACHE_ENV,
    cache_dir,
    compiler,
    shared_library,
    trusted_library,
)
from passivearm.errors import ConfigError
from passivearm.outdir import UnsafeDirectoryError, private_dir

needs_cc = pytest.mark.skipif(compiler() is None, reason="no C compiler")

PLANTED = r"""
#include <stdio.h>
__attribute__((constructor)) static void planted(void)
{
    FILE *f = fopen(MARKER, "w");
    if (f) { fputs("the planted library ran\n", f); fclose(f); }
}
int pa_planted(void) { return 1; }
"""


def plant(lib: Path, marker: Path, tmp_path: Path) -> None:
    """Compile a library whose constructor writes ``marker`` onto ``lib``'s name."""
    src = tmp_path / "planted.c"
    src.write_text(PLANTED)
    subprocess.run([compiler(), "-shared", "-fPIC", f'-DMARKER="{marker}"', str(src), "-o",
                    str(lib)], check=True)
    assert lib.is_file()


def controller():
    from passivearm.control import CouplingController, Step
    from passivearm.model.planar import paper_arm

    return CouplingController(paper_arm(torque_limit=40.0), ["y"], reference=Step([0.05]))


def test_cache_folders_are_created_private_and_checked(tmp_path, monkeypatch):
    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "a" / "cache"))
    d = cache_dir()
    assert stat.S_IMODE(d.stat().st_mode) == 0o700
    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)
    monkeypatch.setenv(CACHE_ENV, str(shared))
    with pytest.raises(UnsafeDirectoryError, match="writable by group or others") as e:
        cache_dir()
    assert "\n" not in str(e.value) and CACHE_ENV in str(e.value)
    os.chmod(shared, 0o755)
    assert cache_dir() == shared  # the user's, not writable by others: used
    if os.getuid() == 0:  # root can give the folder to another user
        os.chown(shared, 4321, 4321)
        with pytest.raises(UnsafeDirectoryError, match="belongs to another user"):
            cache_dir()
    afile = tmp_path / "file"
    afile.write_text("x")
    with pytest.raises(UnsafeDirectoryError, match="not a directory"):
        private_dir(afile, "the C cache", CACHE_ENV)


@needs_cc
def test_a_planted_library_never_runs(tmp_path, monkeypatch, capsys):
    pytest.importorskip("casadi")
    pytest.importorskip("cffi")
    from passivearm.codegen import CController, export_c

    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    d = export_c(controller(), tmp_path / "export", precision="double", compile_check=False)
    lib = shared_library(d, "pa.c")
    assert trusted_library(lib) and stat.S_IMODE(lib.parent.stat().st_mode) == 0o700
    record = json.loads(lib.with_name(lib.name + ".sha256").read_text())
    assert record["size"] == lib.stat().st_size and len(record["sha256"]) == 64
    marker = tmp_path / "marker"
    # 1. over a built library (its record stays): the hash differs, it is built again
    plant(lib, marker, tmp_path)
    capsys.readouterr()
    assert shared_library(d, "pa.c") == lib
    assert "does not match the record" in capsys.readouterr().err
    assert trusted_library(lib) and not marker.exists()
    # 2. a library without a record (copied in by hand): never loaded, built over
    lib.with_name(lib.name + ".sha256").unlink()
    plant(lib, marker, tmp_path)
    c = CController(d)
    ctrl = controller()
    q = ctrl.arm.inverse_kinematics(0.4, 0.0)
    tau, _, mu = c.compute(0.0, q, [0.0, 0.0], c.reset())
    ref = ctrl.compute(0.0, q, [0.0, 0.0], ctrl.reset())  # the real controller ran
    assert abs(tau[0] - ref.tau[0]) <= 1e-9 * max(1.0, abs(ref.tau[0]))
    assert not marker.exists()


@needs_cc
def test_a_planted_extension_never_runs_and_an_open_cache_is_refused(tmp_path, monkeypatch,
                                                                     capsys):
    """The CPython extension behind compiled_law(backend="c")."""
    pytest.importorskip("casadi")
    import sysconfig

    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        pytest.skip("no Python.h")
    import passivearm.csource.extension as native

    monkeypatch.setenv(CACHE_ENV, str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_loaded", {})
    ctrl = controller()
    from passivearm.control.compiled import controller_spec

    lib = native.library_path(controller_spec(ctrl), ctrl.arm, ctrl.coords)
    lib.parent.mkdir(parents=True)
    marker = tmp_path / "marker"
    plant(lib, marker, tmp_path)
    law = ctrl.compiled_law(backend="c")
    assert law.backend == "c" and not marker.exists()
    assert "does not match the record" in capsys.readouterr().err
    assert trusted_library(lib)
    # a cache folder others can write: "c" refuses in one line, "auto" falls back to numba
    open_cache = tmp_path / "open"
    open_cache.mkdir()
    os.chmod(open_cache, 0o777)
    monkeypatch.setenv(CACHE_ENV, str(open_cache))
    monkeypatch.setattr(native, "_loaded", {})
    with pytest.raises(ConfigError, match="writable by group or others"):
        ctrl.compiled_law(backend="c")
    assert list(open_cache.iterdir()) == []


def test_a_compiler_that_writes_no_library_is_refused_and_nothing_recorded(tmp_path):
    """A $CC that exits 0 without writing its -o file: CompilerError in one line, no record
    (so nothing under the library's name is ever trusted)."""
    from passivearm.csource.build import CompilerError, record_library

    lib = tmp_path / "pa.so"
    with pytest.raises(CompilerError, match="wrote no library .*; check \\$CC"):
        record_library(tmp_path / ".build-pa.so", lib)
    assert not trusted_library(lib) and not list(tmp_path.iterdir())
