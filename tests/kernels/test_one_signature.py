"""kernels.cache.called: a called copy compiles once for callers whose argument types differ
only in what makes no difference to its code (a literal n, a read-only flag)."""

from __future__ import annotations

import numba
import numpy as np
import pytest
from numba import njit

from passivearm.kernels.cache import OneSignature, called


@njit(inline="always")
def _axpy_n(n, a, x, y):
    for i in range(n):
        y[i] += a * x[i]


_axpy = called(_axpy_n, "test_axpy_call", readonly=("x",))


@njit
def _from_literal(x, y):
    _axpy(2, 1.5, x, y)  # n a literal, as a generated kernel passes it


@njit
def _from_shape(x, y):
    _axpy(x.shape[0], 1.5, x, y)


def test_callers_with_literal_n_and_read_only_arrays_share_one_compilation():
    x = np.array([1.0, 2.0])
    ro = x.copy()
    ro.flags.writeable = False
    outs = []
    for kernel, arr in ((_from_literal, x), (_from_shape, x), (_from_shape, ro),
                        (_from_literal, ro)):
        y = np.array([10.0, 20.0])
        kernel(arr, y)
        outs.append(y)
    for y in outs:
        np.testing.assert_array_equal(y, [11.5, 23.0])
    assert isinstance(_axpy, OneSignature)
    (sig,) = _axpy.overloads  # one compilation for all four callers
    n, a, xt, yt = sig
    assert n == numba.types.int64 and a == numba.types.float64
    assert not xt.mutable and yt.mutable  # x declared read-only, y written


def test_readonly_names_must_be_parameters():
    with pytest.raises(TypeError, match="not parameters"):
        called(_axpy_n, "test_axpy_bad", readonly=("z",))


@njit(inline="always")
def _writes_x_n(n, x):
    for i in range(n):
        x[i] = 0.0


_writes = called(_writes_x_n, "test_writes_call", readonly=("x",))


@njit
def _call_writes(x):
    _writes(x.shape[0], x)


def test_a_read_only_declaration_is_enforced_by_typing():
    """Declaring a written array read-only does not compile silently: numba refuses it."""
    with pytest.raises(numba.core.errors.TypingError):
        _call_writes(np.zeros(2))
