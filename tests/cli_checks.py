"""The check every hostile-input test makes of a refused command (imported by the test files
of this folder): exit status 2 and exactly one line on stderr, ``passivearm: error: ...``, no
traceback."""

from __future__ import annotations

from passivearm.cli import main


def one_line_exit_2(capsys, argv, match=None) -> str:
    """Run ``passivearm argv``; assert it exits 2 with one error line (holding ``match`` if
    given) and no traceback; return the line."""
    rc = main(argv)
    err = capsys.readouterr().err.strip()
    assert rc == 2, err
    assert err.count("\n") == 0 and err.startswith("passivearm: error:"), err
    assert "Traceback" not in err
    if match:
        assert match in err, err
    return err
