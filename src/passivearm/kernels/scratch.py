"""The scratch layouts of the compiled kernels: one float workspace per control step, one per
RK4 step, one per rollout (both and tau_full), and the blocks a rollout records (TRACE) and
reads (DISTURBANCE, DRAWS). The parameters are the record of passivearm.kernels.record.

Control-step workspace ``ws``, shape (ws_rows(n, r), n): rows 0..n-1 M, n..2n-1 A (the stacked
matrix), 2n..3n-1 A2 (its copy for the solve), 3n..3n+r-1 J_y, then the tip Jacobian (2
rows), then the vector rows at ``base = 3 n + r + 2`` plus the offsets below (``row``).
RK4 workspace, shape (2 n + 14, n): M, 9 stage vectors, A (n rows), b, work (4 rows).
"""

from __future__ import annotations

import numpy as np
from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.errors import ModelError

# Row offsets in the workspace after M, A, A2 (3 n rows), J_y (r rows), tip J (2 rows).
_B, _WORK, _RHS, _TP, _TA, _P, _A, _QDD, _ZERO, _YDD, _TAU, _YD = (
    0, 1, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14)
_N_VEC = 15


#: the recorded signals of a rollout, in the order of its trace block T: (name, width per
#: joint, width per motor, constant width); the effects rollout records all, the ideal
#: one the first TRACE_PLANAR
TRACE = (("q", 1, 0, 0), ("qd", 1, 0, 0), ("tau", 0, 1, 0), ("measure", 0, 0, 1),
         ("y", 0, 1, 0), ("ref", 0, 1, 0), ("tip", 0, 0, 2), ("q_meas", 1, 0, 0),
         ("qd_meas", 1, 0, 0), ("tau_applied", 0, 1, 0))
TRACE_PLANAR = 7
#: the effects rollout's per-sample inputs: the disturbance block X (shared by a batch) and
#: the draws block Z (one per rollout), (name, per joint, per motor, constant) as TRACE
DISTURBANCE = (("DTQ", 1, 0, 0), ("DF", 0, 0, 2))
DRAWS = (("zq", 1, 0, 0), ("zqd", 1, 0, 0), ("ztau", 0, 1, 0), ("ujit", 0, 0, 1))


def block_widths(table, n: int, r: int, count: int | None = None) -> list[tuple[str, int]]:
    """(name, floats per sample) of the first ``count`` signals of a block table."""
    rows = table if count is None else table[:count]
    return [(name, a * n + b * r + c) for name, a, b, c in rows]


def block_views(B, N: int, widths) -> dict:
    """name -> (N, w) view of the block B (N * sum(w) floats, signal after signal; (N,)
    where w is 1 and the name is "measure" or "ujit")."""
    out, o = {}, 0
    for name, w in widths:
        v = B[o:o + N * w]
        out[name] = v if name in ("measure", "ujit") else v.reshape(N, w)
        o += N * w
    return out


@njit(cache=True, inline="always")
def trace_views(T, N, n, r):
    """(q, qd (N, n), tau (N, r), measure (N,), y, ref (N, r), tip (N, 2)): views of the
    first TRACE_PLANAR signals of the trace block T (TRACE's order)."""
    a = N * n
    b = N * r
    o = 0
    q = T[o:o + a].reshape((N, n))
    o += a
    qd = T[o:o + a].reshape((N, n))
    o += a
    tau = T[o:o + b].reshape((N, r))
    o += b
    mu = T[o:o + N]
    o += N
    y = T[o:o + b].reshape((N, r))
    o += b
    ref = T[o:o + b].reshape((N, r))
    o += b
    tip = T[o:o + 2 * N].reshape((N, 2))
    return q, qd, tau, mu, y, ref, tip


@njit(cache=True, inline="always")
def trace_effect_views(T, N, n, r):
    """(q_meas, qd_meas (N, n), tau_applied (N, r)): the effect signals of the trace block T
    (after the first TRACE_PLANAR)."""
    o = N * (2 * n + 3 * r + 3)
    a = N * n
    qm = T[o:o + a].reshape((N, n))
    o += a
    qdm = T[o:o + a].reshape((N, n))
    o += a
    ta = T[o:o + N * r].reshape((N, r))
    return qm, qdm, ta


@njit(cache=True, inline="always")
def disturbance_views(X, N, n):
    """(DTQ (N, n) joint torques, DF (N, 2) tip force) of the disturbance block X."""
    return X[0:N * n].reshape((N, n)), X[N * n:N * n + 2 * N].reshape((N, 2))


@njit(cache=True, inline="always")
def draws_views(Z, N, n, r):
    """(zq, zqd (N, n), ztau (N, r), ujit (N,)) of the draws block Z."""
    a = N * n
    return (Z[0:a].reshape((N, n)), Z[a:2 * a].reshape((N, n)),
            Z[2 * a:2 * a + N * r].reshape((N, r)), Z[2 * a + N * r:2 * a + N * r + N])


def ws_rows(n: int, r: int) -> int:
    """Rows of the workspace of the kernels in this module: 3 n + r + 2 + 15 (width n)."""
    return 3 * n + r + 2 + _N_VEC


def workspace(n: int, r: int) -> np.ndarray:
    """A fresh workspace, shape (ws_rows(n, r), n), float64."""
    if n < 2:
        raise ModelError("the compiled planar paths need at least two joints; use the generic API")
    return np.zeros((ws_rows(n, r), n))


def row(n: int, r: int, name: str) -> int:
    """Index of the named vector row (``"tau"``, ``"qdd"``, ``"p"``, ``"ydd"``, ...) of ws."""
    names = {"b": _B, "rhs": _RHS, "p": _P, "a": _A, "qdd": _QDD, "ydd": _YDD, "tau": _TAU,
             "yd": _YD}
    return 3 * n + r + 2 + names[name]


#: rows of the RK4 workspace beyond the n rows of M: 9 stage vectors, A (n rows), b, work (4)
def _ws_rows(n: int) -> int:
    return 2 * n + 14


def planar_workspace(n: int) -> np.ndarray:
    """Workspace for :func:`planar_rk4_step`, shape (2 n + 14, n)."""
    return np.empty((_ws_rows(n), n))


def rollout_rows(n: int, r: int) -> int:
    """Rows of a rollout's workspace W (width n): the control step's ws (ws_rows), the RK4
    workspace (2 n + 14), tau_full, and q, qd of a batch's range (:func:`rollout_ws`)."""
    return ws_rows(n, r) + _ws_rows(n) + 3


def rollout_workspace(n: int, r: int) -> np.ndarray:
    """A fresh rollout workspace, shape (rollout_rows(n, r), n)."""
    if n < 2:
        raise ModelError("the compiled planar paths need at least two joints; use the generic API")
    return np.zeros((rollout_rows(n, r), n))


@njit(cache=True, inline="always")
def rollout_ws(W, n, r):
    """(ws, rk, tau_full, q, qd): the parts of a rollout workspace W (rollout_rows)."""
    a = 3 * n + r + 2 + _N_VEC
    b = a + 2 * n + 14
    return W[0:a], W[a:b], W[b], W[b + 1], W[b + 2]
