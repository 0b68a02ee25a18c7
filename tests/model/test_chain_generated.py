"""The text of a chain's generated functions (passivearm.model.symbolic.chain): the
floating-point freedoms each cfunc is compiled with (no nsz where atan2 reads the sign of a
zero; never nnan or ninf), the joints' sines and cosines in one vector call where the
machine has one, and qdd's pivots inverted once (n divisions)."""

import pytest

ca = pytest.importorskip("casadi")
pytest.importorskip("pinocchio")

from passivearm.data.models import path  # noqa: E402
from passivearm.kernels.vecmath import LANES  # noqa: E402
from passivearm.model.symbolic import symbolic_arm  # noqa: E402
from passivearm.model.symbolic.chain import FASTMATH, _deco, chain_source  # noqa: E402
from passivearm.model.symbolic.emit import _OPS  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402


def test_fastmath_flags_keep_signed_zeros_for_atan2_and_nans_always():
    x = ca.SX.sym("x", 2)
    plain = ca.Function("f", [x], [x[0] * x[1] + x[0]], ["x"], ["y"])
    angle = ca.Function("f", [x], [ca.atan2(x[1], x[0])], ["x"], ["y"])
    assert "'nsz'" in _deco(plain) and "'nsz'" not in _deco(angle)
    for d in (_deco(plain), _deco(angle)):
        assert "'contract'" in d and "'reassoc'" in d
        assert "nnan" not in d and "ninf" not in d and "fastmath=True" not in d
    assert "nnan" not in FASTMATH and "ninf" not in FASTMATH


def test_chain_source_batches_the_trig_and_inverts_each_pivot_once():
    arm = load_urdf(path("spatial6_failed.urdf"))
    coords = arm.coordinates(["hand.x", "hand.y", "hand.z", "j4", "j6"])
    text = chain_source(arm, coords)
    if LANES:
        assert "from passivearm.kernels.vecmath import sincos_lanes" in text
        assert "math.sin(" not in text and "math.cos(" not in text
        assert text.count("sincos_lanes((") == 3  # terms, dyn, acc; solve has none
    else:
        assert "sincos_lanes" not in text
    acc = symbolic_arm(arm).forward_dynamics()
    ops = [_OPS.get(acc.instruction_id(k)) for k in range(acc.n_instructions())]
    # at most one division a pivot (the tip's pivot, a constant, folds), not n (n + 3) / 2
    assert 0 < ops.count("DIV") <= arm.n
