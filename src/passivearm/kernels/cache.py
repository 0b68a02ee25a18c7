"""Where numba caches the compiled kernels, and the specialisation of a kernel on constants.

numba's on-disk cache (``cache=True``) is invalidated only when the file that defines a
function changes, not when a kernel it calls (and inlines) changes in another file, so an
edit to, say, ``kernels/planar.py`` would leave a stale rollout kernel in the cache. Importing
this module first (every kernel module does; ``passivearm.kernels`` imports it) points
``numba.config.CACHE_DIR`` at ``<user cache>/passivearm-numba/<hash of all kernel sources>``
(:data:`KERNEL_SOURCES`: every module of this package and of kernels/generated), so any
edit to any kernel source starts a fresh cache. An explicit ``NUMBA_CACHE_DIR`` in the
environment is respected.

:func:`copy_with_globals` makes the n-specialised copies of a kernel (loops over the joints
unrolled for n a compile-time constant: the same operations, the same numbers).
"""

from __future__ import annotations

import hashlib
import os
import types
from pathlib import Path

import numba

_PKG = Path(__file__).resolve().parent
#: the kernel sources hashed into the cache directory's name (paths relative to passivearm/)
KERNEL_SOURCES = tuple(f"kernels/{p.relative_to(_PKG).as_posix()}"
                       for p in sorted(_PKG.rglob("*.py")))


def kernel_hash() -> str:
    """sha1 (12 hex digits) of the kernel sources and the numba version."""
    h = hashlib.sha1(numba.__version__.encode())
    for rel in KERNEL_SOURCES:
        try:
            h.update((_PKG.parent / rel).read_bytes())
        except OSError:
            h.update(rel.encode())
    return h.hexdigest()[:12]


def _configure() -> None:
    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = os.path.join(base, "passivearm-numba", kernel_hash())
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:
        return  # read-only home: numba falls back to __pycache__ next to the sources
    numba.config.CACHE_DIR = path


_configure()


def copy_with_globals(fn, name: str, **overrides):
    """A copy of the Python function ``fn`` named ``name`` whose globals ``overrides``
    replace fn's. numba freezes globals as compile-time constants, so ``njit`` of the copy
    compiles the same source specialised on them (e.g. NJ = n joints), and the copy's own
    qualified name gives it its own entry in numba's on-disk cache."""
    new = types.FunctionType(fn.__code__, {**fn.__globals__, **overrides}, name,
                             fn.__defaults__, fn.__closure__)
    new.__qualname__ = name
    new.__module__ = fn.__module__
    new.__doc__ = fn.__doc__
    return new
