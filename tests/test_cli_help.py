"""Every subcommand's --help: no docstring markup, and every option's default shown."""

import argparse
import re

import pytest

from passivearm.cli import build_parser, main, plain

MARKUP = re.compile(r"``|:(data|class|func|meth|mod|attr|exc|obj):`")


def _subparsers():
    parser = build_parser()
    action = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, action.choices


def test_plain_strips_roles_and_literals():
    assert plain("see :data:`passivearm.X` and ``a.b`` or :func:`~m.f`") == "see passivearm.X " \
        "and a.b or f"


def test_every_subcommand_is_listed():
    _, subs = _subparsers()
    assert {"reproduce", "simulate", "goto", "crosscheck"} <= set(subs)


@pytest.mark.parametrize("name", sorted(_subparsers()[1]))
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
        shown = f"(default: {d})" in flat or "default" in (action.help or "").lower()
        assert shown, f"{name} {action.option_strings[0]}: default {d!r} not shown"


def test_top_level_help_has_no_markup(capsys):
    with pytest.raises(SystemExit):
        main(["--help"])
    assert not MARKUP.search(capsys.readouterr().out)
