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
    "passivearm.ident.cli",         # identify DATA, excite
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
        print(f"passivearm: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("passivearm: interrupted; outputs already written are complete, the rest were "
              "not written", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
