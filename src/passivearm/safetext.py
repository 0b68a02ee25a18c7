"""One rule for text that reaches code (docs/security.md): names are checked where they are
read, and written into any other language only through the escaping function made for it.

Every name passivearm reads from a file or a caller (joint, link, frame, body, site,
coordinate, scenario, experiment, arm) passes :func:`check_name` where it is read (the
parameter table, the scenario, the URDF and MJCF loaders, run files, CSV tables), which
refuses, in one line naming the character, the name and its source:

- control and format characters (NUL, tab, newline, carriage return, U+2028/U+2029, the
  bidirectional overrides) and any whitespace but the plain space;
- the backslash, the double and single quotes and the backtick, ``<`` and ``>``;
- the C comment delimiters ``/*`` and ``*/``.

What real robot files use stays accepted: letters and digits of any script, ``_ . - / :``,
spaces, ``$ { } ( ) [ ] + , # @ = & % ! ?`` (every URDF and MJCF of example-robot-data and of
``passivearm/data/models`` passes, tests/test_safetext.py). A name that passed is still
never pasted raw into another language; each target has its own function:

========================  ================================================================
target                    function
========================  ================================================================
C block comment           :func:`c_comment` (ASCII only; ``*/``, ``/*``, ``??``, ``\\`` broken)
C string literal          :func:`c_string` (``"..."`` with octal escapes of every other byte)
Python string literal     :func:`py_string` (``ascii()`` of the text: a literal, ASCII only)
HTML text or attribute    :func:`html_text`
JSON inside ``<script>``  :func:`script_json` (``<``, ``>``, ``&``, U+2028/2029 escaped)
CSV row                   :func:`csv_row` / :func:`read_csv_row` (RFC 4180 quoting; a text
                          cell that starts with ``= + - @``, tab, CR or ``'`` gets a ``'``
                          prefix, removed again by :func:`csv_text`; numbers stay numbers)
file name                 :func:`file_name` (``[A-Za-z0-9._-]``, no leading dot)
Markdown table cell       :func:`markdown_cell`
========================  ================================================================

This module sits outside the layers (like ``_checks`` and ``outdir``): it imports only
:mod:`passivearm.errors` and the standard library, so every layer may use it.
"""

from __future__ import annotations

import csv
import html
import io
import json
import math
import numbers
import re
import unicodedata
from collections.abc import Iterable

from passivearm.errors import UnsafeNameError

#: characters a name may not hold (besides control/format characters and non-space
#: whitespace)
FORBIDDEN = frozenset('\\"\'`<>')
#: two-character sequences a name may not hold (they open or close a C comment)
FORBIDDEN_PAIRS = ("/*", "*/")
#: the Unicode categories refused: control, format, surrogate, private use, unassigned, line
#: and paragraph separators
_BAD_CATEGORIES = frozenset(("Cc", "Cf", "Cs", "Co", "Cn", "Zl", "Zp"))

RULE = ("names may hold letters, digits, spaces and punctuation such as _ . - / : but no "
        "control characters, quotes, backslashes, '<', '>', '/*' or '*/'")


def _describe(c: str) -> str:
    """``U+000A LINE FEED`` (the code point and its Unicode name, where it has one)."""
    label = unicodedata.name(c, "")
    if not label and unicodedata.category(c) == "Cc":
        label = {"\0": "NUL", "\t": "TAB", "\n": "LINE FEED", "\r": "CARRIAGE RETURN"}.get(
            c, "control character")
    return f"U+{ord(c):04X}" + (f" {label}" if label else "")


def name_problem(name) -> str | None:
    """Why ``name`` breaks the rule (module doc), or None if it does not."""
    if not isinstance(name, str):
        return f"is a {type(name).__name__}, not text"
    for k, c in enumerate(name):
        if c in FORBIDDEN or unicodedata.category(c) in _BAD_CATEGORIES or (
                c.isspace() and c != " "):
            return f"holds {_describe(c)} at position {k}"
    for pair in FORBIDDEN_PAIRS:
        k = name.find(pair)
        if k >= 0:
            return f"holds {pair!r} at position {k}"
    return None


def check_name(name, what: str = "name", source: str = "the input") -> str:
    """``name`` itself if it follows the rule (module doc), else :class:`UnsafeNameError`
    in one line: ``<source>: <what> <name> holds U+000A LINE FEED at position 3; ...``."""
    why = name_problem(name)
    if why is not None:
        shown = ascii(name) if isinstance(name, str) else repr(name)
        if len(shown) > 80:
            shown = shown[:77] + "..."
        raise UnsafeNameError(f"{source}: {what} {shown} {why}; {RULE}: rename it")
    return name


def check_names(names: Iterable, what: str = "name", source: str = "the input") -> tuple:
    """:func:`check_name` on each of ``names`` (None entries, unnamed elements, skipped);
    returns them as a tuple."""
    names = tuple(names)
    for nm in names:
        if nm is not None:
            check_name(nm, what, source)
    return names


# -- C -------------------------------------------------------------------------------------

def _plain(text) -> str:
    """``text`` as a plain ``str`` (a subclass's ``__str__``/``__repr__`` never runs)."""
    return str.__str__(text) if isinstance(text, str) else str(text)


def c_comment(text) -> str:
    """``text`` safe inside a C block comment: printable ASCII kept, every other character
    (newline, backslash, non-ASCII) written ``<U+XXXX>``, and the second character of
    ``*/``, ``/*`` and ``??`` (a trigraph) written that way too, so the comment can neither
    end, nest, splice lines (backslash-newline, ``??/``) nor hold a byte the compiler
    reads as anything but comment text."""
    out: list[str] = []
    prev = ""
    for c in _plain(text):
        if c == "\\" or not (" " <= c <= "~") or (prev, c) in (("*", "/"), ("/", "*"),
                                                               ("?", "?")):
            out.append(f"<U+{ord(c):04X}>")
            prev = ">"
        else:
            out.append(c)
            prev = c
    return "".join(out)


def c_string(text) -> str:
    """A C99 string literal (with its quotes) holding ``text`` as UTF-8: printable ASCII
    but ``"``, ``\\`` and ``?`` kept, every other byte a three-digit octal escape (so no
    escape runs into the next character and no trigraph forms)."""
    out = ['"']
    for b in _plain(text).encode("utf-8", "surrogatepass"):
        c = chr(b)
        if " " <= c <= "~" and c not in '"\\?':
            out.append(c)
        else:
            out.append(f"\\{b:03o}")
    out.append('"')
    return "".join(out)


# -- Python --------------------------------------------------------------------------------

def py_string(text) -> str:
    """A Python string literal (with its quotes) that evaluates to ``text``: ``ascii()`` of
    it, so the literal is ASCII, on one line, and closes where it should whatever the text
    holds (``\"\"\"``, quotes, backslashes, newlines). Write a generated module's docstring as
    ``py_string(doc)`` on its first line, never inside a hand-written triple quote."""
    return ascii(_plain(text))


# -- HTML and JavaScript -------------------------------------------------------------------

def html_text(text) -> str:
    """``text`` for HTML text or a quoted attribute value (``& < > " '`` as entities)."""
    return html.escape(_plain(text), quote=True)


def script_json(obj, **kwargs) -> str:
    """JSON of ``obj`` to place inside ``<script>...</script>``: ``<``, ``>``, ``&`` and
    U+2028/U+2029 written as ``\\uXXXX`` escapes (inside JSON strings, the only place they
    can be), so no ``</script>``, ``<!--`` or line separator ends or changes the script.
    ``kwargs`` go to :func:`json.dumps` (default compact, NaN refused)."""
    kwargs.setdefault("separators", (",", ":"))
    kwargs.setdefault("allow_nan", False)
    text = json.dumps(obj, **kwargs)
    for c, esc in (("<", "\\u003c"), (">", "\\u003e"), ("&", "\\u0026"),
                   ("\u2028", "\\u2028"), ("\u2029", "\\u2029")):
        text = text.replace(c, esc)
    return text


# -- CSV -----------------------------------------------------------------------------------

#: the first characters that make a spreadsheet read a text cell as a formula (and ``'``,
#: the prefix itself, so that the prefix is always removed again)
FORMULA_START = ("=", "+", "-", "@", "\t", "\r", "'")


def csv_cell(value) -> str:
    """One CSV cell: a number (int, float, numpy scalar; not bool) as its shortest exact
    text (``nan``, ``inf`` as such), anything else as text with a ``'`` prefix where it
    starts with one of :data:`FORMULA_START` (a spreadsheet then shows it as text, never
    runs it); text that is a number as written (``"-1.5"``) stays as it is. :func:`csv_row`
    adds the RFC 4180 quoting."""
    if isinstance(value, numbers.Real) and not isinstance(value, bool):
        v = float(value)
        if isinstance(value, numbers.Integral):
            return str(int(value))
        return repr(v) if math.isfinite(v) else str(v)
    text = _plain(value)
    if text.startswith(FORMULA_START) and not _is_number(text):
        return "'" + text
    return text


def _is_number(text: str) -> bool:
    """Whether ``text`` is a number as written (``-1.5``, ``1e-05``, ``-inf``): such a cell
    stays as it is (a spreadsheet reads a number, never a formula)."""
    if text != text.strip():
        return False
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_row(values: Iterable) -> str:
    """One CSV record (with its ``\\n``): each value through :func:`csv_cell`, quoted per
    RFC 4180 where it holds a comma, a quote or a line break (``""`` for a quote), so a
    cell's commas and newlines stay inside it; :func:`read_csv_row` reads it back."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([csv_cell(v) for v in values])
    return buf.getvalue()


def csv_text(cell: str) -> str:
    """The text :func:`csv_cell` wrote as ``cell`` (its ``'`` prefix removed)."""
    return cell[1:] if cell.startswith("'") else cell


def read_csv_row(f) -> list[str] | None:
    """The next record of the open text file ``f`` (a quoted cell may span lines), its text
    cells through :func:`csv_text`; None at the end of the file. ``f`` is left at the start
    of the next record (read line by line, no read-ahead)."""
    lines: list[str] = []
    while True:
        line = f.readline()
        if not line:
            if not lines:
                return None
            break
        lines.append(line)
        # a record ends at a line break outside quotes: an even number of quotes so far
        if "".join(lines).count('"') % 2 == 0:
            break
    row = next(csv.reader(io.StringIO("".join(lines))), [])
    return [csv_text(c) for c in row]


# -- file names and Markdown ---------------------------------------------------------------

_FILE_BAD = re.compile(r"[^A-Za-z0-9._-]")


def file_name(text, max_length: int = 100) -> str:
    """``text`` as one file-name component: every character outside ``A-Z a-z 0-9 . _ -``
    (``/``, ``\\``, spaces, NUL, non-ASCII) becomes ``_``, a leading ``.`` becomes ``_`` (no
    hidden file, no ``..``), at most ``max_length`` characters, never empty."""
    name = _FILE_BAD.sub("_", _plain(text))[:max_length]
    if name.startswith("."):
        name = "_" + name[1:]
    return name or "_"


_MD_TAG = re.compile(r"<(?=[A-Za-z/!?])")


def markdown_cell(text) -> str:
    """``text`` for a Markdown table cell: every ``<`` that could open raw HTML (a tag, a
    comment, a declaration: ``<`` before a letter, ``/``, ``!`` or ``?``) as ``&lt;``, every
    ``&`` as ``&amp;``, ``\\`` and ``|`` backslash-escaped and line breaks as spaces, so
    that the cell stays one cell of one row and renders as the text itself (``|mu| <= 1``
    stays readable)."""
    out = _plain(text).replace("\\", "\\\\").replace("&", "&amp;")
    out = _MD_TAG.sub("&lt;", out).replace("|", "\\|")
    return re.sub(r"[\r\n\u2028\u2029]", " ", out)


__all__ = ["FORBIDDEN", "FORBIDDEN_PAIRS", "FORMULA_START", "RULE", "c_comment", "c_string",
           "check_name", "check_names", "csv_cell", "csv_row", "csv_text", "file_name",
           "html_text", "markdown_cell", "name_problem", "py_string", "read_csv_row",
           "script_json"]
