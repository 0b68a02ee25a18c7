"""Dense linear algebra without allocation: the one pivoted Gaussian elimination.

    eliminate_n(n, A, x, with_x)   det(A); with_x also solves A z = x in place
    solve_inplace(A, x)            z = A^-1 x in place, returns det(A)
    det_inplace_n(n, A)            det(A) by the same pivots and products

A (n, n) is destroyed. The ``*_n`` forms take n first: a compile-time constant in the
specialised callers (passivearm.kernels.rollout), which LLVM then unrolls; same operations,
same numbers.
"""

from __future__ import annotations

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called


@njit(cache=True, _nrt=False, inline="always")
def solve_inplace(A, x):
    """Solve A z = x by Gaussian elimination with partial pivoting, in place.

    A (n, n) is destroyed, x (n,) becomes z. Returns det(A) (0.0 if exactly singular, in
    which case x is left undefined).
    """
    return solve_inplace_n(x.shape[0], A, x)


@njit(cache=True, _nrt=False, inline="always")
def solve_inplace_n(n, A, x):
    """:func:`solve_inplace` with n given: a compile-time constant in the specialised
    callers (passivearm.sim.rollout), which LLVM then unrolls; same operations, same numbers.
    """
    return eliminate_n(n, A, x, True)


@njit(cache=True, _nrt=False, inline="always")
def det_inplace_n(n, A):
    """det(A) (n, n) by the elimination of :func:`solve_inplace_n` (the same pivots and
    products, hence the same number), without a right-hand side; A is destroyed."""
    return eliminate_n(n, A, A[0], False)


@njit(cache=True, _nrt=False, inline="always")
def eliminate_n(n, A, x, with_x):
    """The one copy of the pivoted elimination: returns det(A); if ``with_x`` (a constant
    at every call site, so the branch is compiled away) also solves A z = x in place."""
    det = 1.0
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        if big == 0.0:
            return 0.0
        if p != k:
            det = -det
            for j in range(n):
                tmp = A[k, j]
                A[k, j] = A[p, j]
                A[p, j] = tmp
            if with_x:
                tmp = x[k]
                x[k] = x[p]
                x[p] = tmp
        piv = A[k, k]
        det *= piv
        for i in range(k + 1, n):
            f = A[i, k] / piv
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
                if with_x:
                    x[i] -= f * x[k]
    if with_x:
        for k in range(n - 1, -1, -1):
            s = x[k]
            for j in range(k + 1, n):
                s -= A[k, j] * x[j]
            x[k] = s / A[k, k]
    return det


#: :func:`solve_inplace_n` as a call (kernels.cache.called): for the generic kernels
solve_inplace_call = called(solve_inplace_n, "solve_inplace_call")
