"""LQR at an equilibrium and finite-horizon TVLQR along a trajectory, for any arm the symbolic
model supports, as controllers of the project's interface (:mod:`passivearm.control.interface`).

On the discrete map of one control period (:mod:`passivearm.model.symbolic.linearise`:
x = (q_f, qd_f) the free joints' state, u (r,) the motor torques, x_k+1 = Phi(x_k, u_k), A, B
its Jacobians by AD), with the cost sum_k e_k^T Q e_k + du_k^T R du_k:

LQR (infinite horizon) at an equilibrium (x*, u*) with A, B at it: the discrete algebraic
Riccati equation (scipy's ``solve_discrete_are``)

    P = A^T P A - A^T P B (R + B^T P B)^-1 B^T P A + Q,    K = (R + B^T P B)^-1 B^T P A   (r, 2 n_f)

TVLQR (finite horizon) along a nominal (x_k, u_k), k < N, with A_k, B_k at each pair, backwards
from the terminal cost P_N (given, or an LQR's P):

    K_k = (R + B_k^T P_k+1 B_k)^-1 B_k^T P_k+1 A_k,    P_k = Q + A_k^T P_k+1 (A_k - B_k K_k)

Both command u = clip(u_ref - K e, +-limit), e = x - x_ref with the hinge angles' differences
wrapped to [-pi, pi), clipped to the motors' torque limits (so the torque is bounded; a
non-finite state is :class:`~passivearm.errors.NonFiniteError`, never a NaN torque). TVLQR
uses the pair of the period k = floor((t - t0) / dt) and after the horizon hands over to the
``final`` controller (an :class:`LQR`) or keeps the last period's law.

The controllers run in :func:`passivearm.simulate` (``dt_control`` = the ``dt`` they were built
for), on MuJoCo and on hardware like any other. Memory (:class:`LQRMemory`) is explicit: the
period's index and its cost-to-go e^T P e, so a supervisor can switch on it.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from passivearm._checks import real_array, real_number
from passivearm.control.interface import ControlOutput
from passivearm.errors import ActuationError, ConfigError, InputError, PlanningError
from passivearm.kernels.limits import clip_torque

if TYPE_CHECKING:  # casadi behind linearise: imported when a controller is built (_dynamics)
    from passivearm.model.base import Arm
    from passivearm.model.symbolic.linearise import ArmDynamics


class LQRMemory(NamedTuple):
    """Memory of :class:`LQR` and :class:`TVLQR`: k the period's index of the last step (-1
    before the first; always 0 for LQR, N for TVLQR's ``final``), cost the cost-to-go
    e^T P_k e of the last step (NaN before the first)."""

    k: int
    cost: float

    @classmethod
    def fresh(cls) -> LQRMemory:
        return cls(-1, math.nan)


def dlqr(A, B, Q, R) -> tuple[np.ndarray, np.ndarray]:
    """(K (m, n), P (n, n)) of the discrete infinite-horizon LQR of (A (n, n), B (n, m)) with
    weights Q (n, n), R (m, m) (module doc); :class:`PlanningError` if the pair cannot be
    stabilised (no stabilising solution of the Riccati equation)."""
    from scipy.linalg import solve_discrete_are

    A, B = np.asarray(A, float), np.asarray(B, float)
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    why = ""
    try:
        P = solve_discrete_are(A, B, Q, R)
        K = np.linalg.solve(R + B.T @ P @ B, B.T @ P @ A)
        rho = float(np.abs(np.linalg.eigvals(A - B @ K)).max())
        if not rho < 1.0 - 1e-9:
            why = f"the closed loop's largest |pole| is {rho:.9g}"
    except (np.linalg.LinAlgError, ValueError) as exc:
        why = str(exc).rstrip(".")
    if why:
        raise PlanningError(f"no LQR here: the Riccati equation has no stabilising solution "
                            f"({why}); the motors cannot stabilise this linearisation (a mode "
                            "they do not reach); choose another posture, actuation or brake state")
    return K, 0.5 * (P + P.T)


def tvlqr_gains(A, B, Q, R, P_final) -> tuple[np.ndarray, np.ndarray]:
    """(K_k (N, m, n), P_k (N + 1, n, n)) of the finite-horizon TVLQR along A_k (N, n, n),
    B_k (N, n, m), from P_N = ``P_final`` (n, n), the Riccati recursion of the module doc."""
    A, B = np.asarray(A, float), np.asarray(B, float)
    Q, R = np.asarray(Q, float), np.asarray(R, float)
    N, n, m = B.shape
    Ks = np.empty((N, m, n))
    Ps = np.empty((N + 1, n, n))
    P = np.asarray(P_final, float)
    Ps[N] = P
    for k in range(N - 1, -1, -1):
        Ak, Bk = A[k], B[k]
        Kk = np.linalg.solve(R + Bk.T @ P @ Bk, Bk.T @ P @ Ak)
        P = Q + Ak.T @ P @ (Ak - Bk @ Kk)
        P = 0.5 * (P + P.T)
        Ks[k], Ps[k] = Kk, P
    return Ks, Ps


def _weights(name, W, size, default) -> np.ndarray:
    """A weight matrix (size, size): None (default * I), a vector (its diagonal) or a matrix;
    symmetric, positive semidefinite (R: definite)."""
    if W is None:
        return default * np.eye(size)
    W = real_array(name, W)
    if W.ndim == 1 and W.shape == (size,) or W.ndim == 0:
        W = np.diag(np.broadcast_to(W, (size,)).astype(float))
    if W.shape != (size, size):
        raise InputError(f"{name} has shape {W.shape}; give ({size},) diagonal weights or a "
                         f"({size}, {size}) matrix")
    if not np.allclose(W, W.T, rtol=1e-12, atol=1e-12 * max(1.0, float(np.abs(W).max()))):
        raise ConfigError(f"{name} must be symmetric; give diagonal weights or W = W^T")
    ev = np.linalg.eigvalsh(0.5 * (W + W.T))
    if name == "R" and ev.min() <= 0:
        raise ConfigError(f"R must be positive definite (smallest eigenvalue {ev.min():.3g}); "
                          "give every motor a positive torque weight")
    if ev.min() < -1e-12 * max(1.0, float(ev.max())):
        raise ConfigError(f"{name} must be positive semidefinite (smallest eigenvalue "
                          f"{ev.min():.3g}); give weights >= 0")
    return 0.5 * (W + W.T)


def _dynamics(arm, dynamics, locked, q_locked):
    from passivearm.model.symbolic.linearise import ArmDynamics, arm_dynamics

    if dynamics is not None:
        if not isinstance(dynamics, ArmDynamics):
            raise InputError(f"dynamics = {dynamics!r} must be an ArmDynamics "
                             "(passivearm.model.symbolic.linearise.arm_dynamics)")
        if dynamics.arm is not arm:
            raise ConfigError("dynamics was built for another arm; build it for this one")
        return dynamics
    return arm_dynamics(arm, locked, q_locked)


def _substeps(substeps) -> int:
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise ConfigError(f"substeps = {substeps!r} must be a whole number >= 1")
    return int(substeps)


class _LinearFeedback:
    """What LQR and TVLQR share: the state from the sensed q, qd, the brake check, the
    wrapped error, the clip."""

    arm: Arm
    dynamics: ArmDynamics

    def _setup(self, arm, dynamics, dt, substeps, Q, R):
        """What LQR and TVLQR check and keep alike: the arm, its dynamics, the motors, the
        control period dt (s) and its RK4 substeps, the weights Q and R."""
        self.arm = arm
        self.dynamics = dynamics
        act = arm.actuation
        self.r = act.r
        self._tmax = act.torque_limit_array
        self._idx = np.arange(self.r, dtype=np.int64)
        self.dt = real_number("dt", dt, positive=True)
        self.substeps = _substeps(substeps)
        self.Q = _weights("Q", Q, dynamics.nx, 1.0)
        self.R = _weights("R", R, dynamics.nu, 1.0)

    def reset(self) -> LQRMemory:
        """Fresh memory (:class:`LQRMemory`: no step yet)."""
        return LQRMemory.fresh()

    def _state(self, q, qd, locked) -> np.ndarray:
        dyn = self.dynamics
        if locked is not None:
            lk = np.asarray(locked, dtype=bool)
            if lk.shape != dyn.locked.shape or np.any(lk != dyn.locked):
                names = self.arm.joint_names
                raise ActuationError(
                    f"{type(self).__name__} was built with brakes locked on "
                    f"{[names[i] for i in np.flatnonzero(dyn.locked)]} but the plant has them "
                    f"on {[names[i] for i in np.flatnonzero(lk)]}; build it with that brake "
                    "state (locked=...)")
        return dyn.state(q, qd)  # NonFiniteError / InputError for a bad state

    def _law(self, x, x_ref, u_ref, K, P) -> tuple[np.ndarray, float]:
        e = self.dynamics.error(x, x_ref)
        u = u_ref - K @ e
        out = np.empty(self.r)
        clip_torque(u, self._tmax, self._idx, out)
        return out, float(e @ P @ e)


class LQR(_LinearFeedback):
    """Infinite-horizon discrete LQR at an equilibrium posture (module doc):
    u = clip(u* - K wrap(x - x*), +-limit), K of the map of one control period dt.

    >>> ctrl = LQR(arm, q_up, dt=1e-3)          # q_up (n,) a posture the motors can hold
    >>> run = pa.simulate(arm, ctrl, q0=q_up + 0.05, duration=3.0, dt_control=1e-3)

    Parameters
    ----------
    arm : PlanarArm, UrdfArm or MjcfArm.  q : (n,) the equilibrium posture (rad; at rest).
    Q : (2 n_f,) or (2 n_f, 2 n_f) state weights (default identity).  R : (r,) or (r, r)
        torque weights (default identity).  dt : control period, s (the simulator's
        ``dt_control``).  substeps : RK4 steps per period (the simulator's).
    locked : brakes engaged during balancing ((n,) bool or joint names; held at q).
    dynamics : an :class:`~passivearm.model.symbolic.linearise.ArmDynamics` of ``arm`` to
        reuse (instead of ``locked``).  tol : N m, the passive joints' torque at q that still
        counts as zero.

    Attributes
    ----------
    x_goal (2 n_f,), u_goal (r,) N m: the equilibrium.  A, B: the linearisation there.
    K (r, 2 n_f), P (2 n_f, 2 n_f).  poles: eigenvalues of A - B K (all inside the unit
    circle). Raises :class:`~passivearm.errors.NotAnEquilibriumError` if the posture cannot
    be held, :class:`~passivearm.errors.PlanningError` if it cannot be stabilised.
    """

    def __init__(self, arm, q, *, Q=None, R=None, dt: float = 1e-3, substeps: int = 1,
                 locked=None, dynamics=None, tol: float = 1e-8):
        q = real_array("q", q, (arm.n,))
        dyn = _dynamics(arm, dynamics, locked, q)
        self._setup(arm, dyn, dt, substeps, Q, R)
        eq = dyn.equilibrium(q, tol=tol)
        self.x_goal, self.u_goal = eq.x, eq.u
        if np.any(np.abs(self.u_goal) > self._tmax):
            raise ConfigError(
                f"holding this posture needs motor torques {np.round(self.u_goal, 4).tolist()}"
                f" N m beyond the limits {self._tmax.tolist()}; choose another posture")
        self.A, self.B = dyn.discrete_jacobians(eq.x, eq.u, self.dt, self.substeps)
        self.K, self.P = dlqr(self.A, self.B, self.Q, self.R)
        self.poles = np.linalg.eigvals(self.A - self.B @ self.K)

    def compute(self, t: float, q, qd, memory: LQRMemory | None = None, locked=None,
                saturated: bool = False) -> ControlOutput:
        """tau (r,) N m = clip(u* - K wrap(x - x*)) on the sensed q, qd (n,) (class doc);
        memory (0, e^T P e); mu NaN (the LQR has no singularity measure)."""
        x = self._state(q, qd, locked)
        u, cost = self._law(x, self.x_goal, self.u_goal, self.K, self.P)
        return ControlOutput(u, LQRMemory(0, cost), math.nan)

    def cost_to_go(self, q, qd) -> float:
        """e^T P e (dimensionless with the weights' units) of the joint state q, qd (n,)."""
        e = self.dynamics.error(self.dynamics.state(q, qd), self.x_goal)
        return float(e @ self.P @ e)

    def __repr__(self):
        return (f"LQR({getattr(self.arm, 'name', type(self.arm).__name__)}, "
                f"q={np.round(self.dynamics.joint_state(self.x_goal)[0], 6).tolist()}, "
                f"dt={self.dt:g})")


class TVLQR(_LinearFeedback):
    """Finite-horizon discrete TVLQR along a nominal trajectory (module doc):
    u = clip(u_k - K_k wrap(x - x_k), +-limit) in period k = floor((t - t0) / dt).

    >>> dyn = arm_dynamics(arm)
    >>> X = dyn.rollout(x0, U, dt)                     # or an optimised trajectory
    >>> ctrl = TVLQR(arm, X, U, dt=dt, final=LQR(arm, q_goal, dt=dt))

    Parameters
    ----------
    arm : the arm.  X : (N + 1, 2 n_f) nominal states x_k = (q_f, qd_f) at t0 + k dt.
    U : (N, r) nominal motor torques (N m), held over each period.
    Q, R : weights as for :class:`LQR`.  Qf : terminal weight P_N (default ``final.P`` when a
        ``final`` LQR is given, else Q).  final : an :class:`LQR` of the same arm and brake
        state that takes over after the horizon (t >= t0 + N dt); default none (the last
        period's law continues).  dt, substeps : the control period and its RK4 steps.
        t0 : s, time of x_0.  locked, dynamics : as for :class:`LQR` (q_locked: the joint
        angles the locked brakes hold).

    Attributes
    ----------
    X, U, K (N, r, 2 n_f), P (N + 1, 2 n_f, 2 n_f), A (N, ...), B (N, ...).
    """

    def __init__(self, arm, X, U, *, Q=None, R=None, Qf=None, final: LQR | None = None,
                 dt: float = 1e-3, substeps: int = 1, t0: float = 0.0, locked=None,
                 q_locked=None, dynamics=None):
        dyn = _dynamics(arm, dynamics, locked, q_locked)
        self._setup(arm, dyn, dt, substeps, Q, R)
        self.t0 = real_number("t0", t0)
        U = np.asarray(U, dtype=float)
        if U.ndim == 1 and dyn.nu == 1:
            U = U[:, None]
        if U.ndim != 2 or U.shape[0] < 1:
            raise InputError(f"U has shape {U.shape}; it must be (N, {dyn.nu}) with N >= 1")
        N = U.shape[0]
        self.U = real_array("U", U, (N, dyn.nu))
        self.X = real_array("X", X, (N + 1, dyn.nx))
        self.N = N
        if final is not None:
            if not isinstance(final, LQR):
                raise InputError(f"final = {final!r} must be an LQR")
            if final.arm is not arm or np.any(final.dynamics.locked != dyn.locked):
                raise ConfigError("final must be an LQR of the same arm and brake state")
            if not math.isclose(final.dt, self.dt, rel_tol=1e-12):
                raise ConfigError(f"final runs at dt = {final.dt:g} s, not {self.dt:g} s")
        self.final = final
        if Qf is not None:
            P_N = _weights("Qf", Qf, dyn.nx, 1.0)
        else:
            P_N = final.P if final is not None else self.Q
        self.A, self.B = dyn.jacobians_along(self.X, self.U, self.dt, self.substeps)
        self.K, self.P = tvlqr_gains(self.A, self.B, self.Q, self.R, P_N)

    def index(self, t: float) -> int:
        """k = floor((t - t0) / dt) (a tolerance of 1e-9 periods for the instants' rounding),
        0 before t0; N from the end of the horizon."""
        k = math.floor((float(t) - self.t0) / self.dt + 1e-9)
        return min(max(k, 0), self.N)

    def compute(self, t: float, q, qd, memory: LQRMemory | None = None, locked=None,
                saturated: bool = False) -> ControlOutput:
        """tau (r,) N m of period k (class doc); memory (k, e^T P_k e); mu NaN."""
        x = self._state(q, qd, locked)
        k = self.index(t)
        if k >= self.N and self.final is not None:
            f = self.final
            u, cost = self._law(x, f.x_goal, f.u_goal, f.K, f.P)
            return ControlOutput(u, LQRMemory(self.N, cost), math.nan)
        k = min(k, self.N - 1)
        u, cost = self._law(x, self.X[k], self.U[k], self.K[k], self.P[k])
        return ControlOutput(u, LQRMemory(k, cost), math.nan)

    @property
    def horizon(self) -> float:
        """N dt, s."""
        return self.N * self.dt

    def __repr__(self):
        return (f"TVLQR({getattr(self.arm, 'name', type(self.arm).__name__)}, N={self.N}, "
                f"dt={self.dt:g}, final={'LQR' if self.final is not None else None})")
