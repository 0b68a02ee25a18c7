"""Random stacked-law problems (imported by the law tests of tests/kernels and tests/model):
a positive definite M, b, J_y, Jdot_y qd, ydd, row floors, passive and active joints and
brake states, drawn in one fixed order so a seed gives the same problem in every file."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np


class LawProblem(NamedTuple):
    M: np.ndarray       # (n, n) positive definite, kg m^2
    b: np.ndarray       # (n,) N m
    Jy: np.ndarray      # (r, n)
    ay: np.ndarray      # (r,) Jdot_y qd
    ydd: np.ndarray     # (r,) commanded acceleration
    jscale: np.ndarray  # (r,) row floors
    passive: np.ndarray  # (n - r,) int64
    active: np.ndarray  # (r,) int64
    locked: np.ndarray  # (n,) bool


def random_law_problem(rng, n: int, r: int, *, diag: float, floor_row: bool) -> LawProblem:
    """M = X X^T + diag I; with ``floor_row`` the first J_y row is shrunk 1000-fold, below its
    floor (jscale in [0.1, 1)); about 30 % of the brakes locked."""
    X = rng.normal(size=(n, n))
    M = X @ X.T + diag * np.eye(n)
    b, ay, ydd = rng.normal(size=n), rng.normal(size=r), rng.normal(0.0, 5.0, r)
    Jy = rng.normal(size=(r, n))
    jscale = rng.uniform(0.1, 1.0, r)
    if floor_row:
        Jy[0] *= 1e-3
    passive = rng.permutation(n)[:n - r].astype(np.int64)
    active = np.array(sorted(set(range(n)) - set(passive.tolist())), np.int64)
    locked = rng.random(n) < 0.3
    return LawProblem(M, b, Jy, ay, ydd, jscale, passive, active, locked)
