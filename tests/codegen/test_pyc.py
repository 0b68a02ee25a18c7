"""The C translated from the numba kernels' source (passivearm.csource.pyc): a function
using every construct the translator takes, compiled, gives its Python numbers on random
inputs; the exported C holds the translations of the shared kernels and no hand-written
copy of them; a construct the translator does not take is refused naming the kernel and
its line; the cache key follows the kernels' source."""

import ctypes
import math
import subprocess

import numpy as np
import pytest

from passivearm.csource.build import CompilerError, compiler
from passivearm.csource.pyc import Arr, Const, Kernel, translate

CC = compiler()
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")
LIMIT = 2.5


def split(x, lo):
    """Two results through out-pointers, an early return, elif chains, the conditional
    expression, and/or/not, isnan, module and math constants."""
    if math.isnan(x):
        return 0.0, -1
    if x > LIMIT or (x < lo and not x == 0.0):
        return LIMIT if x > 0 else -LIMIT, 1
    elif x < -1.0:
        return -x, 2
    else:
        return x * 0.5 if x != 0.5 else math.inf, 0


def accumulate(n, A, x, with_x, out):
    """Loops (with a step of -1), a constant parameter branch, 2-D C and 1-D arrays,
    augmented assignment, sqrt, abs, a call with a tuple result, break."""
    total = 0.0
    for k in range(n - 1, -1, -1):
        s = 0.0
        for j in range(k, n):
            s += A[k, j] * x[j]
        v, code = split(s, -3.0)
        out[k] = v + code
        if with_x:
            total += math.sqrt(abs(s))
        if total > 100.0:
            break
    for _ in range(3):
        total = total / 2.0
    return total


def flat(M, r):
    """A flat 2-D array (M[i, j] -> M[i * cols + j]) and x.shape[0]."""
    s = 0.0
    for i in range(M.shape[0]):
        s -= M[i, r] * (i + 1)
    return s


@needs_cc
def test_a_translated_function_gives_its_python_numbers(tmp_path):
    n = 4
    text = translate([
        Kernel(split, dict(x="real", lo="real"), ("real", "int")),
        Kernel(accumulate, dict(n=Const("N"), A=Arr("real", "N", cols="N", layout="c"),
                                x=Arr("real", "N", const=True), with_x=Const("1", "bool"),
                                out=Arr("real", "N")), "real"),
        Kernel(flat, dict(M=Arr("real", "N", cols="N", const=True), r="int"), "real"),
    ])
    assert "if (1)" not in text and "with_x" not in text  # the constant branch, alone
    src = ("#include <math.h>\n#define pa_real double\n#define PA_K(x) ((pa_real)(x))\n"
           "#define PA_FABS(x) fabs(x)\n#define PA_SQRT(x) sqrt(x)\n"
           f"#define N {n}\n{text}\n"
           "double run(double *A, const double *x, double *out, double *M, int r, double *f)\n"
           "{\n    *f = k_flat(M, r);\n    return k_accumulate((double (*)[N])A, x, out);\n}\n")
    (tmp_path / "t.c").write_text(src)
    lib = tmp_path / "t.so"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic",
                    "-Wno-unused-function", "-O2", "-fPIC", "-shared", "t.c", "-o", str(lib),
                    "-lm"], cwd=tmp_path, check=True)
    so = ctypes.CDLL(str(lib))
    dp = ctypes.POINTER(ctypes.c_double)
    so.run.restype = ctypes.c_double
    so.run.argtypes = [dp, dp, dp, dp, ctypes.c_int, dp]
    rng = np.random.default_rng(3)
    for trial in range(300):
        A = rng.normal(0, 2.0, (n, n))
        x = rng.normal(0, 1.5, n)
        if trial % 7 == 0:
            x[rng.integers(n)] = np.nan
        if trial % 11 == 0:
            A[:] = 0.0
        out_c, out_py, f = np.zeros(n), np.zeros(n), np.zeros(1)
        M = rng.normal(0, 1.0, (n, n))
        r = int(rng.integers(n))
        got = so.run(A.ctypes.data_as(dp), x.ctypes.data_as(dp), out_c.ctypes.data_as(dp),
                     M.ctypes.data_as(dp), r, f.ctypes.data_as(dp))
        want = accumulate(n, A, x, True, out_py)
        np.testing.assert_array_equal(out_c, out_py)  # the same operations in the same order
        assert got == want or (math.isnan(got) and math.isnan(want))
        assert f[0] == flat(M, r)


def test_the_export_holds_the_translations_and_no_hand_copy():
    """The formulas the C shares with the numba paths are the translations (one static
    function per kernel, named after it), and the hand-written twins are gone."""
    pytest.importorskip("casadi")
    import passivearm as pa
    from passivearm.codegen import export_files
    from passivearm.csource.formulas import kernels, regular_kernel

    ctrl = pa.CouplingController(pa.paper_arm(torque_limit=40.0), ["y"],
                                 reference=pa.Ramp([0.0], [0.1], 0.5))
    files = export_files(ctrl, precision="double")
    src = files["pa.c"]
    for k in [*kernels(), regular_kernel()]:
        assert src.count(f"k_{k.name}(") >= 2, k.name  # defined and called
        assert f"{k.fn.py_func.__module__}.{k.name}, translated" in src
    for gone in ("static pa_real eliminate(", "static void build_stacked(",
                 "static void damped_solve(", "static pa_real bound(",
                 "static int active_torques(", "static int regular(",
                 "static void saturate("):
        assert gone not in src


def test_an_untranslatable_construct_is_refused_naming_the_kernel_and_line():
    def uses_a_list(x):
        y = [x, x]
        return y[0]

    with pytest.raises(CompilerError, match=r"uses_a_list \(line \d+\).*List"):
        translate([Kernel(uses_a_list, dict(x="real"), "real")])
    with pytest.raises(CompilerError, match="names"):
        translate([Kernel(split, dict(x="real"), ("real", "int"))])


def test_the_cache_key_follows_the_translated_kernels(monkeypatch):
    """The C backend's key holds the source of the kernels the C is translated from."""
    import passivearm.csource.extension as ext
    from passivearm.csource.formulas import kernels, regular_kernel

    translated = [*kernels(), regular_kernel(), *regular_kernel().calls]
    assert {k.fn.py_func.__module__ for k in translated} <= set(ext.GENERATOR_MODULES)
    assert "passivearm.csource.formulas" in ext.GENERATOR_MODULES  # the C signatures
    before = ext.generator_digest()
    monkeypatch.setattr(ext, "_generator_digest", None)
    monkeypatch.setattr(ext, "GENERATOR_MODULES", ext.GENERATOR_MODULES[:-1])
    assert ext.generator_digest() != before
