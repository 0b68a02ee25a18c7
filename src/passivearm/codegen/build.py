"""Compiling an exported controller: the C compiler, the strict check, a shared library.

The compiler is ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on the PATH.
Without one, :func:`compiler` returns None and callers print a one-line notice (the export
is still written; the Python paths use numba, never C).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
from pathlib import Path

from passivearm.errors import ConfigError

STRICT_FLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2")


class CompilerError(ConfigError):
    """The C compiler rejected an exported controller (a defect of the generator: report
    it with the message)."""


def compiler() -> str | None:
    """Path of the C compiler, or None if none is installed."""
    cc = os.environ.get("CC")
    if cc and shutil.which(cc):
        return shutil.which(cc)
    for name in ("cc", "gcc", "clang"):
        p = shutil.which(name)
        if p:
            return p
    return None


def notice_no_compiler(what: str) -> None:
    print(f"passivearm: no C compiler found (cc, gcc, clang or $CC): {what}",
          file=sys.stderr)


def cache_dir() -> Path:
    """Where compiled controllers are cached (one directory per hash of their sources):
    ``$PASSIVEARM_C_CACHE``, else ``~/.cache/passivearm-c``."""
    return Path(os.environ.get("PASSIVEARM_C_CACHE", Path.home() / ".cache" / "passivearm-c"))


def _run(cmd, cwd):
    res = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=300)
    if res.returncode != 0:
        first = (res.stderr or res.stdout).strip().splitlines()
        raise CompilerError(f"{' '.join(cmd)} failed: {first[0] if first else res.returncode}"
                            " (a generator defect; please report it)")


def check_compiles(directory, sources) -> bool:
    """Compile each source with :data:`STRICT_FLAGS` (``-c``, output discarded); False (and
    a notice) if there is no compiler, :class:`CompilerError` if one fails."""
    cc = compiler()
    if cc is None:
        notice_no_compiler("the C files were written but not compile-checked")
        return False
    for src in sources:
        _run([cc, *STRICT_FLAGS, "-c", src, "-o", os.devnull], directory)
    return True


def shared_library(directory, source: str) -> Path:
    """Build ``source`` (in ``directory``) into a shared library, cached by the hash of its
    text under ``~/.cache/passivearm-c``; returns its path. :class:`CompilerError` if there
    is no compiler or it fails."""
    cc = compiler()
    if cc is None:
        raise CompilerError("no C compiler found (cc, gcc, clang or $CC): install one "
                            "(e.g. apt-get install gcc) to call the exported C from Python")
    directory = Path(directory)
    text = (directory / source).read_bytes()
    header = (directory / (Path(source).stem + ".h")).read_bytes()
    key = hashlib.sha256(text + header + cc.encode()).hexdigest()[:20]
    cache = cache_dir() / key
    lib = cache / (Path(source).stem + ".so")
    if lib.is_file():
        return lib
    cache.mkdir(parents=True, exist_ok=True)
    from passivearm.kernels.cache import notice

    notice(f"building {Path(source).name} with {Path(cc).name} (once per source; cached in "
           f"{cache})")
    tmp = cache / f".{os.getpid()}.so"
    _run([cc, *STRICT_FLAGS, "-fPIC", "-shared", "-I", str(directory),
          str(directory / source), "-o", str(tmp), "-lm"], directory)
    os.replace(tmp, lib)
    return lib
