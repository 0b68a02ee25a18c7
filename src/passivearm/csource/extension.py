"""The exported C controller as a CPython extension: the C backend of
:class:`~passivearm.control.compiled.CompiledLaw` and
:class:`~passivearm.control.compiled.CompiledStep` (docs/codegen.md, docs/performance.md).

    ext = native_module(spec, arm, coords) # built once per controller, then cached
    tau, qdd, mu = ext.law(state, q, qd, ydd)      # <prefix>_law
    tau, mu = ext.step(state, t, q, qd)            # <prefix>_step before the motor clip

The controller (``spec``: :func:`passivearm.control.compiled.controller_spec`, on ``arm`` in
``coords``) is rendered as the exported double-precision C (:func:`render.render`, prefix
``pa``), and a small extension (``c/pyext.c``, METH_FASTCALL functions) that
``#include``\\ s it is compiled into one shared library, cached under the hash of the
controller's data, the generator's source, the compiler, the flags and the Python headers
(:func:`cache_key`: a hit renders nothing and calls no CasADi) under :func:`build.cache_dir`
(``~/.cache/passivearm-c``, a folder only the user can write) like
:func:`build.shared_library`, and loaded with importlib only if its SHA-256 equals the one
recorded when it was built (:func:`build.trusted_library`; checked before the load). All
the controller's state is the caller's ``state`` buffer (float64: z [r], t_prev (NaN before
the first call), saturated, mu, locked [n]; the module's constants ``S_TPREV``, ``S_SAT``,
``S_MU``, ``S_LOCKED`` and ``STATE_SIZE`` give the offsets), so objects never share it.

Needs a C compiler (:func:`~passivearm.csource.build.compiler`), the Python headers
(``Python.h``) and CasADi (the ``codegen`` extra, to generate the model's C);
:class:`~passivearm.csource.build.CompilerError` or
:class:`~passivearm.errors.MissingDependencyError` says which is missing.
"""

from __future__ import annotations

import functools
import hashlib
import importlib.machinery
import importlib.util
import os
import shutil
import sys
import sysconfig
import tempfile
from pathlib import Path

import numpy as np

from passivearm.csource import build, templates
from passivearm.csource.build import CompilerError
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


@functools.cache
def _include_dir() -> Path:
    """sysconfig's include directory (constant in a process; ~0.3 ms to expand)."""
    return Path(sysconfig.get_paths()["include"])


def python_headers() -> Path:
    """The directory holding ``Python.h``; :class:`CompilerError` if it is not installed."""
    inc = _include_dir()
    if not (inc / "Python.h").is_file():
        raise CompilerError(f"Python.h not found in {inc}: install the Python development "
                            "headers (e.g. apt-get install python3-dev)")
    return inc


def _numpy_headers() -> str | None:
    """numpy's C headers (numpy arrays are then read without the buffer protocol), or None."""
    inc = np.get_include()
    return inc if (Path(inc) / "numpy" / "arrayobject.h").is_file() else None


def extension_source(spec: dict, arm, coords, prefix: str = "pa") -> dict[str, str]:
    """{file name: text}: the exported ``<prefix>.h``, ``<prefix>.c`` and the extension."""
    from passivearm._version import __version__
    from passivearm.csource.render import render
    from passivearm.kernels.generated.planar import (
        NONFINITE_MESSAGE,
        SINGULAR_MESSAGE,
        TORQUE_MESSAGE,
    )

    files = render(spec, arm, coords, prefix, "double")
    files[f"{MODULE}.c"] = templates.template("pyext.c").substitute(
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


#: the modules whose text decides the extension's text besides the controller's data: this
#: generator and the symbolic model it emits (their source is part of the cache key)
GENERATOR_MODULES = ("passivearm.csource.render", "passivearm.csource.extension",
                     "passivearm.csource.templates", "passivearm.csource.pyc",
                     "passivearm.csource.formulas", "passivearm.kernels.linalg",
                     "passivearm.model.symbolic.model", "passivearm.model.symbolic.emit",
                     "passivearm.model.planar", "passivearm.kernels.planar",
                     "passivearm.kernels.law", "passivearm.kernels.pid",
                     "passivearm.kernels.limits", "passivearm.kernels.reference",
                     "passivearm.kernels.generated.planar", "passivearm._version")

_generator_digest: str | None = None


def generator_digest() -> str:
    """SHA-256 of the source of :data:`GENERATOR_MODULES` and of the C templates (read once
    per process, no module imported): a change to the generator, its templates, the kernels
    it translates or the model it emits changes every cache key."""
    global _generator_digest
    if _generator_digest is None:
        h = hashlib.sha256()
        for name in GENERATOR_MODULES:
            spec = importlib.util.find_spec(name)
            origin = spec.origin if spec is not None else None
            h.update(name.encode() + b"\0")
            if origin and os.path.isfile(origin):
                h.update(Path(origin).read_bytes())
            h.update(b"\0")
        for text in templates.digest_texts():
            h.update(text.encode() + b"\0")
        _generator_digest = h.hexdigest()
    return _generator_digest


def _model_data(arm, coords) -> dict | None:
    """The arm and coordinates as the plain data the symbolic model is built from: a planar
    arm's packed table and gravity and its coordinates' (kind, index) plan; None for any
    other arm (its key then holds the generated text of its terms, :func:`cache_key`)."""
    from passivearm.model.planar import PlanarArm
    from passivearm.model.planar_coords import PlanarCoordinates

    if type(arm) is not PlanarArm or type(coords) is not PlanarCoordinates:
        return None
    P = np.ascontiguousarray(arm.params, np.float64)
    return dict(kind="planar", shape=list(P.shape), params=P.tobytes().hex(),
                gravity=[float(v) for v in np.asarray(arm.gravity, float)],
                kinds=[int(k) for k in coords.kinds], idx=[int(i) for i in coords.idx])


def cache_key(spec: dict, arm, coords, build_id=()) -> str:
    """The cache entry name of a controller's extension: a hash of everything its text and
    build depend on, computed from the controller's data (``spec``: gains, policy, limits,
    actuation, reference; :func:`_model_data`: the arm's parameters and the coordinates),
    :func:`generator_digest` and ``build_id`` (compiler, flags, headers), without building
    or rendering anything (no CasADi call) for a planar arm; any other arm's key holds the
    generated C of its terms instead of its table."""
    import json

    model = _model_data(arm, coords)
    if model is None:  # not plain data here: the generated text of its terms stands for it
        from passivearm.csource.render import terms_c

        model = dict(kind="terms", text=terms_c(arm, coords, "pa")[0])
    h = hashlib.sha256()
    h.update(json.dumps([spec, model, generator_digest(), list(build_id)],
                        sort_keys=True).encode())
    return f"ext-{h.hexdigest()[:20]}"


def _plan(spec, arm, coords):
    """(compiler, include flags, cache entry name, library file name) of a controller's
    extension: the entry is named by :func:`cache_key` (nothing is rendered here)."""
    cc = build.compiler()
    if cc is None:
        raise CompilerError("no C compiler found (cc, gcc, clang or $CC)")
    inc = python_headers()
    includes = ["-I", str(inc)]
    np_inc = _numpy_headers()
    if np_inc is not None:
        includes += ["-DPA_WITH_NUMPY", "-I", np_inc]
    suffix = importlib.machinery.EXTENSION_SUFFIXES[0]
    build_id = (cc, suffix, sys.version, np.__version__, *includes, *FLAGS)
    name = cache_key(spec, arm, coords, build_id)
    return cc, includes, name, f"{MODULE}{suffix}"


def library_path(spec: dict, arm, coords) -> Path:
    """Where a controller's extension is cached (built or not; arguments as for
    :func:`native_module`)."""
    _, _, name, filename = _plan(spec, arm, coords)
    return build.cache_dir() / name / filename


def native_module(spec: dict, arm, coords):
    """The compiled extension of the controller ``spec`` on ``arm`` in ``coords``
    (:func:`passivearm.control.compiled.controller_spec`; a module with ``law``, ``step``, ``N``,
    ``R``, ``STATE_SIZE`` and the state offsets ``S_TPREV``, ``S_SAT``, ``S_MU``,
    ``S_LOCKED``): built on first use (a one-line notice), then loaded from the
    cache, only if it is the library built there (:func:`build.trusted_library`, checked
    before the load; anything else is built over). :class:`CompilerError` without a C
    compiler or Python.h, or if the build fails;
    :class:`~passivearm.errors.MissingDependencyError` without CasADi;
    :class:`~passivearm.outdir.UnsafeDirectoryError` for a cache others can write."""
    cc, includes, name, filename = _plan(spec, arm, coords)
    key = str(build.cache_dir() / name / filename)
    if key in _loaded:  # verified and loaded by this process already
        return _loaded[key]
    cache = build.entry_dir(name)
    lib = cache / filename
    if not build.trusted_library(lib):  # checked BEFORE the load: a load runs its code
        try:
            _build(cc, extension_source(spec, arm, coords), includes, cache, lib)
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
