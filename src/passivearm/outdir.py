"""Output directories: the folder is the user's, passivearm replaces only what it proves it wrote.

A command that writes several files (``simulate``, ``goto``, ``reproduce``, ``export-c``,
``identify``, ``robustness``) writes them as one :class:`OutputSet`:

1. before any work, :func:`check_out_dir` checks the directory: not an existing file, a usable
   name (no NUL, not too long), creatable and writable (a probe file is written and removed);
   :class:`OutputSet` then refuses at once (one line) a name it will write that is held by a
   file passivearm cannot prove it wrote (``expect=``);
2. the files are written into a fresh staging directory ``DIR/.passivearm-stage-<pid>-*``
   (mode 0700), marked as this process's by a file inside it that names the directory, its
   device and inode and a random token;
3. :meth:`OutputSet.commit`, under an exclusive lock on ``DIR/.passivearm.lock`` (opened
   without following a link, a regular file or a refusal), proves which files of the
   directory are passivearm's, writes the pending manifest, removes the manifest
   ``DIR/.passivearm-manifest.json``, removes the previous set's files the new set does not
   hold, moves the new files in (the summary last) and writes the manifest last. A run
   interrupted at any point (SIGINT, SIGKILL, a full disk) leaves either the old complete set
   with its manifest, or no manifest: a directory without a manifest holds no complete run.
   Two runs into one directory commit one after the other, so the directory holds exactly one
   run's set.

What passivearm may replace or delete (docs/security.md): a regular file whose name, size,
SHA-256 and inode number its own manifest (or pending manifest) in that directory records,
still the same (:func:`fingerprint`).
Everything else stays: the user's files, a ``summary.json`` or ``manifest.json`` another tool
or an older passivearm wrote, a file of an earlier set the user has since edited (left alone
and named in a note on stderr), links, subdirectories, hidden ``*.part`` files, and staging
directories without this module's marker. A name of the new set held by such a file ends the
command with one line (:class:`OutputError`, CLI exit 2) before anything is changed. Names
read from a manifest are plain file names or are ignored; nothing read from a file is used as
a pattern.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import os
import secrets
import shutil
import stat
import sys
import tempfile
from collections.abc import Iterable
from pathlib import Path
from typing import TypeGuard

from passivearm._files import loads_json
from passivearm.errors import ConfigError

MANIFEST = ".passivearm-manifest.json"
PENDING = MANIFEST + ".pending"
LOCK = ".passivearm.lock"
STAGE_PREFIX = ".passivearm-stage-"
#: the marker file inside a staging directory (the proof that this module made it)
STAGE_MARK = ".passivearm-stage.json"
#: the ``format`` field of a manifest; a file under the manifest's name without it is foreign
FORMAT = "passivearm-output-manifest/2"


def atomic_write(path, write, mode: str = "w"):
    """Write a file through ``write(fileobj)`` into a temporary file, then rename it onto
    ``path``: an interrupted write never leaves a half-written file under the final name."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    # the pid in the name says which process writes it; only this write removes it (a part
    # file cannot prove who made it, so clean_stale below leaves the others)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.{os.getpid()}.",
                               suffix=".part")
    try:
        with os.fdopen(fd, mode) as f:
            write(f)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file normal permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class OutputError(ConfigError):
    """An output path that cannot be used: an existing file where a directory is needed, a
    directory that cannot be created or written, a full disk, a file of the user's where an
    output would go."""


def _describe(exc: OSError) -> str:
    if exc.errno == errno.ENOSPC:
        return "no space left on the device"
    return exc.strerror or str(exc)


def _note(line: str) -> None:
    try:
        print(f"passivearm: {line}", file=sys.stderr, flush=True)
    except (OSError, ValueError):  # a closed stderr: the note is not essential
        pass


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


# -- proofs of ownership -------------------------------------------------------------------
def plain_name(name) -> bool:
    """Whether ``name`` (read from a manifest) is a plain visible file name: a string, not
    empty, no ``/``, NUL or leading ``.``, at most 255 bytes. Anything else is ignored."""
    return (isinstance(name, str) and bool(name) and "/" not in name and "\0" not in name
            and not name.startswith(".") and len(name.encode("utf-8", "surrogateescape")) <= 255)


def file_digest(path) -> tuple[int, str] | None:
    """(size in bytes, SHA-256 hex) of the regular file ``path``, opened without following a
    link; None if it is absent, a link, a directory or anything but a regular file."""
    f = fingerprint(path)
    return None if f is None else f[:2]


def fingerprint(path) -> tuple[int, str, int] | None:
    """(size, SHA-256 hex, inode number) of the regular file ``path`` (:func:`file_digest`):
    what a manifest records of each file. The inode ties the record to the file passivearm
    moved in (a rename keeps it): a manifest copied from another folder, or written with the
    hashes of files it did not make, does not prove them passivearm's."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return None
    try:
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode):
            return None
        h = hashlib.sha256()
        while True:
            block = os.read(fd, 1 << 20)
            if not block:
                break
            h.update(block)
        return st.st_size, h.hexdigest(), st.st_ino
    except OSError:
        return None
    finally:
        os.close(fd)


def _is_count(v: object) -> TypeGuard[int]:
    """A manifest's size or inode: a non-negative int (not a bool)."""
    return isinstance(v, int) and not isinstance(v, bool) and v >= 0


def _read_json_nofollow(path: Path, limit: int = 4 << 20):
    """The JSON in ``path`` (a regular file, not a link); raises ValueError if it is not one,
    too large or not JSON; FileNotFoundError if absent."""
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except FileNotFoundError:
        raise
    except OSError as exc:
        raise ValueError(_describe(exc)) from None
    with os.fdopen(fd, "rb") as f:
        if not stat.S_ISREG(os.fstat(f.fileno()).st_mode):
            raise ValueError("not a regular file")
        data = f.read(limit + 1)
    if len(data) > limit:
        raise ValueError("too large")
    return loads_json(data, os.fspath(path), error=OutputError, limit=limit)  # depth-checked


def read_entries(out, name: str = MANIFEST) -> dict[str, tuple[int, str, int]] | None:
    """{file name: (size, sha256, inode)} of the manifest ``name`` in ``out``; None if there is
    none. :class:`OutputError` if a file under that name is not a passivearm manifest (a
    foreign file is never replaced). Entries that are not plain names or lack a size and a
    hash are dropped."""
    path = Path(out) / name
    try:
        data = _read_json_nofollow(path)
    except FileNotFoundError:
        return None
    except (ValueError, UnicodeDecodeError):
        data = None
    if not (isinstance(data, dict) and data.get("format") == FORMAT
            and isinstance(data.get("entries"), dict)):
        raise OutputError(f"{path} is not a manifest this passivearm wrote (an older "
                          "passivearm's, or another program's); move it away or choose "
                          "another directory")
    entries = {}
    for n, e in data["entries"].items():
        if not (plain_name(n) and isinstance(e, dict)):
            continue
        size, digest, ino = e.get("size"), e.get("sha256"), e.get("ino")
        if (_is_count(size) and _is_count(ino) and isinstance(digest, str)
                and len(digest) == 64):
            entries[n] = (size, digest.lower(), ino)
    return entries


def read_manifest(out) -> list[str] | None:
    """The file names of the last committed set in ``out`` (None if no manifest)."""
    entries = read_entries(out)
    return None if entries is None else sorted(entries)


class UnsafeDirectoryError(OutputError):
    """A cache or store folder that others could write into (passivearm loads compiled code
    and results from it): owned by another user, writable by group or others, or not a
    directory."""


def private_dir(path, what: str, env: str | None = None) -> Path:
    """``path`` as a directory only this user can write, before anything is read from it or
    written to it: created with mode 0700 if absent (its parents as usual); an existing one
    must be a directory owned by this user and not writable by group or others.
    :class:`UnsafeDirectoryError` (one line naming ``env``, the variable that moves it)
    otherwise."""
    path = Path(path)
    where = f"{what} {path}" + (f" (${env})" if env else "")
    fix = f"set {env} to a folder of yours" if env else "choose a folder of yours"
    _check_name(path, what)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    except OSError as exc:
        raise UnsafeDirectoryError(f"cannot create {where}: {_describe(exc)}; {fix}") from None
    try:
        st = os.stat(path)
    except OSError as exc:
        raise UnsafeDirectoryError(f"cannot use {where}: {_describe(exc)}; {fix}") from None
    if not stat.S_ISDIR(st.st_mode):
        raise UnsafeDirectoryError(f"{where} is not a directory; {fix}")
    if st.st_uid != os.getuid():
        raise UnsafeDirectoryError(f"{where} belongs to another user (uid {st.st_uid}); "
                                   f"passivearm uses only a folder of yours: {fix}")
    if st.st_mode & 0o022:
        raise UnsafeDirectoryError(
            f"{where} is writable by group or others (mode {stat.S_IMODE(st.st_mode):04o}); "
            f"passivearm uses it only if it is yours alone: chmod go-w it, or {fix}")
    return path


def _stage_mark(path: Path) -> dict:
    st = os.lstat(path)
    return {"name": path.name, "pid": os.getpid(), "dev": st.st_dev, "ino": st.st_ino,
            "token": secrets.token_hex(16)}


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def _own_stale_stage(p: Path) -> bool:
    """Whether ``p`` is a staging directory this module made (its marker names it, its
    device and inode) in a process that no longer runs, owned by this user."""
    try:
        st = os.lstat(p)
        if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid():
            return False
        mark = _read_json_nofollow(p / STAGE_MARK, limit=4096)
    except (OSError, ValueError, UnicodeDecodeError):
        return False
    if not isinstance(mark, dict):
        return False
    pid = mark.get("pid")
    return (mark.get("name") == p.name and mark.get("dev") == st.st_dev
            and mark.get("ino") == st.st_ino and isinstance(pid, int)
            and isinstance(mark.get("token"), str) and not _pid_alive(pid))


def clean_stale(out: Path) -> None:
    """Remove the staging directories of processes that no longer run, those this module
    made only (:func:`_own_stale_stage`). Hidden ``*.part`` files and any other entry stay:
    an interrupted :func:`atomic_write` is the only writer of a part
    file and it removes its own."""
    for p in Path(out).iterdir():
        if p.name.startswith(STAGE_PREFIX) and _own_stale_stage(p):
            shutil.rmtree(p, ignore_errors=True)  # never follows a link inside


def _open_lock(out: Path, label: str) -> int:
    path = out / LOCK
    try:
        fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC
                     | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            raise OutputError(f"{label} {out}: {LOCK} is a symbolic link (not passivearm's); "
                              "remove it or choose another directory") from None
        raise OutputError(f"{label} {out}: cannot open {LOCK} ({_describe(exc)})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputError(f"{label} {out}: {LOCK} is not a regular file (not passivearm's); "
                          "remove it or choose another directory")
    return fd


def check_outputs(out, names: Iterable[str], label: str = "--out") -> Path:
    """Check before any work that ``out`` can take a set writing ``names``
    (:class:`OutputSet` ``expect=``): :class:`OutputError` if one is held by a file passivearm
    did not write. Returns the directory (left as it was: removed again if it was created)."""
    with OutputSet(out, expect=names, label=label) as outs:
        return outs.out


class OutputSet:
    """Files written together into ``out`` (module doc).

    >>> with OutputSet("run-out", expect=["summary.json"]) as outs:
    ...     res.to_csv(outs.stage / "run.csv")
    ...     outs.commit(summary="summary.json")

    Parameters
    ----------
    out : the output directory (checked at once by :func:`check_out_dir`).
    expect : names the set will write, checked at once: :class:`OutputError` if one is held
        by a file passivearm cannot prove it wrote (the same check runs again at commit for
        every name).
    exclusive : refuse (at once and at commit) a directory that holds any visible entry
        passivearm cannot prove it wrote (``export-c``: the folder is the export).
    label : the option name in messages.

    ``notes`` lists, after :meth:`commit`, the one-line notes printed on stderr (files of the
    previous set left alone because they changed).
    """

    def __init__(self, out, *, expect: Iterable[str] = (), exclusive: bool = False,
                 label: str = "--out"):
        out = Path(out)
        _check_name(out, label)
        self.created = not os.path.lexists(out)
        self.out = check_out_dir(out, label)
        self.label = label
        self.exclusive = exclusive
        self.notes: list[str] = []
        self._stage: Path | None = None
        self.files: list[Path] = []
        try:
            self._refuse_foreign(self._proven(self._recorded()), list(expect))
        except BaseException:
            self._drop_created()
            raise
        try:
            self._stage = Path(tempfile.mkdtemp(dir=self.out,
                                               prefix=f"{STAGE_PREFIX}{os.getpid()}-"))
            mark = json.dumps(_stage_mark(self._stage))
            fd = os.open(self._stage / STAGE_MARK,
                         os.O_WRONLY | os.O_CREAT | os.O_EXCL | os.O_NOFOLLOW, 0o600)
            with os.fdopen(fd, "w") as f:
                f.write(mark)
        except OSError as exc:
            self.abort()
            raise OutputError(f"{label} {self.out}: cannot write there ({_describe(exc)})"
                              ) from None

    @property
    def stage(self) -> Path:
        """The staging directory the set's files are written into (until commit or abort)."""
        if self._stage is None:
            raise RuntimeError("this output set was already committed or aborted")
        return self._stage

    def __enter__(self) -> OutputSet:
        return self

    def __exit__(self, kind, value, tb):
        self.abort()
        return False

    def _drop_created(self) -> None:
        """Remove the output directory again if this set created it and it is empty."""
        if self.created:
            try:
                os.rmdir(self.out)  # only ever removes an empty directory
            except OSError:
                pass

    def abort(self) -> None:
        """Drop the staged files (the directory keeps its previous set)."""
        if self._stage is not None:
            shutil.rmtree(self._stage, ignore_errors=True)
            self._stage = None
            if not self.files:
                self._drop_created()

    # -- the proof ---------------------------------------------------------------------
    def _recorded(self) -> dict[str, list[tuple[int, str, int]]]:
        """{name: [(size, sha256, inode), ...]} the manifest and the pending manifest record."""
        rec: dict[str, list[tuple[int, str, int]]] = {}
        for name in (MANIFEST, PENDING):
            for n, e in (read_entries(self.out, name) or {}).items():
                rec.setdefault(n, []).append(e)
        return rec

    def _proven(self, recorded) -> dict[str, tuple[int, str, int]]:
        """The recorded files that are still what passivearm wrote; a note for each that
        changed."""
        proven = {}
        for n, entries in sorted(recorded.items()):
            now = fingerprint(self.out / n)
            if now is None:
                continue
            if now in entries:
                proven[n] = now
            else:
                line = (f"kept {self.out / n}: it is not the file passivearm recorded there "
                        "(changed since, or never passivearm's)")
                if line not in self.notes:
                    self.notes.append(line)
                    _note(line)
        return proven

    def _refuse_foreign(self, proven, names) -> None:
        foreign = [n for n in names if n not in proven and os.path.lexists(self.out / n)]
        if foreign:
            raise OutputError(
                f"{self.label} {self.out} holds {foreign[0]}, which passivearm did not write "
                "(or which changed since); move it away or choose another directory")
        if self.exclusive:
            other = sorted(p.name for p in self.out.iterdir()
                           if not p.name.startswith(".") and p.name not in proven)
            if other:
                shown = ", ".join(other[:5]) + (" ..." if len(other) > 5 else "")
                raise OutputError(f"output directory {self.out} exists and holds other files "
                                  f"({shown}); choose a new or empty directory")

    def commit(self, *, summary: str | None = None) -> list[Path]:
        """Move every staged file into the directory as one set (module doc); ``summary`` is
        moved last, just before the manifest. Returns the final paths. :class:`OutputError`
        (nothing changed) if a name of the set is held by a file passivearm did not write."""
        if self._stage is None:
            raise RuntimeError("this output set was already committed or aborted")
        names = sorted(p.name for p in self._stage.iterdir()  # outputs are never hidden
                       if plain_name(p.name) and p.is_file() and not p.is_symlink())
        if summary in names:
            names.remove(summary)
            names.append(summary)
        out = self.out
        lock = None
        try:
            lock = _open_lock(out, self.label)
            fcntl.flock(lock, fcntl.LOCK_EX)
            clean_stale(out)
            proven = self._proven(self._recorded())
            self._refuse_foreign(proven, names)
            new = {n: fingerprint(self._stage / n) for n in names}  # a rename keeps the inode
            self._write_manifest(out / PENDING, names, {**proven, **new})
            (out / MANIFEST).unlink(missing_ok=True)
            for n, entry in proven.items():
                # proven just now under the lock; checked once more right before
                if n not in new and fingerprint(out / n) == entry:
                    (out / n).unlink(missing_ok=True)
            for n in names:
                os.replace(self._stage / n, out / n)
            self._write_manifest(out / MANIFEST, names, new)
            (out / PENDING).unlink(missing_ok=True)
            self.files = [out / n for n in names]
        except OSError as exc:
            raise OutputError(f"{self.label} {out}: writing the outputs failed "
                              f"({_describe(exc)}); the directory holds no complete run"
                              ) from None
        finally:
            if lock is not None:
                fcntl.flock(lock, fcntl.LOCK_UN)
                os.close(lock)
            if not self.files:
                self.created = False  # a failed commit may have moved files in: keep the folder
            self.abort()
        return self.files

    @staticmethod
    def _write_manifest(path: Path, names: list[str], entries: dict) -> None:
        """The manifest, atomically: a fresh temporary file (O_EXCL, never through a link),
        flushed to disk, renamed onto ``path``."""
        data = {"format": FORMAT, "files": names,
                "entries": {n: {"size": s, "sha256": h, "ino": i} for n, (s, h, i) in sorted(
                    entries.items())}, "pid": os.getpid()}
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f"{path.name}.", suffix=".tmp")
        try:
            with os.fdopen(fd, "w") as f:
                json.dump(data, f, indent=1)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise


__all__ = ["FORMAT", "MANIFEST", "OutputError", "OutputSet", "atomic_write", "check_out_dir",
           "check_out_file", "check_outputs", "clean_stale", "file_digest", "fingerprint",
           "plain_name",
           "private_dir", "read_entries", "read_manifest", "UnsafeDirectoryError"]
