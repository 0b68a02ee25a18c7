"""The exported C controller as a CPython extension: the C backend of
:class:`~passivearm.control.compiled.CompiledLaw` and
:class:`~passivearm.control.compiled.CompiledStep` (docs/codegen.md, docs/performance.md).

    ext = native_module(controller)        # built once per controller text, then cached
    tau, qdd, mu = ext.law(state, q, qd, ydd)      # <prefix>_law
    tau, mu = ext.step(state, t, q, qd)            # <prefix>_step before the motor clip

The controller is rendered as the exported double-precision C (:func:`export.render`, prefix
``pa``), and a small extension (:data:`templates.PYEXT`, METH_FASTCALL functions) that
``#include``\\ s it is compiled into one shared library, cached by the hash of its text, the
compiler, the flags and the Python headers under :func:`build.cache_dir`
(``~/.cache/passivearm-c``, a folder only the user can write) like
:func:`build.shared_library`, and loaded with importlib only if its SHA-256 equals the one
recorded when it was built (:func:`build.trusted_library`; checked before the load). All
the controller's state is the caller's ``state`` buffer (float64: z [r], t_prev (NaN before
the first call), saturated, mu, locked [n]; the module's constants ``S_TPREV``, ``S_SAT``,
``S_MU``, ``S_LOCKED`` and ``STATE_SIZE`` give the offsets), so objects never share it.

Needs a C compiler (:func:`~passivearm.codegen.build.compiler`), the Python headers
(``Python.h``) and CasADi (the ``codegen`` extra, to generate the model's C);
:class:`~passivearm.codegen.build.CompilerError` or
:class:`~passivearm.errors.MissingDependencyError` says which is missing.
"""

from __future__ import annotations

import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import sysconfig
import tempfile
from pathlib import Path
from string import Template

import numpy as np

from passivearm.codegen import build
from passivearm.codegen import templates as T
from passivearm.codegen.build import CompilerError
from passivearm.safetext import c_string

#: the extension's module name (PyInit_<name>); one file per controller text
MODULE = "_passivearm_native"
#: flags of the extension build: no FMA contraction and no fast-math (so the numbers of the
#: strict -std=c99 build: IEEE operations in the source's order), -O3 without errno for the
#: square roots and with direct calls inside the library (~20 ns of the ~0.35 us a call),
#: position-independent
FLAGS = ("-O3", "-fno-math-errno", "-ffp-contract=off", "-fvisibility=hidden",
         "-fno-semantic-interposition", "-fPIC", "-Wall", "-Wextra")

_loaded: dict[str, object] = {}


def python_headers() -> Path:
    """The directory holding ``Python.h``; :class:`CompilerError` if it is not installed."""
    inc = Path(sysconfig.get_paths()["include"])
    if not (inc / "Python.h").is_file():
        raise CompilerError(f"Python.h not found in {inc}: install the Python development "
                            "headers (e.g. apt-get install python3-dev)")
    return inc


def _numpy_headers() -> str | None:
    """numpy's C headers (numpy arrays are then read without the buffer protocol), or None."""
    inc = np.get_include()
    return inc if (Path(inc) / "numpy" / "arrayobject.h").is_file() else None


def extension_source(controller, prefix: str = "pa") -> dict[str, str]:
    """{file name: text}: the exported ``<prefix>.h``, ``<prefix>.c`` and the extension."""
    from passivearm._version import __version__
    from passivearm.codegen.export import render
    from passivearm.kernels.generated.planar import (
        NONFINITE_MESSAGE,
        SINGULAR_MESSAGE,
        TORQUE_MESSAGE,
    )

    files = render(controller, prefix, "double")
    files[f"{MODULE}.c"] = Template(T.PYEXT).substitute(
        P=prefix, PU=prefix.upper(), MODULE=MODULE, VERSION=__version__,
        MSG_NONFINITE=c_string(NONFINITE_MESSAGE), MSG_SINGULAR=c_string(SINGULAR_MESSAGE),
        MSG_TORQUE=c_string(TORQUE_MESSAGE),
        MSG_YDD=c_string("the commanded acceleration is not finite (ydd holds NaN or inf)"))
    return files


def _load(path: Path):
    key = str(path)
    mod = _loaded.get(key)
    if mod is None:
        loader = importlib.machinery.ExtensionFileLoader(MODULE, key)
        spec = importlib.util.spec_from_file_location(MODULE, key, loader=loader)
        if spec is None:  # pragma: no cover - a file ExtensionFileLoader accepts
            raise CompilerError(f"cannot load {path}")
        try:
            mod = importlib.util.module_from_spec(spec)
            loader.exec_module(mod)
        except ImportError as e:  # a damaged cache entry, another Python's build
            raise CompilerError(f"cannot load {path}: {e} (delete {path.parent} to rebuild "
                                "it)") from None
        _loaded[key] = mod
    return mod


def _plan(controller):
    """(compiler, {file: text}, include flags, cache entry name, library file name) of
    ``controller``'s extension: the entry is named by the hash of everything the build
    depends on."""
    cc = build.compiler()
    if cc is None:
        raise CompilerError("no C compiler found (cc, gcc, clang or $CC)")
    inc = python_headers()
    files = extension_source(controller)
    includes = ["-I", str(inc)]
    np_inc = _numpy_headers()
    if np_inc is not None:
        includes += ["-DPA_WITH_NUMPY", "-I", np_inc]
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    h = hashlib.sha256()
    for name in sorted(files):
        h.update(name.encode() + b"\0" + files[name].encode() + b"\0")
    h.update("\0".join((cc, suffix, sys.version, np.__version__, *includes, *FLAGS)).encode())
    return cc, files, includes, f"ext-{h.hexdigest()[:20]}", f"{MODULE}{suffix}"


def library_path(controller) -> Path:
    """Where ``controller``'s extension is cached (built or not)."""
    _, _, _, name, filename = _plan(controller)
    return build.cache_dir() / name / filename


def native_module(controller):
    """The compiled extension of ``controller`` (a module with ``law``, ``step``, ``N``,
    ``R``, ``STATE_SIZE`` and the state offsets ``S_TPREV``, ``S_SAT``, ``S_MU``,
    ``S_LOCKED``): built on first use (a one-line notice), then loaded from the
    cache, only if it is the library built there (:func:`build.trusted_library`, checked
    before the load; anything else is built over). :class:`CompilerError` without a C
    compiler or Python.h, or if the build fails;
    :class:`~passivearm.errors.MissingDependencyError` without CasADi;
    :class:`~passivearm.outdir.UnsafeDirectoryError` for a cache others can write."""
    cc, files, includes, name, filename = _plan(controller)
    key = str(build.cache_dir() / name / filename)
    if key in _loaded:  # verified and loaded by this process already
        return _loaded[key]
    cache = build.entry_dir(name)
    lib = cache / filename
    if not build.trusted_library(lib):  # checked BEFORE the load: a load runs its code
        try:
            _build(cc, files, includes, cache, lib)
        except OSError as e:  # an unwritable cache, a full disk
            raise CompilerError(f"cannot build the C backend in {cache}: {e} (set "
                                "PASSIVEARM_C_CACHE to a writable directory)") from None
    return _load(lib)


def _build(cc, files, includes, cache, lib):
    """Compile the extension into ``lib`` (in a private directory, then moved into place, so
    concurrent builds of one controller never see a partial file)."""
    from passivearm.kernels.cache import notice

    notice(f"building the C backend of CompiledLaw/CompiledStep with {Path(cc).name} "
           f"(once per controller; cached in {cache})")
    work = Path(tempfile.mkdtemp(prefix=".build-", dir=cache))
    try:
        for name, text in files.items():
            (work / name).write_text(text)
        link = ["-shared"]
        if sys.platform == "darwin":
            link = ["-bundle", "-undefined", "dynamic_lookup"]
        tmp = work / lib.name
        build._run([cc, *FLAGS, *link, *includes, "-I", str(work), f"{MODULE}.c", "-o",
                    str(tmp), "-lm"], work)
        for name in files:  # the sources beside the library, for reading
            os.replace(work / name, cache / name)
        build.record_library(tmp, lib)
        os.replace(tmp, lib)
    finally:
        shutil.rmtree(work, ignore_errors=True)
