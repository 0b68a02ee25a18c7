"""Every threshold and timeout of the brake point-to-point executor is a PTPOptions field:
the executor's code holds no numeric literal but the constants of its formulas."""

import ast
import dataclasses
import inspect

import pytest

from passivearm.errors import ConfigError
from passivearm.motion import ptp

#: exact constants of formulas (halves, doubles, signs, clamps of acos)
FORMULA_CONSTANTS = {0.0, 0.5, 1.0, 2.0, -1.0}


def test_executor_has_no_threshold_literals():
    tree = ast.parse(inspect.getsource(ptp.PTPController))
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
                and not isinstance(node.value, bool) and node.value not in FORMULA_CONSTANTS:
            found.append((node.lineno, node.value))
    # the one left is the default of the constructor's `policy` argument (documented there)
    assert [v for _, v in found] == [1e-3], found


def test_every_option_is_documented_and_checked():
    doc = ptp.PTPOptions.__doc__
    for f in dataclasses.fields(ptp.PTPOptions):
        assert f"{f.name}" in doc, f.name
        if isinstance(f.default, float):
            with pytest.raises(ConfigError, match=f.name):
                ptp.PTPOptions(**{f.name: -1.0})
