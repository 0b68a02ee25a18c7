"""Compiling an exported controller: the C compiler, the strict check, a shared library.

The compiler is ``$CC`` if set, else the first of ``cc``, ``gcc``, ``clang`` on the PATH.
Without one, :func:`compiler` returns None and callers print a one-line notice (the export
is still written; the Python paths use numba, never C).

The cache (:func:`cache_dir`) is a folder only the user can write, and a library in it is
loaded only if its SHA-256 equals the one recorded when passivearm built it
(:func:`trusted_library`, docs/security.md).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from passivearm.errors import ConfigError
from passivearm.outdir import atomic_write, file_digest, private_dir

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


#: the environment variable that moves the C cache
CACHE_ENV = "PASSIVEARM_C_CACHE"


def cache_dir() -> Path:
    """Where compiled controllers are cached (one directory per hash of their sources):
    ``$PASSIVEARM_C_CACHE``, else ``~/.cache/passivearm-c``; created 0700, and refused
    (:class:`~passivearm.outdir.UnsafeDirectoryError`, one line) if it belongs to another
    user or group or others can write it (:func:`passivearm.outdir.private_dir`): a library
    in it is loaded into the process."""
    env = os.environ.get(CACHE_ENV)
    path = Path(env) if env else Path.home() / ".cache" / "passivearm-c"
    return private_dir(path, "the C cache", CACHE_ENV)


def entry_dir(name: str) -> Path:
    """The cache entry ``name`` (a hash) under :func:`cache_dir`, created 0700 and checked."""
    return private_dir(cache_dir() / name, "the C cache entry", CACHE_ENV)


def _record_path(lib: Path) -> Path:
    return lib.with_name(lib.name + ".sha256")


def record_library(built: Path, lib: Path) -> None:
    """Record the size and SHA-256 of the freshly built ``built`` (about to be renamed onto
    ``lib``) beside ``lib``, atomically: what :func:`trusted_library` checks before a load."""
    got = file_digest(built)
    if got is None:  # a compiler ($CC) that exits 0 without writing its output
        raise CompilerError(f"the C compiler reported success but wrote no library {built}; "
                            "check $CC (it must build the -o file)")
    size, digest = got
    atomic_write(_record_path(lib), lambda f: json.dump(
        {"library": lib.name, "size": size, "sha256": digest}, f))


def trusted_library(lib: Path) -> bool:
    """Whether ``lib`` is the library passivearm built there: a regular file whose size and
    SHA-256 equal the record written when it was built. Checked before any load (a load runs
    the library's constructors), so a library without a record or changed since is never
    loaded; a present but untrusted one gets a notice (it is rebuilt over)."""
    now = file_digest(lib)
    if now is None:
        return False
    try:
        rec = json.loads(_record_path(lib).read_text())
        ok = (isinstance(rec, dict) and rec.get("library") == lib.name
              and (rec.get("size"), rec.get("sha256")) == now)
    except (OSError, ValueError):
        ok = False
    if not ok:
        from passivearm.kernels.cache import notice

        notice(f"{lib} does not match the record of its build (not built by passivearm, or "
               "changed since): not loaded, building it again")
    return ok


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
    text under :func:`cache_dir`; returns its path, a library whose hash equals the record of
    its build (:func:`trusted_library`; anything else under its name is built over, never
    loaded). :class:`CompilerError` if there is no compiler or it fails."""
    cc = compiler()
    if cc is None:
        raise CompilerError("no C compiler found (cc, gcc, clang or $CC): install one "
                            "(e.g. apt-get install gcc) to call the exported C from Python")
    directory = Path(directory)
    text = (directory / source).read_bytes()
    header = (directory / (Path(source).stem + ".h")).read_bytes()
    key = hashlib.sha256(text + header + cc.encode()).hexdigest()[:20]
    cache = entry_dir(key)
    lib = cache / (Path(source).stem + ".so")
    if trusted_library(lib):
        return lib
    from passivearm.kernels.cache import notice

    notice(f"building {Path(source).name} with {Path(cc).name} (once per source; cached in "
           f"{cache})")
    fd, tmp = tempfile.mkstemp(dir=cache, prefix=".build-", suffix=".so")
    os.close(fd)
    try:
        _run([cc, *STRICT_FLAGS, "-fPIC", "-shared", "-I", str(directory),
              str(directory / source), "-o", tmp, "-lm"], directory)
        record_library(Path(tmp), lib)
        os.replace(tmp, lib)
    finally:
        Path(tmp).unlink(missing_ok=True)
    return lib
