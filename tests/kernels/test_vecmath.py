"""The joints' sines and cosines in one vector call (passivearm.kernels.vecmath): every lane
within 4 units in the last place of math.sin / math.cos (libmvec's bound) over angles of
every size and sign, and the generated code that takes them (emit_python with ``lanes``)
gives the CasADi function's numbers, as the scalar form does."""

import math
import os
import subprocess
import sys

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from numba import njit  # noqa: E402

from passivearm.data.models import path  # noqa: E402
from passivearm.kernels.vecmath import LANES, sincos_lanes  # noqa: E402
from passivearm.model.symbolic import symbolic_arm  # noqa: E402
from passivearm.model.symbolic.emit import emit_python  # noqa: E402
from passivearm.model.urdf import load_urdf  # noqa: E402

needs_lanes = pytest.mark.skipif(LANES == 0, reason="no vector sin/cos on this machine "
                                 "(libmvec with AVX2 or AVX-512)")


@njit(cache=False)
def _lanes8(x, s, c):
    for k in range(0, x.shape[0], 8):
        r = sincos_lanes((x[k], x[k + 1], x[k + 2], x[k + 3], x[k + 4], x[k + 5], x[k + 6],
                          x[k + 7]))
        for j in range(8):
            s[k + j] = r[j]
            c[k + j] = r[8 + j]


@njit(cache=False)
def _lanes4(x, s, c):
    for k in range(0, x.shape[0], 4):
        r = sincos_lanes((x[k], x[k + 1], x[k + 2], x[k + 3]))
        for j in range(4):
            s[k + j] = r[j]
            c[k + j] = r[4 + j]


@needs_lanes
def test_every_lane_is_within_4_ulp_of_libm():
    rng = np.random.default_rng(3)
    x = np.concatenate([rng.uniform(-7.0, 7.0, 4000), rng.uniform(-1e4, 1e4, 400),
                        np.arange(-16, 17) * math.pi / 4, [0.0, -0.0, 1e-300, -1e-12, 3.5e-9]])
    x = np.concatenate([x, np.zeros(-len(x) % LANES)])
    s, c = np.empty_like(x), np.empty_like(x)
    (_lanes8 if LANES == 8 else _lanes4)(x, s, c)
    s0 = np.array([math.sin(v) for v in x])
    c0 = np.array([math.cos(v) for v in x])
    assert np.all(np.abs(s - s0) <= 4 * np.spacing(np.abs(s0)) + 1e-300)
    assert np.all(np.abs(c - c0) <= 4 * np.spacing(np.abs(c0)) + 1e-300)


def test_vecmath_can_be_switched_off():
    env = dict(os.environ, PASSIVEARM_VECMATH="0")
    out = subprocess.run([sys.executable, "-c", "import passivearm.kernels.vecmath as v; "
                          "print(v.LANES)"], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "0"


def _compiled(src, name):
    ns = {"math": math, "sincos_lanes": sincos_lanes}
    exec(compile(src, "<generated>", "exec"), ns)
    return njit(cache=False, error_model="numpy")(ns[name])


@needs_lanes
def test_generated_qdd_with_vector_trig_is_the_casadi_function():
    """acc of a six-joint chain, emitted with its six angles in one vector call and with one
    libm call per angle: both give CasADi's qdd to 1e-14 of its size."""
    arm = load_urdf(path("spatial6_failed.urdf"))
    f = symbolic_arm(arm).forward_dynamics()
    vec, scalar = emit_python(f, "acc", lanes=LANES), emit_python(f, "acc")
    assert vec.count("sincos_lanes(") == -(-arm.n // LANES) and "math.sin" not in vec
    assert "sincos_lanes" not in scalar and "math.sin" in scalar
    fv, fs = _compiled(vec, "acc"), _compiled(scalar, "acc")
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, qd, tau = rng.uniform(-3, 3, arm.n), rng.normal(0, 2, arm.n), rng.normal(0, 3, arm.n)
        want = np.array(f(q, qd, tau)).ravel()
        tol = 1e-14 * max(1.0, float(np.max(np.abs(want))))
        for fn in (fv, fs):
            got = np.zeros(arm.n)
            fn(q, qd, tau, got)
            np.testing.assert_allclose(got, want, rtol=0, atol=tol)


def test_a_single_angle_or_none_stays_scalar():
    x = ca.SX.sym("x", 2)
    one = ca.Function("f", [x], [ca.sin(x[0]) + ca.cos(x[0]) * x[1]], ["x"], ["y"])
    assert "sincos_lanes" not in emit_python(one, "f", lanes=8)
    two = ca.Function("f", [x], [ca.sin(x[0] - 0.5) * ca.cos(x[1])], ["x"], ["y"])
    src = emit_python(two, "f", lanes=4)
    assert "sincos_lanes(((x[0] - 0.5), x[1], 0.0, 0.0,))" in src and "math." not in src
