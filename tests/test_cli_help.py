"""Every subcommand's --help: every module of COMMANDS registers its commands, each one has
a --help with no docstring markup, every option's default shown once, and list options in
the one grammar (space-separated values, commas deprecated)."""

import argparse
import importlib
import re

import pytest

from passivearm.cli import COMMANDS, build_parser, default_texts, main, plain
from passivearm.cli._args import ListAction

MARKUP = re.compile(r"``|:(data|class|func|meth|mod|attr|exc|obj):`")


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action.choices


def test_plain_strips_roles_and_literals():
    assert plain("see :data:`passivearm.X` and ``a.b`` or :func:`~m.f`") == "see passivearm.X " \
        "and a.b or f"


def _registered() -> dict[str, str]:
    """command -> the COMMANDS module that registers it (each module imported here, so an
    ImportError inside one fails instead of dropping its commands from the CLI)."""
    out = {}
    for name in COMMANDS:
        mod = importlib.import_module(name)
        sub = argparse.ArgumentParser().add_subparsers()
        mod.register(sub)
        assert sub.choices, f"{name} registers no command"
        for cmd in sub.choices:
            assert cmd not in out, f"{cmd} registered by {out.get(cmd)} and {name}"
            out[cmd] = name
    return out


HELP_TESTED = sorted(_subparsers()[1])


def test_every_command_is_in_the_cli_and_in_the_help_test():
    """Every command that a module of COMMANDS registers is a subcommand of the parser and
    has its --help checked below (HELP_TESTED); a command whose --help is left out, or a
    module of COMMANDS that fails to import, fails here."""
    registered = _registered()
    assert len(registered) >= len(COMMANDS)
    assert set(registered) == set(HELP_TESTED), (
        f"missing from the CLI or the help test: {sorted(set(registered) ^ set(HELP_TESTED))}")
    _, subs = _subparsers()
    for cmd in registered:
        assert any(isinstance(a, argparse._HelpAction) for a in subs[cmd]._actions), cmd


@pytest.mark.parametrize("name", HELP_TESTED)
def test_help_has_no_markup_and_shows_defaults(name, capsys):
    with pytest.raises(SystemExit) as e:
        main([name, "--help"])
    assert e.value.code == 0
    text = capsys.readouterr().out
    assert text.startswith(f"usage: passivearm {name}")
    assert not MARKUP.search(text), MARKUP.search(text).group(0)
    _, subs = _subparsers()
    flat = " ".join(text.split())
    for action in subs[name]._actions:
        d = action.default
        if (not action.option_strings or d is None or d is False or d is argparse.SUPPRESS
                or isinstance(action, argparse._HelpAction)):
            continue
        # the default is stated in the option's help (automatically or by its own text)
        own = plain(action.help or "")
        shown = (f"(default: {d})" in flat or "default" in own.lower()
                 or any(f"({v})" in own for v in default_texts(d)))
        assert shown, f"{name} {action.option_strings[0]}: default {d!r} not shown"
        # ... once: not by its own text and again by the formatter
        said = sum(f"({v})" in own for v in default_texts(d)) + ("default" in own.lower())
        assert not (said and f"{own} (default: {d})" in " ".join(flat.split())), (
            f"{name} {action.option_strings[0]}: default {d!r} printed twice")


@pytest.mark.parametrize("name", HELP_TESTED)
def test_list_options_take_space_separated_values(name):
    """An option that takes several values of one kind is a ListAction (cli/_args.py):
    space-separated values, commas accepted with a deprecation line."""
    _, subs = _subparsers()
    for action in subs[name]._actions:
        if action.option_strings and action.nargs in ("+", "*") and not isinstance(
                action, ListAction):
            # the one exception: --freeze JOINT=VALUE pairs
            assert action.dest == "freeze", f"{name} {action.option_strings[0]}"


def test_a_comma_list_is_read_with_one_deprecation_line(capsys):
    args = build_parser().parse_args(["goto", "0.1", "0.05", "--q0", "0,0.5"])
    assert args.q0 == [0.0, 0.5]
    assert capsys.readouterr().err.strip().splitlines() == [
        "passivearm: --q0 0,0.5: commas between values are deprecated; separate them by "
        "spaces: --q0 0 0.5"]
    args = build_parser().parse_args(["goto", "0.1", "0.05", "--q0", "0", "-0.5"])
    assert args.q0 == [0.0, -0.5] and capsys.readouterr().err == ""
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["goto", "0.1", "0.05", "--q0", "0", "x"])
    assert e.value.code == 2 and "--q0 'x': not a number" in capsys.readouterr().err


def test_top_level_help_has_no_markup(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert not MARKUP.search(capsys.readouterr().out)
