"""The scratch layouts of the compiled kernels: one float workspace per control step, one per
RK4 step, and the packed parameter/state vectors of passivearm.control.fast.FastPlanarStep.

Control-step workspace ``ws``, shape (ws_rows(n, r), n): rows 0..n-1 M, n..2n-1 A (the stacked
matrix), 2n..3n-1 A2 (its copy for the solve), 3n..3n+r-1 J_y, then the tip Jacobian (2
rows), then the vector rows at ``base = 3 n + r + 2`` plus the offsets below (``row``).
RK4 workspace, shape (2 n + 14, n): M, 9 stage vectors, A (n rows), b, work (4 rows).
"""

from __future__ import annotations

import numpy as np

from passivearm.errors import ModelError

# Row offsets in the workspace after M, A, A2 (3 n rows), J_y (r rows), tip J (2 rows).
_B, _WORK, _RHS, _TP, _TA, _P, _A, _QDD, _ZERO, _YDD, _TAU, _YD = (
    0, 1, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14)
_N_VEC = 15

# Float parameter/state vector F layout of FastPlanarStep (offsets computed there): P (n*8),
# g (2), threshold, damping, tau_max (r), kp, kv, ki, zlim (r each), R (reference), y_d,
# yd_d, ydd_d, z (r each), t_prev, saturated, mu, jscale (r).  Int vector I: n, r, policy, ref kind,
# feedforward, status, offsets (_F_END of them), kinds (r), idx (r), active (r),
# passive (n - r).
_I_N, _I_R, _I_POL, _I_REF, _I_FF, _I_STATUS, _I_OFF = range(7)
(_F_G, _F_THR, _F_DAMP, _F_TMAX, _F_KP, _F_KV, _F_KI, _F_ZLIM, _F_R, _F_YD, _F_YDD_D0, _F_YDDD,
 _F_Z, _F_TPREV, _F_SAT, _F_MU, _F_JS, _F_END) = range(18)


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
