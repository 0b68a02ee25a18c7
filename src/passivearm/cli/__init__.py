"""The ``passivearm`` command line.

One module per subcommand in this package (``passivearm.cli.reproduce``, ``.simulate``,
``.goto``, ``.crosscheck``, ``.export_c``, ``.robustness``, ``.identify``), each registering
itself through a ``register(subparsers)`` function (listed in ``COMMANDS``); this module only
dispatches, gives every subcommand the same help format (:class:`HelpFormatter`) and turns every
:class:`~passivearm.errors.PassiveArmError` into one line on stderr and exit status 2. The
subcommand modules are the top layer: they drive the library and write its outputs; nothing
in the library imports them.
"""

from __future__ import annotations

import argparse
import importlib
import re
import sys

from passivearm._version import __version__
from passivearm.errors import PassiveArmError

#: subcommand modules, each with register(subparsers) -> None
COMMANDS = (
    "passivearm.cli.reproduce",     # reproduce
    "passivearm.cli.simulate",      # simulate SCENARIO.toml
    "passivearm.cli.goto",          # goto X Y
    "passivearm.cli.crosscheck",    # crosscheck
    "passivearm.cli.export_c",      # export-c
    "passivearm.cli.view",          # animate RUN.npz, view RUN.npz
    "passivearm.cli.robustness",    # robustness
    "passivearm.cli.advise",        # advise --model FILE --passive JOINT
    "passivearm.cli.identify",      # identify DATA, excite
    "passivearm.cli.hardware",      # hardware SCENARIO --can CH, twin SCENARIO, compare RUN SIM
    "passivearm.cli.benchmark",     # benchmark realaigym --system pendubot|acrobot
)


_ROLE = re.compile(r":(?:py:)?(?:data|class|func|meth|mod|attr|exc|obj|ref|doc):`~?([^`]+)`")
_LITERAL = re.compile(r"``([^`]+)``")


def plain(text: str | None) -> str | None:
    """Docstring text as a terminal shows it: Sphinx roles (``:data:`x```) become x, double
    backquotes become plain text, a leading ``~`` drops the module path."""
    if not text:
        return text

    def role(m):
        name = m.group(1)
        return name.rsplit(".", 1)[-1] if m.group(0).find("`~") >= 0 else name

    return _LITERAL.sub(r"\1", _ROLE.sub(role, text))


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """``--help`` of every subcommand: no docstring markup (:func:`plain`) and each option's
    default, ``(default: X)``, unless its help already names the default or it has none
    (None, False, suppressed); a help that gives the default itself (``"pixels (768)"``,
    ``"... (default 10)"``) is left as it is, so no default is printed twice."""

    def _fill_text(self, text, width, indent):
        text = plain(text) or ""
        paras = [" ".join(p.split()) for p in re.split(r"\n\s*\n", text)]
        return "\n\n".join(argparse.HelpFormatter._fill_text(self, p, width, indent)
                             for p in paras if p)

    def _get_help_string(self, action):
        help_ = plain(action.help) or ""
        d = action.default
        if ("%(default)" in help_ or "default" in help_.lower() or d is None or d is False
                or d is argparse.SUPPRESS or not action.option_strings
                or isinstance(action, (argparse._HelpAction, argparse._VersionAction))
                or any(f"({v})" in help_ for v in default_texts(d))):
            return help_
        return help_ + " (default: %(default)s)"


def default_texts(d) -> set[str]:
    """How a help text may write the default ``d`` (``20.0`` also as ``20``)."""
    out = {str(d)}
    if isinstance(d, float):
        out.add(f"{d:g}")
    return out


def _apply_formatter(parser: argparse.ArgumentParser) -> None:
    """Give ``parser`` and its subparsers (recursively) :class:`HelpFormatter`."""
    parser.formatter_class = HelpFormatter
    parser.description = plain(parser.description)
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for choice in action._choices_actions:
                choice.help = plain(choice.help)
            for sp in action.choices.values():
                _apply_formatter(sp)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand."""
    parser = argparse.ArgumentParser(
        prog="passivearm",
        description="Control and simulate robot arms with passive joints (Arai-Tachi method).")
    parser.add_argument("--version", action="version", version=f"passivearm {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMANDS:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name and (e.name == name or name.startswith(e.name + ".")):
                continue  # subcommand not shipped in this build
            raise
        mod.register(sub)
    _apply_formatter(parser)
    return parser


def main(argv=None) -> int:
    """Entry point: ``passivearm COMMAND ...``; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except PassiveArmError as e:
        print(f"passivearm: error: {_one_line(e)}", file=sys.stderr)
        return 2
    except MemoryError:
        print("passivearm: error: out of memory; shorten the run or record fewer samples",
              file=sys.stderr)
        return 2
    except OSError as e:
        # a file the user named that cannot be read or written (full disk, permissions)
        where = f" {e.filename}" if getattr(e, "filename", None) else ""
        why = "no space left on the device" if e.errno == 28 else (e.strerror or str(e))
        print(f"passivearm: error: cannot read or write{where}: {why}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("passivearm: interrupted; outputs already written are complete, the rest were "
              "not written", file=sys.stderr)
        return 130


def _one_line(e: BaseException) -> str:
    """The message of ``e`` on one line (an engine's multi-line text joined)."""
    return " ".join(str(e).split())


if __name__ == "__main__":
    sys.exit(main())
