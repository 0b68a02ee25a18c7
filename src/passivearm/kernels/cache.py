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

**One cache whatever the install path.** numba files a function's cache under a folder named
after the absolute path of its source file, so ``pip install .`` (site-packages) and ``pip
install -e .`` (the checkout) compiled everything twice. :class:`KernelCacheLocator`, first
in numba's list of cache locators, files this package's kernels under ``CACHE_DIR/<package
folder, e.g. kernels or kernels/generated>`` and stamps them with the sha256 of their source
text: two copies of the same sources at different paths share one cache (the hash directory
already names the sources, numba's and Python's versions; numba's file names hold the
function, its first line and the Python version).

**A cache folder is the user's own.** numba's index files are pickles, so a cache that
someone else can write is code they can run here. The folders passivearm creates are mode
0700; a folder given by ``PASSIVEARM_NUMBA_CACHE`` or ``NUMBA_CACHE_DIR`` that already exists
must be owned by the user and not writable by group or others. Otherwise it is refused (one
line on stderr saying why and what to do, :data:`CACHE_REFUSED`) and the kernels compile into
a private temporary folder for this process instead.

**No silent compilation.** The first call of a kernel on a machine compiles it (seconds to a
minute for a group); later runs load it from the cache. A listener on numba's
``"numba:compile"`` event (which fires only on a cache miss) prints one line on stderr, at the
start of the first compilation of a process, saying what compiles and that it happens once per
machine, and one more line naming each further kernel whose compilation is still running
:data:`NOTICE_GAP` seconds after it started, so no stretch of compiling is silent for long.
``PASSIVEARM_COMPILE_NOTICE=0`` silences it. :func:`notice` prints such a line for other
one-time work (a C library built for cffi, generated code).

**One compilation per kernel across processes.** :func:`share_compilations` makes the
processes that share the cache (``passivearm reproduce``'s workers, a test session's
workers and subprocesses) compile a kernel one at a time, under a lock file named after it:
a second process that needs it meanwhile waits and loads the first one's from the cache.
Child processes inherit it through ``PASSIVEARM_COMPILE_LOCKS``.

:func:`copy_with_globals` makes copies of a kernel with other globals frozen in (the
generated kernels' plain-dynamics copies, the batch kernels on the generated rollouts);
:func:`called` a plain (not IR-inlined) copy of an ``inline="always"`` kernel, for the
generic kernels whose compilation IR inlining made slow (docs/performance.md, cold start).
"""

from __future__ import annotations

import hashlib
import importlib
import inspect
import os
import stat
import sys
import threading
import time
import types
from pathlib import Path

import numba
from numba.core import event as _event
from numba.core import typing as _typing
from numba.core.registry import CPUDispatcher

_PKG = Path(__file__).resolve().parent
#: the kernel sources hashed into the cache directory's name (paths relative to passivearm/)
KERNEL_SOURCES = tuple(f"kernels/{p.relative_to(_PKG).as_posix()}"
                       for p in sorted(_PKG.rglob("*.py")))
#: seconds: a compilation still running this long after it started is named on stderr
NOTICE_GAP = 2.0
#: where the compiled kernels are cached (set on import; None = numba's default)
CACHE_DIR: str | None = None


def kernel_hash() -> str:
    """sha1 (12 hex digits) of the kernel sources, the numba and llvmlite versions and the
    Python implementation and version (none of them a path)."""
    import llvmlite

    h = hashlib.sha1(numba.__version__.encode())
    h.update(f"|{llvmlite.__version__}|{sys.implementation.name}|{sys.version}|".encode())
    for rel in KERNEL_SOURCES:
        h.update(rel.encode())
        try:
            h.update((_PKG.parent / rel).read_bytes())
        except OSError:
            pass
    return h.hexdigest()[:12]


def cache_base() -> str:
    """The directory under which each kernel hash gets its cache: ``$PASSIVEARM_NUMBA_CACHE``,
    else ``$XDG_CACHE_HOME/passivearm-numba``, else ``~/.cache/passivearm-numba``."""
    base = os.environ.get("PASSIVEARM_NUMBA_CACHE")
    if base:
        return base
    user = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(user, "passivearm-numba")


#: why the cache folder asked for was refused (one line), or None
CACHE_REFUSED: str | None = None


def folder_problem(path: str) -> str | None:
    """Why the existing folder ``path`` may not hold compiled code that this process loads
    (None if it may): not a folder, not owned by this user, or writable by group or others.
    A folder that does not exist has no problem (it will be created 0700)."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as e:
        return f"cannot be read ({e.strerror})"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    uid = os.getuid() if hasattr(os, "getuid") else None
    if uid is not None and st.st_uid != uid:
        return f"is owned by user id {st.st_uid}, not by you ({uid})"
    if st.st_mode & (stat.S_IWGRP | stat.S_IWOTH):
        return f"is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o})"
    return None


def private_folder(path: str) -> str:
    """``path`` made a folder that only the user can use: every missing component created
    mode 0700 (existing ones are :func:`folder_problem`-checked by the caller). Returns it."""
    missing = []
    p = os.path.abspath(path)
    while not os.path.exists(p):
        missing.append(p)
        parent = os.path.dirname(p)
        if parent == p:
            break
        p = parent
    for d in reversed(missing):
        try:
            os.mkdir(d, 0o700)
        except FileExistsError:
            pass
        os.chmod(d, 0o700)  # whatever the umask
    return path


def _refuse(path: str, why: str, variable: str | None) -> str:
    """A private temporary cache folder instead of ``path``, with the one-line reason."""
    global CACHE_REFUSED
    import tempfile

    how = (f"fix it (chmod go-w, chown) or point {variable} at a folder of your own"
           if variable else "fix it (chmod go-w, chown) or set PASSIVEARM_NUMBA_CACHE")
    CACHE_REFUSED = (f"refusing the numba cache folder {path}: it {why}, and numba's cache "
                     "files are pickles (code that folder's writers could run here); kernels "
                     f"compile into a private temporary folder for this run; {how}")
    try:
        print(f"passivearm: {CACHE_REFUSED}", file=sys.stderr, flush=True)
    except (OSError, ValueError):
        pass
    tmp = tempfile.mkdtemp(prefix="passivearm-numba-")  # mode 0700
    import atexit
    import shutil

    atexit.register(shutil.rmtree, tmp, True)
    return tmp


def _configure() -> None:
    global CACHE_DIR
    explicit = os.environ.get("NUMBA_CACHE_DIR")
    if explicit:
        why = folder_problem(explicit)
        if why is not None:
            numba.config.CACHE_DIR = CACHE_DIR = _refuse(explicit, why, "NUMBA_CACHE_DIR")
            return
        try:
            private_folder(explicit)
        except OSError:
            pass
        CACHE_DIR = explicit
        return
    base = cache_base()
    variable = "PASSIVEARM_NUMBA_CACHE" if os.environ.get("PASSIVEARM_NUMBA_CACHE") else None
    path = os.path.join(base, kernel_hash())
    for folder in (base, path):
        why = folder_problem(folder)
        if why is not None:
            numba.config.CACHE_DIR = CACHE_DIR = _refuse(folder, why, variable)
            return
    try:
        private_folder(path)
    except OSError:
        return  # read-only home: numba falls back to __pycache__ next to the sources
    numba.config.CACHE_DIR = CACHE_DIR = path


_caching = importlib.import_module("numba.core.caching")
# numba >= 0.61 names them without the underscore
_UserProvided = (getattr(_caching, "UserProvidedCacheLocator", None)
                 or _caching._UserProvidedCacheLocator)
_CacheImpl = getattr(_caching, "CacheImpl", None) or _caching._CacheImpl


class KernelCacheLocator(_UserProvided):  # type: ignore[valid-type, misc]  # found by name
    """numba cache locator for this package's kernels (module doc): the cache folder is
    ``CACHE_DIR/<the source's folder relative to passivearm/>`` and the freshness stamp the
    sha256 of the source text, so neither depends on where the package is installed.
    Functions from other files (a user's, generated code elsewhere) go to numba's own
    locators."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        rel = Path(py_file).resolve().parent.relative_to(_PKG.parent)
        assert CACHE_DIR is not None  # from_function returns None without one
        self._cache_path = os.path.join(CACHE_DIR, *rel.parts)

    def get_source_stamp(self):
        with open(self._py_file, "rb") as fh:
            return "sha256:" + hashlib.sha256(fh.read()).hexdigest()

    @classmethod
    def from_function(cls, py_func, py_file):
        if not CACHE_DIR or not os.path.isfile(py_file):
            return None
        try:
            Path(py_file).resolve().relative_to(_PKG)
        except ValueError:
            return None  # not a kernel of this copy of the package
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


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

#: s: a compilation waits at most this long for another process's (then compiles anyway)
COMPILE_WAIT = 900.0
#: the environment variable naming the lock folder of :func:`share_compilations`
COMPILE_LOCKS_ENV = "PASSIVEARM_COMPILE_LOCKS"


def share_compilations(lock_dir) -> bool:
    """One compilation per kernel across the processes that share this cache (worker
    processes of ``passivearm reproduce``, pytest-xdist workers and their subprocesses; a
    no-op if this process shares already): wrap
    numba's ``Dispatcher.compile`` so that a kernel (module and qualified name) compiles in
    one process at a time, under the lock file ``lock_dir/<hash>.lock``, held while numba
    compiles it (or loads it from the on-disk cache, which it checks first); a second
    process that needs it meanwhile waits and then loads the first one's result. Processes
    inherit it through ``PASSIVEARM_COMPILE_LOCKS`` (:data:`COMPILE_LOCKS_ENV`), which this
    sets to ``lock_dir``. Returns False where there are no POSIX file locks or the folder
    cannot be made (each process then compiles what it needs: correct, slower).

    Only a signature the process has not got yet takes the lock. The process's own nested
    compilations of a kernel it holds do not lock again; locks are taken in the order of the
    call graph (a kernel, then its callees), inside numba's process-wide compiler lock, so two
    processes cannot wait for each other; :data:`COMPILE_WAIT` bounds a wait all the same.
    The numbers are numba's own: this changes only who compiles and when."""
    try:
        import fcntl
    except ImportError:
        return False
    from numba.core import sigutils
    from numba.core.compiler_lock import global_compiler_lock
    from numba.core.dispatcher import Dispatcher

    original = Dispatcher.compile
    if getattr(original, "_passivearm_locked", False):
        return True  # this process shares already (and its subprocesses the same folder)
    lock_dir = Path(lock_dir)
    try:
        lock_dir.mkdir(parents=True, exist_ok=True)
    except OSError:
        return False
    os.environ[COMPILE_LOCKS_ENV] = str(lock_dir)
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

    compile._passivearm_locked = True  # type: ignore[attr-defined]
    Dispatcher.compile = compile  # type: ignore[method-assign]
    return True

_configure()
# first in numba's list, replacing an earlier copy of this module's (a reload)
_CacheImpl._locator_classes[:] = [KernelCacheLocator] + [
    c for c in _CacheImpl._locator_classes
    if not (c.__name__ == "KernelCacheLocator" and c.__module__ == __name__)]
_event.register("numba:compile", COMPILE_NOTICE)
if os.environ.get(COMPILE_LOCKS_ENV):  # a parent process shares its compilations
    share_compilations(os.environ[COMPILE_LOCKS_ENV])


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


def called(kernel, name: str, *, readonly: tuple[str, ...] = (), error_model: str | None = None,
           **overrides):
    """A plain ``njit`` copy (named ``name``, so it has its own cache entry) of the
    ``inline="always"`` kernel ``kernel``, with ``overrides`` replacing globals of its source
    (:func:`copy_with_globals`). A kernel that calls the copy compiles a call instead of a
    second copy of its body (numba's IR inlining repeats typing and optimisation for every
    call site; LLVM may still inline the call): the same operations, the same numbers, much
    less to compile. The generic kernels (n at run time) use these; the generated ones
    keep the IR inlining (and ``error_model="numpy"``, which their called copies keep:
    kernels.straight).

    One compilation for all callers (:class:`OneSignature`): a call from another kernel
    compiles the copy for the caller's argument types with literal scalars (a constant n of
    a generated kernel) as their plain type and the arrays named in ``readonly`` (the ones
    it only reads) as read-only, so callers that pass an arm's read-only table and callers
    that pass a writable record's view share one compiled copy."""
    fn = copy_with_globals(kernel.py_func, name, **overrides)
    options: dict[str, object] = {"nopython": True, "boundscheck": None, "_nrt": False}
    if error_model is not None:
        options["error_model"] = error_model
    params = list(inspect.signature(fn).parameters)
    unknown = [p for p in readonly if p not in params]
    if unknown:
        raise TypeError(f"called({name!r}): readonly names {unknown} are not parameters of "
                        f"{kernel.py_func.__name__}{tuple(params)}")
    disp = OneSignature(py_func=fn, locals={}, targetoptions=options)
    disp.readonly_args = frozenset(params.index(p) for p in readonly)
    disp.enable_caching()
    return disp


class OneSignature(CPUDispatcher):
    """A numba dispatcher (:func:`called`) whose calls from other kernels compile the
    canonical form of the caller's argument types: literal scalars as their plain type (a
    generated kernel's constant n as int64), and the positions in ``readonly_args`` as
    read-only arrays. numba then converts each caller's arguments to that one signature
    (a writable array converts to a read-only one, a literal to its type), so the same
    copy is not compiled again per caller for types that make no difference to its code
    (the read-only flag only restricts typing). Calls from Python compile their own types,
    as numba's dispatcher does."""

    readonly_args: frozenset[int] = frozenset()

    def canonical(self, args) -> tuple:
        out = []
        for i, a in enumerate(args):
            a = numba.types.unliteral(a)
            if i in self.readonly_args and isinstance(a, numba.types.Array) and a.mutable:
                a = a.copy(readonly=True)
            out.append(a)
        return tuple(out)

    def get_call_template(self, args, kws):
        """numba's ``Dispatcher.get_call_template`` (typing a call from another kernel),
        compiling :meth:`canonical` of the argument types instead of the types themselves."""
        pysig, args = self._compiler.fold_argument_types(args, kws)
        if self._can_compile:
            self.compile(self.canonical(args))
        func_name = self.py_func.__name__
        template = _typing.make_concrete_template(f"CallTemplate({func_name})", key=func_name,
                                                  signatures=self.nopython_signatures)
        return template, pysig, args, {}
