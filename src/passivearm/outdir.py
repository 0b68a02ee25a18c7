"""Output directories whose files always belong together.

A command that writes several files (``simulate``, ``goto``, ``reproduce``) writes them as one
:class:`OutputSet`:

1. before any work, :func:`check_out_dir` checks the directory: not an existing file, a usable
   name (no NUL, not too long), creatable and writable (a probe file is written and removed);
2. the files are written into a fresh staging directory ``DIR/.passivearm-stage-<pid>-*``;
3. :meth:`OutputSet.commit`, under an exclusive lock on ``DIR/.passivearm.lock``, removes the
   manifest ``DIR/.passivearm-manifest.json`` first, then the files of the previous set, moves
   the new files in (the summary last) and writes the manifest last. A run interrupted at any
   point (SIGINT, SIGKILL, a full disk) leaves either the old complete set with its manifest,
   or no manifest: a directory without a manifest holds no complete run. Two runs into one
   directory commit one after the other, so the directory holds exactly one run's set.
4. at each commit the stale staging directories and ``.NAME.*.part`` files of processes that
   no longer run are removed.

Only files the previous set listed are removed; other files in the directory are left alone.
A directory written before manifests existed is cleaned by the names its ``summary.json``
lists (``previous`` callback).
"""

from __future__ import annotations

import errno
import fcntl
import json
import os
import shutil
import tempfile
from collections.abc import Callable, Iterable
from pathlib import Path

from passivearm._files import read_json
from passivearm.errors import ConfigError

MANIFEST = ".passivearm-manifest.json"
LOCK = ".passivearm.lock"
STAGE_PREFIX = ".passivearm-stage-"


class OutputError(ConfigError):
    """An output path that cannot be used: an existing file where a directory is needed, a
    directory that cannot be created or written, a full disk."""


def _describe(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    return exc.strerror or str(exc)


def _check_name(path: Path, label: str) -> None:
    text = os.fspath(path)
    if "\0" in text:
        raise OutputError(f"{label} {text!r} contains a NUL character; choose another name")
    for part in path.parts:
        if len(part.encode("utf-8", "surrogateescape")) > 255:
            raise OutputError(f"{label}: the name {part[:40]}... is longer than 255 bytes; "
                              "choose a shorter one")


def check_out_dir(path, label: str = "--out") -> Path:
    """``path`` as a directory that exists and can be written (created if needed), checked
    before any work: :class:`OutputError` (one line) if it is a file, cannot be created or
    written, or the disk is full."""
    path = Path(path)
    _check_name(path, label)
    if path.exists() and not path.is_dir():
        raise OutputError(f"{label} {path} exists and is not a directory; choose a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(dir=path, prefix=".passivearm-probe-")
        try:
            os.write(fd, b"passivearm write probe\n")
            os.fsync(fd)
        finally:
            os.close(fd)
            os.unlink(probe)
    except OSError as exc:
        raise OutputError(f"{label} {path}: cannot write there ({_describe(exc)}); choose "
                          "another directory") from None
    return path


def check_out_file(path, label: str = "--out") -> Path:
    """``path`` as a file that can be written (its directory created and probed), checked
    before any work; :class:`OutputError` if it is a directory or cannot be written."""
    path = Path(path)
    _check_name(path, label)
    if path.is_dir():
        raise OutputError(f"{label} {path} is a directory; give a file name")
    check_out_dir(path.parent if str(path.parent) else Path("."), label)
    return path


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _owner_pid(name: str, prefix: str) -> int | None:
    rest = name[len(prefix):]
    head = rest.split("-", 1)[0].split(".", 1)[0]
    return int(head) if head.isdigit() else None


def clean_stale(out: Path) -> None:
    """Remove staging directories and ``.NAME.<pid>.*.part`` files (see
    :func:`passivearm.sim.result.atomic_write`) whose process no longer runs."""
    for p in out.iterdir():
        name = p.name
        if name.startswith(STAGE_PREFIX) and p.is_dir():
            pid = _owner_pid(name, STAGE_PREFIX)
            if pid is None or not _pid_alive(pid):
                shutil.rmtree(p, ignore_errors=True)
        elif name.startswith(".") and name.endswith(".part") and p.is_file():
            # .NAME.<pid>.<random>.part; older files without a pid are removed too
            fields = name[1:-5].split(".")
            pid = int(fields[-2]) if len(fields) >= 3 and fields[-2].isdigit() else None
            if pid is None or not _pid_alive(pid):
                p.unlink(missing_ok=True)


def read_manifest(out) -> list[str] | None:
    """The file names of the last committed set in ``out`` (None if no manifest)."""
    for name in (MANIFEST, MANIFEST + ".pending"):
        p = Path(out) / name
        try:
            data = read_json(p, "output manifest")
            return [str(f) for f in data.get("files", [])]
        except (OSError, ValueError, AttributeError):
            continue
    return None


class OutputSet:
    """Files written together into ``out`` (module doc).

    >>> with OutputSet("run-out") as outs:
    ...     res.to_csv(outs.stage / "run.csv")
    ...     outs.commit(summary="summary.json")

    Parameters
    ----------
    out : the output directory (checked at once by :func:`check_out_dir`).
    previous : ``f(out) -> names`` of files of an earlier run when there is no manifest
        (a directory written before manifests); default none.
    label : the option name in messages.
    """

    def __init__(self, out, *, previous: Callable[[Path], Iterable[str]] | None = None,
                 label: str = "--out"):
        self.out = check_out_dir(out, label)
        self.label = label
        self._previous = previous
        try:
            self.stage = Path(tempfile.mkdtemp(dir=self.out,
                                               prefix=f"{STAGE_PREFIX}{os.getpid()}-"))
        except OSError as exc:
            raise OutputError(f"{label} {self.out}: cannot write there ({_describe(exc)})"
                              ) from None
        self.files: list[Path] = []

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, kind, value, tb):
        self.abort()
        return False

    def abort(self) -> None:
        """Drop the staged files (the directory keeps its previous set)."""
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
            self.stage = None

    def commit(self, *, summary: str | None = None) -> list[Path]:
        """Move every staged file into the directory as one set (module doc); ``summary`` is
        moved last, just before the manifest. Returns the final paths."""
        if self.stage is None:
            raise RuntimeError("this output set was already committed or aborted")
        names = sorted(p.name for p in self.stage.iterdir() if p.is_file())
        if summary in names:
            names.remove(summary)
            names.append(summary)
        out = self.out
        lock = open(out / LOCK, "a")  # noqa: SIM115 (held until the end of the commit)
        try:
            fcntl.flock(lock, fcntl.LOCK_EX)
            clean_stale(out)
            old = read_manifest(out)
            if old is None and self._previous is not None:
                try:
                    old = list(self._previous(out))
                except (OSError, ValueError, KeyError, TypeError, AttributeError):
                    old = []
            old = [n for n in (old or []) if n and "/" not in n and not n.startswith(".")]
            pending = out / (MANIFEST + ".pending")
            self._write_json(pending, sorted(set(old) | set(names)))
            (out / MANIFEST).unlink(missing_ok=True)
            if summary is not None:
                (out / summary).unlink(missing_ok=True)
            for n in old:
                if n not in names:
                    (out / n).unlink(missing_ok=True)
            for n in names:
                os.replace(self.stage / n, out / n)
            self._write_json(out / MANIFEST, names)
            pending.unlink(missing_ok=True)
        except OSError as exc:
            raise OutputError(f"{self.label} {out}: writing the outputs failed "
                              f"({_describe(exc)}); the directory holds no complete run"
                              ) from None
        finally:
            fcntl.flock(lock, fcntl.LOCK_UN)
            lock.close()
            self.abort()
        self.files = [out / n for n in names]
        return self.files

    @staticmethod
    def _write_json(path: Path, names: list[str]) -> None:
        tmp = path.with_name(path.name + f".{os.getpid()}.tmp")
        with open(tmp, "w") as f:
            json.dump({"files": names, "pid": os.getpid()}, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)


__all__ = ["MANIFEST", "OutputError", "OutputSet", "check_out_dir", "check_out_file",
           "clean_stale", "read_manifest"]
