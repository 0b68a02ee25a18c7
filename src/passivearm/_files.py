"""Bounded reads of the files a user names: the readers of passivearm open their files here.

    open_regular(path, what, limit)  ->  binary file, checked: a regular file of <= limit bytes
    read_bytes / read_text            the whole file (read_text: UTF-8, a byte-order mark dropped)
    loads_json / loads_toml           parsed after check_depth: nesting <= MAX_DEPTH levels
    open_npz(path, what, limit)       an NPZ (zip) whose members hold <= limit bytes unpacked

Only regular files are read: a directory, a device (``/dev/zero``, a terminal), a FIFO or a
socket is refused from its ``stat`` before it is opened, and the file is opened non-blocking
and checked again through its descriptor (a FIFO put in its place between the two cannot
block the open). The size is checked before a byte is read and again while reading (a file
that grows stops at ``limit + 1`` bytes), so a hostile file costs at most ``limit`` bytes of
memory. JSON and TOML are scanned for their nesting depth before they are parsed (the
standard parsers recurse: a file nested 10^5 deep ended in ``RecursionError``).

The limits (``LIMITS``, bytes) are per kind of file, each far above what passivearm writes or a
user writes by hand and far below what would exhaust memory; docs/security.md lists them. Each
refusal is the caller's exception class (``error``, default
:class:`~passivearm.errors.ConfigError`) with one line naming the file, what is wrong and the
bound. This module imports nothing of passivearm but :mod:`passivearm.errors` (it sits outside
the layers, docs/design.md).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tomllib
import zipfile
from collections.abc import Iterator
from typing import BinaryIO

from passivearm.errors import ConfigError, PassiveArmError

KiB, MiB, GiB, TiB = 2**10, 2**20, 2**30, 2**40

#: bytes per kind of file (docs/security.md): the most passivearm reads of one
LIMITS = {
    "scenario": 1 * MiB,       # a scenario TOML (hand-written: a few kB)
    "arm": 4 * MiB,            # an arm file's TOML (a planar table: ~100 bytes a joint)
    "model": 64 * MiB,         # a URDF or MJCF file (meshes are separate files)
    "reference": 256 * MiB,    # a reference CSV (~40 min at 1 kHz of 6 coordinates)
    "data": 2 * GiB,           # a run CSV, an identification record (runs are budgeted 1 GiB)
    "npz": 2 * GiB,            # an NPZ's members, unpacked (the same budget)
    "json": 64 * MiB,          # one JSON text (a run's header: it holds the arm's URDF text)
    "manifest": 16 * MiB,      # a summary or manifest JSON written by passivearm
}

#: the deepest nesting of lists, tables or objects in a JSON or TOML text (passivearm's own
#: files nest 10 levels at most: an advice file's skeleton; runs and summaries 5)
MAX_DEPTH = 100

#: the most members an NPZ may have (a robustness chunk or a batch has tens)
MAX_MEMBERS = 100_000


def _show(path) -> str:
    text = os.fspath(path) if isinstance(path, (str, bytes, os.PathLike)) else repr(path)
    if isinstance(text, bytes):
        text = text.decode("utf-8", "backslashreplace")
    text = text.encode("unicode_escape").decode("ascii") if not text.isprintable() else text
    return text if len(text) <= 100 else text[:97] + "..."


def size_text(n: float) -> str:
    """``n`` bytes in the unit that reads best: '512 bytes', '1 MiB', '2.5 GiB'."""
    for unit, size in (("TiB", TiB), ("GiB", GiB), ("MiB", MiB), ("KiB", KiB)):
        if n >= size:
            return f"{n / size:.4g} {unit}"
    return f"{int(n)} bytes"


def _kind(mode: int) -> str:
    if stat.S_ISCHR(mode):
        return "a character device"
    if stat.S_ISBLK(mode):
        return "a block device"
    if stat.S_ISFIFO(mode):
        return "a FIFO (named pipe)"
    if stat.S_ISSOCK(mode):
        return "a socket"
    return "not a regular file"


def _limit(limit) -> int:
    return LIMITS[limit] if isinstance(limit, str) else int(limit)


def open_regular(path, what: str, limit, *, error: type[PassiveArmError] = ConfigError
                 ) -> BinaryIO:
    """``path`` opened for binary reading, checked to be a regular file of at most ``limit``
    bytes (a key of :data:`LIMITS` or a number); ``error`` (one line naming ``what``, e.g.
    "reference CSV") for a missing file, a directory, a device, a FIFO, a socket, a name the
    system refuses (NUL) or a larger file. Never blocks."""
    shown = _show(path)
    try:
        name = os.fspath(path)
    except TypeError:
        raise error(f"{what} {shown} must be a file path") from None
    if "\0" in (name if isinstance(name, str) else name.decode("latin-1")):
        raise error(f"{what} name {shown} contains a NUL character; give a file name")
    try:
        st = os.stat(name)
    except FileNotFoundError:
        raise error(f"{what} {shown} does not exist") from None
    except (OSError, ValueError) as e:
        raise error(f"cannot read {what} {shown}: {getattr(e, 'strerror', None) or e}"
                    ) from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} {shown} is a directory; give the file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {shown} is {_kind(st.st_mode)}; passivearm reads only regular "
                    "files")
    _check_size(st.st_size, shown, what, limit, error)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) \
        | getattr(os, "O_CLOEXEC", 0) | getattr(os, "O_BINARY", 0)
    try:
        fd = os.open(name, flags)
    except OSError as e:
        raise error(f"cannot read {what} {shown}: {e.strerror or e}") from None
    try:
        st = os.fstat(fd)  # what was opened, not what was named a moment ago
        if not stat.S_ISREG(st.st_mode):
            raise error(f"{what} {shown} is {_kind(st.st_mode)}; passivearm reads only "
                        "regular files")
        _check_size(st.st_size, shown, what, limit, error)
        return os.fdopen(fd, "rb")
    except BaseException:
        os.close(fd)
        raise


def _check_size(size: int, shown: str, what: str, limit, error) -> None:
    cap = _limit(limit)
    if size > cap:
        raise error(f"{what} {shown} holds {size_text(size)}; passivearm reads at most "
                    f"{size_text(cap)} of a {what}: split or thin it")


def read_bytes(path, what: str, limit, *, error: type[PassiveArmError] = ConfigError) -> bytes:
    """The content of the regular file ``path`` (:func:`open_regular`), at most ``limit``
    bytes: ``error`` if it grew beyond while being read."""
    cap = _limit(limit)
    with open_regular(path, what, cap, error=error) as f:
        try:
            data = f.read(cap + 1)
        except OSError as e:
            raise error(f"cannot read {what} {_show(path)}: {e.strerror or e}") from None
    if len(data) > cap:
        raise error(f"{what} {_show(path)} grew beyond {size_text(cap)} while being read; "
                    "passivearm reads at most that")
    return data


def decode(data: bytes, what: str, *, error: type[PassiveArmError] = ConfigError) -> str:
    """``data`` as UTF-8 text (a byte-order mark dropped); ``error`` naming the first byte
    that is not UTF-8."""
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise error(f"{what} is not UTF-8 text (byte {e.start} is 0x{data[e.start]:02x}); "
                    "save it as UTF-8") from None


def read_text(path, what: str, limit, *, error: type[PassiveArmError] = ConfigError) -> str:
    """:func:`read_bytes` decoded by :func:`decode`."""
    return decode(read_bytes(path, what, limit, error=error), f"{what} {_show(path)}",
                  error=error)


# what the depth scan skips (strings, comments) or counts (brackets; in TOML also the parts
# of a dotted key, each a level of tables); a bracket inside a string or a comment is no
# nesting
_JSON_TOKENS = re.compile(r'"(?:[^"\\]|\\.)*"?|[\[\]{}]', re.S)
_TOML_TOKENS = re.compile(r"'''[\s\S]*?(?:'''|\Z)|\"\"\"(?:[^\\]|\\[\s\S])*?(?:\"\"\"|\Z)"
                          r"|\"(?:[^\"\\\n]|\\.)*\"?|'[^'\n]*'?|#[^\n]*|[\[\]{}.]|[^\s\[\]{}.\"'#]+")
_OPEN, _CLOSE = frozenset("[{"), frozenset("]}")


def check_depth(text: str, what: str, syntax: str = "json", limit: int = MAX_DEPTH, *,
                error: type[PassiveArmError] = ConfigError) -> int:
    """The deepest nesting in the JSON or TOML ``text``: brackets (``[``, ``{``) outside
    strings and comments, and in TOML the parts of a dotted key (``a.b.c`` nests three
    tables); ``error`` if it exceeds ``limit``. Linear in the text."""
    toml = syntax == "toml"
    depth = deepest = chain = 0
    after_dot = False
    for m in (_TOML_TOKENS if toml else _JSON_TOKENS).finditer(text):
        c = m.group()
        if c in _OPEN:
            depth += 1
            level = depth
        elif c in _CLOSE:
            depth = max(depth - 1, 0)
            after_dot = False
            continue
        elif not toml:
            continue
        elif c == ".":
            after_dot = True
            continue
        elif c[0] == "#":
            continue
        else:  # a bare word or a string: a key part, or a value
            chain = chain + 1 if after_dot else 1
            after_dot = False
            level = depth + chain
        if level > deepest:
            deepest = level
            if level > limit:
                raise error(f"{what} nests lists or tables deeper than {limit} levels (at "
                            f"character {m.start()}); passivearm reads at most {limit}")
    return deepest


def loads_json(text, what: str, *, error: type[PassiveArmError] = ConfigError,
               limit=None):
    """The JSON ``text`` (str or bytes) parsed, after :func:`check_depth` and a size check
    (``limit``, default ``LIMITS["json"]``); ``error`` (one line) if it is malformed."""
    cap = _limit(limit if limit is not None else "json")
    if len(text) > cap:
        raise error(f"{what} holds {size_text(len(text))} of JSON; passivearm reads at most "
                    f"{size_text(cap)}")
    if isinstance(text, (bytes, bytearray)):
        text = decode(bytes(text), what, error=error)
    if not isinstance(text, str):
        raise error(f"{what} holds a {type(text).__name__} where JSON text belongs")
    check_depth(text, what, "json", error=error)
    try:
        return json.loads(text)
    except (ValueError, RecursionError) as e:
        why = " ".join(str(e).split())[:120]
        raise error(f"{what} is not valid JSON ({why})") from None


def loads_toml(text: str, what: str, *, error: type[PassiveArmError] = ConfigError) -> dict:
    """The TOML ``text`` parsed, after :func:`check_depth`; ``error`` (one line) if it is
    malformed."""
    check_depth(text, what, "toml", error=error)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise error(f"{what}: not valid TOML: {' '.join(str(e).split())}") from None
    except RecursionError:
        raise error(f"{what}: nested too deeply to read (more than {MAX_DEPTH} levels)"
                    ) from None


def read_json(path, what: str, limit="manifest", *,
              error: type[PassiveArmError] = ConfigError):
    """The JSON file ``path`` parsed (:func:`read_bytes`, :func:`loads_json`)."""
    data = read_bytes(path, what, limit, error=error)
    return loads_json(data, f"{what} {_show(path)}", error=error, limit=len(data))


def read_toml(path, what: str, limit="scenario", *,
              error: type[PassiveArmError] = ConfigError) -> dict:
    """The TOML file ``path`` parsed (:func:`read_text`, :func:`loads_toml`)."""
    return loads_toml(read_text(path, what, limit, error=error), f"{what} {_show(path)}",
                      error=error)


def open_npz(path, what: str, limit="npz", *, error: type[PassiveArmError] = ConfigError
             ) -> BinaryIO:
    """The NPZ ``path`` opened (:func:`open_regular`), checked before any member is
    unpacked: a zip archive of at most :data:`MAX_MEMBERS` members holding at most ``limit``
    bytes unpacked (a small file that inflates to terabytes is refused here): ``error``
    otherwise, :class:`zipfile.BadZipFile` for a file that is no zip archive. Hand the file
    to ``numpy.load(f, allow_pickle=False)``."""
    cap = _limit(limit)
    f = open_regular(path, what, cap, error=error)
    try:
        with zipfile.ZipFile(f) as z:  # a file that is no zip: BadZipFile, the caller's
            infos = z.infolist()       # message ("not a complete ... file; write it again")
        if len(infos) > MAX_MEMBERS:
            raise error(f"{what} {_show(path)} has {len(infos)} members; passivearm reads "
                        f"at most {MAX_MEMBERS}")
        total = sum(i.file_size for i in infos)
        if total > cap:
            raise error(f"{what} {_show(path)} unpacks to {size_text(total)}; passivearm "
                        f"reads at most {size_text(cap)} of a {what}")
        f.seek(0)
        return f
    except BaseException:
        f.close()
        raise


__all__ = ["LIMITS", "MAX_DEPTH", "MAX_MEMBERS", "check_depth", "decode", "loads_json",
           "loads_toml", "open_npz", "open_regular", "read_bytes", "read_json", "read_text",
           "read_toml", "size_text"]


@contextlib.contextmanager
def malformed(what: str, fix: str, *, width: int = 120, kind: bool = False) -> Iterator[None]:
    """Inside the block, a ValueError, KeyError, TypeError, AttributeError or IndexError that
    reading a file's contents raised becomes one :class:`ConfigError` line, ``"{what} ({why});
    {fix}"`` (``why`` the error's text cut to ``width``, led by its type when ``kind``); a
    ConfigError passes as it is."""
    try:
        yield
    except ConfigError:
        raise
    except (ValueError, KeyError, TypeError, AttributeError, IndexError) as e:
        why = " ".join(str(e).split())[:width] or type(e).__name__
        if kind:
            why = f"{type(e).__name__}: {why}"
        raise ConfigError(f"{what} ({why}); {fix}") from None
