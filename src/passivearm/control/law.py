"""The coupling control law of Arai and Tachi (docs/method.md section 3, eqs 6-8).

Stacked form (the one the controllers use). With the passive rows of eq (1) and the
acceleration of the controlled coordinates y,

    A qdd = rhs,   A = [ M_p ; J_y ],   rhs = [ -b_p ; ydd - Jdot_y qd ]
    tau   = M_a qdd + b_a

A passive joint whose brake is locked contributes the constraint row e_p^T qdd = 0 instead of
its row of M (its brake, not the coupling, holds it), so the same law is the computed-torque
controller of the locked phase.

Singularity measure (docs/method.md section 5). Each passive row of A is divided by its
Euclidean norm, controlled row k by max(|J_y,k|, c_k), c_k = 0.1 max_q |J_y,k(q)| its
characteristic size (:func:`measure_scales`), and

    mu = det(A_s) = det(A_n) prod_k min(1, |J_y,k| / c_k)   in [-1, 1]

(A_n: unit rows, the signed Hadamard ratio). mu = 0 exactly on the dynamic singularity (row
scaling by positive numbers keeps the zero set of det A; where J is regular det(A) =
det(M_p H_x) det(J), the paper's), and mu -> 0 also when a controlled row vanishes. It is
dimensionless, so one threshold serves any arm and any units.

Torque bound: B_i = 10 tau_max,i where motor i has a limit, else 1000 rad/s^2 times the
largest diagonal entry of M (:func:`torque_bound`).

The :class:`SingularityPolicy` acts where |mu| < threshold or where the law would demand a
torque beyond B (or a non-finite one): ``"raise"`` a
:class:`~passivearm.errors.DynamicSingularityError` (an
:class:`~passivearm.errors.UnboundedTorqueError` for the torque); ``"damped"``: the damped
least-squares acceleration qdd = (A_s^T A_s + lambda^2 I)^-1 A_s^T rhs_s, with
lambda^2 = damping^2 (1 - (mu/threshold)^2) below the threshold (it fades in continuously)
and grown tenfold while the torque exceeds B, then a clip to B; ``"saturate"``: the damped
solution with tau clipped to the torque limits. No policy returns NaN, inf or a torque
beyond B.

The explicit form of eq (8), which needs J^-1, is :func:`coupling_law_explicit`; tests show
both agree where J is regular. The compiled kernels are in :mod:`passivearm.kernels.law`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from passivearm._checks import real_array
from passivearm.errors import (
    ActuationError,
    ConfigError,
    DynamicSingularityError,
    KinematicSingularityError,
)
from passivearm.kernels.law import (  # noqa: F401  (the kernels, re-exported)
    DAMPED,
    OK,
    RAISE,
    SATURATE,
    SINGULAR,
    TORQUE,
    build_stacked,
    coupling_law_kernel,
    torque_bound_kernel,
)
from passivearm.kernels.linalg import solve_inplace  # noqa: F401  (motion.ptp imports it here)

_POLICY_CODES = {"raise": RAISE, "damped": DAMPED, "saturate": SATURATE}


@dataclass(frozen=True)
class SingularityPolicy:
    """What the law does where |mu| < ``threshold`` (module doc).

    Parameters
    ----------
    mode : ``"raise"`` (default), ``"damped"`` or ``"saturate"``.
    threshold : |mu| below which the policy acts; default 1e-3 (dimensionless).
    damping : the largest damped-least-squares damping lambda (dimensionless, on the
        normalised rows); default 0.05.
    """

    mode: str = "raise"
    threshold: float = 1e-3
    damping: float = 0.05

    def __post_init__(self):
        if self.mode not in _POLICY_CODES:
            raise ConfigError(
                f"singularity policy {self.mode!r} unknown; use 'raise', 'damped' or 'saturate'")
        if not (0.0 <= self.threshold < 1.0):
            raise ConfigError(f"singularity threshold must be in [0, 1), got {self.threshold}")
        if not (self.damping >= 0.0 and np.isfinite(self.damping)):
            raise ConfigError(f"damping must be finite and >= 0, got {self.damping}")

    @property
    def code(self) -> int:
        """Integer code used by the compiled kernels."""
        return _POLICY_CODES[self.mode]


class LawOutput(NamedTuple):
    """tau (r,) N m; qdd (n,) rad/s^2 the law expects; measure mu (dimensionless)."""

    tau: np.ndarray
    qdd: np.ndarray
    measure: float


def _index_array(idx) -> np.ndarray:
    return np.asarray(idx, dtype=np.int64).reshape(-1)


def torque_bound(M, tau_max) -> np.ndarray:
    """B (r,) N m: the stated bound of every motor's torque at the inertia M (n, n) with
    torque limits tau_max (r,) (inf for none): 10 tau_max,i, or 1000 rad/s^2 times the largest
    diagonal entry of M where motor i has no limit (module doc)."""
    M = np.ascontiguousarray(M, dtype=float)
    tmax = np.ascontiguousarray(np.atleast_1d(tau_max), dtype=float)
    out = np.empty(tmax.size)
    torque_bound_kernel(M, tmax, out)
    return out


#: fraction of a controlled row's largest norm below which the measure scales down
ROW_SCALE_FRACTION = 0.1
_SCALE_SAMPLES = 64


def measure_scales(coords) -> np.ndarray:
    """c (r,): the characteristic size of each controlled coordinate's Jacobian row,
    ROW_SCALE_FRACTION times its largest norm over a fixed sample of postures (q = 0 and 63
    seeded uniform draws: angles in [-pi, pi] rad, slide joints in [-0.5, 0.5] m).

    ``coords`` is a :class:`~passivearm.model.base.CoordinateSet` (or anything with ``arm``
    and ``evaluate(q, qd) -> (y, J, a)``). The values are computed once per coordinate set
    and cached on it. Samples where an orientation row is near its parametrisation's
    singularity (``coords.row_margins(q)`` < 0.5, |cos(pitch)| of roll-pitch-yaw) do not size
    that row."""
    cached = getattr(coords, "_measure_scales", None)
    if cached is not None:
        return cached
    arm = coords.arm
    n = arm.n
    span = np.array([0.5 if k in ("slide", "prismatic") else np.pi
                     for k in getattr(arm, "joint_kinds", ("hinge",) * n)], dtype=float)
    rng = np.random.default_rng(91)
    Q = np.vstack([np.zeros((1, n)), rng.uniform(-1.0, 1.0, (_SCALE_SAMPLES - 1, n)) * span])
    zero = np.zeros(n)
    margins = getattr(coords, "row_margins", None)
    rows = []
    for q in Q:
        # orientation rows (roll-pitch-yaw) grow as 1/cos(pitch) near their singularity:
        # a sample with |cos(pitch)| < 0.5 does not size them
        m = None if margins is None else margins(q)
        try:
            nrm = np.linalg.norm(np.atleast_2d(coords.evaluate(q, zero)[1]), axis=1)
        except DynamicSingularityError:
            if m is None:
                raise
            nrm = np.zeros(m.size)
        rows.append(nrm if m is None else np.where(m >= 0.5, nrm, 0.0))
    norms = np.max(rows, axis=0)
    out = np.ascontiguousarray(ROW_SCALE_FRACTION * norms, dtype=float)
    out.flags.writeable = False
    try:
        coords._measure_scales = out
    except AttributeError:
        pass
    return out


def law_error(status: int, mu: float, tau, tau_max, M, *, threshold: float,
              where: str = "") -> DynamicSingularityError:
    """The exception of a law status (SINGULAR, TORQUE) with its one-line message."""
    from passivearm.errors import UnboundedTorqueError

    if status == TORQUE:
        tau = np.asarray(tau, float).copy()
        bound = torque_bound(M, tau_max)
        if not np.all(np.isfinite(tau)):  # a regular law on terms that overflowed
            return UnboundedTorqueError(
                f"the coupling law's torque is not finite{where} (measure {mu:.3g}): the "
                "state is too large for the model's terms (b or Jdot_y qd overflow); check the "
                "state's units, or bound the velocities", mu, tau, bound)
        return UnboundedTorqueError(
            f"the coupling law would demand {np.array2string(tau, precision=3)} N m{where}, "
            f"beyond the bound {np.array2string(bound, precision=3)} N m (measure {mu:.3g}); "
            "switch the controlled coordinate, plan around the singularity, or choose policy "
            "'damped'", mu, tau, bound)
    return DynamicSingularityError(
        f"dynamic singularity{where}: measure {mu:.3g} below {threshold:g}; switch the "
        "controlled coordinate, plan around it, or choose policy 'damped'", mu)


def coupling_law(M, b, J_y, jdqd_y, ydd, *, passive, locked=None,
                 policy: SingularityPolicy | None = None, torque_limit=None,
                 row_scale=None) -> LawOutput:
    """Torque that gives the controlled coordinates the acceleration ``ydd`` (stacked form).

    Parameters
    ----------
    M : (n, n) inertia matrix, kg m^2.  b : (n,) bias torques, N m.
    J_y : (r, n) Jacobian rows of the controlled coordinates.  jdqd_y : (r,) Jdot_y qd.
    ydd : (r,) commanded acceleration of the controlled coordinates.
    passive : indices of the passive joints (n - r of them).
    locked : (n,) bool, joints held by a locked brake; default none.
    policy : :class:`SingularityPolicy`; default ``"raise"`` at 1e-3.
    torque_limit : (r,) N m, used by the ``"saturate"`` policy and the torque bound; default
        none.
    row_scale : (r,) the rows' characteristic sizes (:func:`measure_scales`); default 0
        (each controlled row divided by its own norm).

    Returns
    -------
    LawOutput(tau (r,), qdd (n,), measure)

    Raises :class:`NonFiniteError` for a term that is not finite (named), and under policy
    ``"raise"`` :class:`DynamicSingularityError` below the threshold or
    :class:`UnboundedTorqueError` for a torque beyond the stated bound.
    """
    M = np.asarray(M, float)
    n = M.shape[0]
    passive = _index_array(passive)
    active = np.array([i for i in range(n) if i not in set(passive.tolist())], dtype=np.int64)
    J_y = np.atleast_2d(np.asarray(J_y, float))
    if J_y.shape != (active.size, n):
        raise ActuationError(
            f"{J_y.shape[0]} controlled coordinates given for {active.size} motors; "
            f"choose exactly {active.size}")
    r = active.size
    # the terms finite (a NaN would come back as NaN accelerations under "damped")
    M = real_array("M", M, (n, n))
    b = real_array("b", b, (n,))
    J_y = real_array("J_y", J_y, (r, n))
    jdqd = real_array("jdqd_y", np.asarray(jdqd_y, float).reshape(-1), (r,))
    ydd = real_array("ydd", np.asarray(ydd, float).reshape(-1), (r,))
    policy = policy or SingularityPolicy()
    locked = np.zeros(n, bool) if locked is None else np.asarray(locked, bool)
    tmax = (np.full(r, np.inf) if torque_limit is None
            else np.broadcast_to(np.asarray(torque_limit, float), (r,)).copy())
    js = _row_scale(row_scale, r)
    tau, qdd = np.empty(r), np.empty(n)
    mu, status = coupling_law_kernel(
        M, b, J_y, jdqd, ydd, active, passive, locked, js, policy.code,
        policy.threshold, policy.damping, tmax, tau, qdd, np.empty((n, n)), np.empty((n, n)),
        np.empty(n))
    if status != OK:
        raise law_error(status, mu, tau, tmax, M, threshold=policy.threshold)
    return LawOutput(tau, qdd, float(mu))


def _row_scale(row_scale, r: int) -> np.ndarray:
    if row_scale is None:
        return np.zeros(r)
    return np.ascontiguousarray(np.broadcast_to(np.asarray(row_scale, float), (r,)))


def singularity_measure(M, J_y, *, passive, locked=None, row_scale=None) -> float:
    """mu = det of the row-scaled [M_p; J_y] (module doc), dimensionless in [-1, 1].

    row_scale : (r,) characteristic sizes of the controlled rows (:func:`measure_scales`);
    default 0 (each row divided by its own norm, the unit-row ratio)."""
    M = np.asarray(M, float)
    n = M.shape[0]
    passive = _index_array(passive)
    locked = np.zeros(n, bool) if locked is None else np.asarray(locked, bool)
    J_y = np.atleast_2d(np.asarray(J_y, float))
    A, rhs = np.empty((n, n)), np.empty(n)
    z = np.zeros(J_y.shape[0])
    build_stacked(M, np.zeros(n), J_y, z, z, passive, locked, _row_scale(row_scale, z.size),
                  A, rhs)
    return float(np.linalg.det(A))


def coupling_law_explicit(M, b, J, jdqd, ydd, *, passive, controlled) -> LawOutput:
    """docs/method.md eq (8), the paper's explicit form (needs J^-1).

        xdd = (M_p H_x)^-1 (-M_p H_y ydd + M_p H Jdot qd - b_p)                  (7)
        tau = {M_a - M_a H_x (M_p H_x)^-1 M_p}(H_y ydd - H Jdot qd)
              - M_a H_x (M_p H_x)^-1 b_p + b_a                                   (8)

    Parameters
    ----------
    M (n, n), b (n,), J (n, n) the full operational Jacobian, jdqd (n,) Jdot qd, ydd (r,),
    passive: passive joint indices, controlled: indices of the controlled rows of J.

    Returns LawOutput(tau (r,), qdd (n,), measure) with measure from the stacked matrix.
    Raises :class:`KinematicSingularityError` where J is singular and
    :class:`DynamicSingularityError` where M_p H_x is.
    """
    M, J = np.asarray(M, float), np.asarray(J, float)
    n = M.shape[0]
    passive = _index_array(passive)
    active = np.array([i for i in range(n) if i not in set(passive.tolist())], dtype=np.int64)
    ctrl = _index_array(controlled)
    comp = np.array([i for i in range(n) if i not in set(ctrl.tolist())], dtype=np.int64)
    try:
        H = np.linalg.solve(J, np.eye(n))
    except np.linalg.LinAlgError:
        raise KinematicSingularityError(
            "the operational Jacobian is singular: eq (8) needs J^-1; use the stacked form"
        ) from None
    Hx, Hy = H[:, comp], H[:, ctrl]
    Ma, Mp = M[active], M[passive]
    b = np.asarray(b, float)
    G = Mp @ Hx
    mu = singularity_measure(M, J[ctrl], passive=passive)  # unit rows (no arm to scale by)
    try:
        Gi_Mp = np.linalg.solve(G, Mp)
        Gi_bp = np.linalg.solve(G, b[passive])
    except np.linalg.LinAlgError:
        raise DynamicSingularityError("dynamic singularity: M_p H_x is singular", mu) from None
    ydd = np.asarray(ydd, float).reshape(-1)
    v = Hy @ ydd - H @ np.asarray(jdqd, float)
    tau = (Ma - Ma @ Hx @ Gi_Mp) @ v - Ma @ Hx @ Gi_bp + b[active]
    xdd = np.linalg.solve(G, -Mp @ Hy @ ydd + Mp @ H @ jdqd - b[passive])
    pdd = np.empty(n)
    pdd[comp], pdd[ctrl] = xdd, ydd
    qdd = H @ (pdd - jdqd)
    return LawOutput(tau, qdd, mu)
