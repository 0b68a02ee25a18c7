"""The one grammar of list options on the ``passivearm`` command line.

A list is space-separated values after its flag (``--passive j2 j5``, ``--q0 0.2 -0.6
1.4``), everywhere. The older comma-separated form (``--passive j2,j5``) is still read, with
one line on stderr saying so (:func:`deprecated_commas`). Every subcommand declares its list
options with :func:`add_list`, so the grammar, the conversion and the note are written once.
"""

from __future__ import annotations

import argparse
import sys


def deprecated_commas(flag: str, given: list[str], values: list[str]) -> None:
    """The one-line note for a comma-separated list (stderr)."""
    print(f"passivearm: {flag} {' '.join(given)}: commas between values are deprecated; "
          f"separate them by spaces: {flag} {' '.join(values)}", file=sys.stderr, flush=True)


class ListAction(argparse.Action):
    """``nargs="+"`` values, each item also split on commas (the deprecated form, noted once
    per flag), converted by ``convert`` (``float``, ``str``); a value ``convert`` refuses is
    argparse's usual one error line and exit status 2."""

    def __init__(self, option_strings, dest, *, convert=str, what="value", **kw):
        kw.setdefault("nargs", "+")
        super().__init__(option_strings, dest, **kw)
        self.convert, self.what = convert, what

    def __call__(self, parser, namespace, values, option_string=None):
        given = list(values)
        items = [v.strip() for s in given for v in s.split(",")]
        items = [v for v in items if v]
        if any("," in s for s in given):
            deprecated_commas(option_string or self.dest, given, items)
        if not items:
            parser.error(f"{option_string}: give at least one {self.what}")
        out = []
        for v in items:
            try:
                out.append(self.convert(v))
            except ValueError:
                parser.error(f"{option_string} {v!r}: not a {self.what}")
        setattr(namespace, self.dest, out)


def add_list(parser, *flags, convert=str, what: str | None = None, **kw):
    """``parser.add_argument(*flags, ...)`` for a list option (module doc): space-separated
    values of type ``convert``; ``what`` names one value in errors (default "number" for
    ``float``, "name" otherwise). Other keywords as for ``add_argument``."""
    if what is None:
        what = "number" if convert is float else "name"
    return parser.add_argument(*flags, action=ListAction, convert=convert, what=what, **kw)
