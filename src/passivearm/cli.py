"""The ``passivearm`` command line.

Each subcommand lives beside the code it drives and registers itself through a
``register(subparsers)`` function (see ``COMMANDS``); this module only dispatches and turns
every :class:`~passivearm.errors.PassiveArmError` into one line on stderr and exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from passivearm import __version__
from passivearm.errors import PassiveArmError

#: subcommand modules, each with register(subparsers) -> None
COMMANDS = (
    "passivearm.experiments.cli",   # reproduce
    "passivearm.scenario",          # simulate SCENARIO.toml
    "passivearm.motion.cli",        # goto X Y
    "passivearm.validation.crosscheck",  # crosscheck
)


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
