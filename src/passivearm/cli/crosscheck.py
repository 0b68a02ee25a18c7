"""``passivearm crosscheck [--model FILE]``: the cross-validation of
:mod:`passivearm.validation.crosscheck` (the built-in, Pinocchio and MuJoCo models of the
paper's arm, or one model file against MuJoCo)."""

from __future__ import annotations

from passivearm.validation import crosscheck as _crosscheck
from passivearm.validation.crosscheck import _add_arguments, _run


def register(subparsers) -> None:
    """Add the ``crosscheck`` subcommand to the ``passivearm`` CLI."""
    p = subparsers.add_parser(
        "crosscheck", help="check the paper's arm on the planar model, Pinocchio and MuJoCo",
        description=_crosscheck.__doc__.split("\n\n")[0])
    from passivearm.cli._args import add_list

    _add_arguments(p, add_list)
    p.set_defaults(func=_run)
