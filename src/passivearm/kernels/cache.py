"""Where numba caches the compiled kernels, and the specialisation of a kernel on constants.

numba's on-disk cache (``cache=True``) is invalidated only when the file that defines a
function changes, not when a kernel it calls (and inlines) changes in another file, so an
edit to, say, ``kernels/planar.py`` would leave a stale rollout kernel in the cache. Importing
this module first (every kernel module does; ``passivearm.kernels`` imports it) points
``numba.config.CACHE_DIR`` at ``<user cache>/passivearm-numba/<hash of all kernel sources>``
(:data:`KERNEL_SOURCES`: every module of this package, kernels/generated included), so any
edit to any kernel source starts a fresh cache. ``PASSIVEARM_NUMBA_CACHE`` replaces
``<user cache>/passivearm-numba`` (the hash directory goes under it);
an explicit ``NUMBA_CACHE_DIR`` is used as it is.

**No silent compilation.** The first call of a kernel on a machine compiles it (seconds to a
minute for a group); later runs load it from the cache. A listener on numba's
``"numba:compile"`` event (which fires only on a cache miss) prints one line on stderr, at the
start of the first compilation of a process, saying what compiles and that it happens once per
machine, and one more line naming each further kernel whose compilation is still running
:data:`NOTICE_GAP` seconds after it started, so no stretch of compiling is silent for long.
``PASSIVEARM_COMPILE_NOTICE=0`` silences it. :func:`notice` prints such a line for other
one-time work (a C library built for cffi, generated code).

:func:`copy_with_globals` makes copies of a kernel with other globals frozen in (the
generated kernels' plain-dynamics copies, the batch kernels on the generated rollouts);
:func:`called` a plain (not IR-inlined) copy of an ``inline="always"`` kernel, for the
generic kernels whose compilation IR inlining made slow (docs/performance.md, cold start).
"""

from __future__ import annotations

import hashlib
import os
import sys
import threading
import types
from pathlib import Path

import numba
from numba.core import event as _event

_PKG = Path(__file__).resolve().parent
#: the kernel sources hashed into the cache directory's name (paths relative to passivearm/)
KERNEL_SOURCES = tuple(f"kernels/{p.relative_to(_PKG).as_posix()}"
                       for p in sorted(_PKG.rglob("*.py")))
#: seconds: a compilation still running this long after it started is named on stderr
NOTICE_GAP = 2.0
#: where the compiled kernels are cached (set on import; None = numba's default)
CACHE_DIR: str | None = None


def kernel_hash() -> str:
    """sha1 (12 hex digits) of the kernel sources and the numba version."""
    h = hashlib.sha1(numba.__version__.encode())
    for rel in KERNEL_SOURCES:
        try:
            h.update((_PKG.parent / rel).read_bytes())
        except OSError:
            h.update(rel.encode())
    return h.hexdigest()[:12]


def cache_base() -> str:
    """The directory under which each kernel hash gets its cache: ``$PASSIVEARM_NUMBA_CACHE``,
    else ``$XDG_CACHE_HOME/passivearm-numba``, else ``~/.cache/passivearm-numba``."""
    base = os.environ.get("PASSIVEARM_NUMBA_CACHE")
    if base:
        return base
    user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(user, "passivearm-numba")


def _configure() -> None:
    global CACHE_DIR
    if os.environ.get("NUMBA_CACHE_DIR"):
        CACHE_DIR = os.environ["NUMBA_CACHE_DIR"]
        return
    path = os.path.join(cache_base(), kernel_hash())
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return  # read-only home: numba falls back to __pycache__ next to the sources
    numba.config.CACHE_DIR = CACHE_DIR = path


def _short(path: str | None) -> str:
    if not path:
        return "__pycache__ next to the sources"
    home = os.path.expanduser("~")
    return "~" + path[len(home):] if home != "/" and path.startswith(home + os.sep) else path


def notice(line: str) -> None:
    """Print ``passivearm: <line>`` on stderr (flushed), unless
    ``PASSIVEARM_COMPILE_NOTICE=0``. For one-time work a user would otherwise wait for in
    silence (first compilations, building a C library)."""
    if os.environ.get("PASSIVEARM_COMPILE_NOTICE", "1").strip().lower() in ("0", "no", "off",
                                                                             "false"):
        return
    try:
        print(f"passivearm: {line}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # closed or broken stderr: the notice is not essential
        pass


def _kernel_name(dispatcher) -> str:
    fn = getattr(dispatcher, "py_func", None)
    name = getattr(fn, "__qualname__", None) or getattr(fn, "__name__", "kernel")
    module = getattr(fn, "__module__", "") or ""
    return f"{module.rsplit('.', 1)[-1]}.{name}" if module else name


class _CompileNotice(_event.Listener):
    """numba "numba:compile" listener: the first-compilation notice (module doc). Only the
    outermost compilation of a thread counts (a kernel compiles its callees inside it); after
    the first line, a compilation still running :data:`NOTICE_GAP` seconds after it started
    is named by a timer thread, so a long one is never silent and short ones add no lines."""

    def __init__(self):
        self._local = threading.local()
        self.first = True
        self.compiled: list[str] = []    # outermost kernels compiled by this process

    def _late(self, name: str) -> None:
        notice(f"compiling {name} (first use, once per machine)")

    def on_start(self, event):
        depth = getattr(self._local, "depth", 0)
        self._local.depth = depth + 1
        if depth:
            return
        try:
            name = _kernel_name((event.data or {}).get("dispatcher"))
        except Exception:  # never let the notice break a compilation
            name = "kernel"
        self.compiled.append(name)
        if self.first:
            self.first = False
            notice(f"compiling numba kernels ({name} ...); this happens once per machine, "
                   f"the result is cached in {_short(CACHE_DIR)}")
        elif NOTICE_GAP <= 0:
            self._late(name)
        else:
            timer = threading.Timer(NOTICE_GAP, self._late, args=(name,))
            timer.daemon = True
            timer.start()
            self._local.timer = timer

    def on_end(self, event):
        self._local.depth = max(getattr(self._local, "depth", 1) - 1, 0)
        if not self._local.depth:
            timer = getattr(self._local, "timer", None)
            if timer is not None:
                timer.cancel()
                self._local.timer = None


#: the process's compile listener (``COMPILE_NOTICE.compiled`` names what it compiled)
COMPILE_NOTICE = _CompileNotice()

_configure()
_event.register("numba:compile", COMPILE_NOTICE)


def copy_with_globals(fn, name: str, **overrides):
    """A copy of the Python function ``fn`` named ``name`` whose globals ``overrides``
    replace fn's. numba freezes globals as compile-time constants, so ``njit`` of the copy
    compiles the same source specialised on them (e.g. another kernel it calls), and the copy's own
    qualified name gives it its own entry in numba's on-disk cache."""
    new = types.FunctionType(fn.__code__, {**fn.__globals__, **overrides}, name,
                             fn.__defaults__, fn.__closure__)
    new.__qualname__ = name
    new.__module__ = fn.__module__
    new.__doc__ = fn.__doc__
    return new


def called(kernel, name: str, *, error_model: str | None = None, **overrides):
    """A plain ``njit`` copy (named ``name``, so it has its own cache entry) of the
    ``inline="always"`` kernel ``kernel``, with ``overrides`` replacing globals of its source
    (:func:`copy_with_globals`). A kernel that calls the copy compiles a call instead of a
    second copy of its body (numba's IR inlining repeats typing and optimisation for every
    call site; LLVM may still inline the call): the same operations, the same numbers, much
    less to compile. The generic kernels (n at run time) use these; the generated ones
    keep the IR inlining (and ``error_model="numpy"``, which their called copies keep:
    kernels.straight)."""
    flags = {} if error_model is None else {"error_model": error_model}
    return numba.njit(cache=True, _nrt=False, **flags)(copy_with_globals(kernel.py_func, name,
                                                                         **overrides))
