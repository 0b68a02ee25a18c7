"""Continuous and discrete dynamics of any arm the symbolic model supports, linearised by AD.

With the joints split into the locked ones L (brakes engaged, held at q_L, qd_L = 0) and the
free ones f (every motor and every released passive joint), the state and its dynamics are

    x = (q_f, qd_f)                        (2 n_f,)  rad, rad/s (m, m/s on slides)
    xdot = f(x, u) = (qd_f, M_ff^-1 (S_f u - b_f(q, qd)))                      (1, free rows)

with u (r,) the motor torques only (N m; N on a slide motor), S (n, r) the motors' columns of
the identity, M, b of :func:`passivearm.model.symbolic.symbolic_arm` at q = (q_f, q_L),
qd = (qd_f, 0): the brake-constrained plant that :mod:`passivearm.sim.dynamics` integrates
(the brake supplies whatever torque holds L). The discrete map of a control period dt,

    x_k+1 = Phi(x_k, u_k)   ``substeps`` classical RK4 steps of h = dt / substeps, u held,

is the simulator's sample and hold. Their Jacobians, by CasADi's automatic differentiation,

    A_c = df/dx (2 n_f, 2 n_f),  B_c = df/du (2 n_f, r);  A = dPhi/dx,  B = dPhi/du,

are what LQR and TVLQR (:mod:`passivearm.control.lqr`) need. An equilibrium (q*, qd = 0) is
held by u* = b_a(q*, 0) (the motors' rows of eq 1 at rest) when every free passive joint's
b_p(q*, 0) is zero; the locked joints take tau_L = b_L(q*, 0) from their brakes
(:meth:`ArmDynamics.equilibrium`).

Not modelled here: the joint stops of a URDF/MJCF arm (the simulator's inelastic stop is not
smooth), brake impacts (a change of the locked set is a new :class:`ArmDynamics`), and the
derivative of Coulomb friction sgn(qd) at qd = 0 (taken as zero; tanh(qd / v) where v > 0 is
smooth). Tests pin f, Phi, A and B to central differences of the simulator's plant
(tests/model/test_linearise.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import casadi as ca
import numpy as np

from passivearm._checks import real_array, real_number
from passivearm.errors import ActuationError, ConfigError, InputError, NotAnEquilibriumError


class Equilibrium(NamedTuple):
    """A held posture (:meth:`ArmDynamics.equilibrium`): x (2 n_f,) the state (q_f, 0),
    u (r,) the motor torques that hold it (N m), brake (n_L,) the locked joints' brake
    torques (N m), residual (number of free passive joints,) their b_p(q, 0) (N m, within the
    tolerance)."""

    x: np.ndarray
    u: np.ndarray
    brake: np.ndarray
    residual: np.ndarray


def _lock_mask(arm, locked) -> np.ndarray:
    """(n,) bool from None, a bool mask, or joint names / indices (as the simulator reads its
    ``locked``); only joints with a brake."""
    n = arm.n
    if isinstance(locked, (str, int, np.integer)) and not isinstance(locked, bool):
        locked = [locked]
    if locked is None:
        mask = np.zeros(n, np.bool_)
    elif np.asarray(locked).dtype == np.bool_:
        mask = np.array(locked, dtype=np.bool_)
        if mask.shape != (n,):
            raise InputError(f"locked has shape {mask.shape}; give {n} booleans or joint names")
    else:
        mask = np.zeros(n, np.bool_)
        for j in locked:
            mask[arm.joint_index(j)] = True
    bad = [arm.joint_names[i] for i in np.flatnonzero(mask) if i not in arm.actuation.brakes]
    if bad:
        raise ActuationError(f"joints {bad} have no brake to lock; brakes: "
                             f"{[arm.joint_names[i] for i in arm.actuation.brakes]}")
    return mask


class ArmDynamics:
    """The dynamics of one arm with one brake state, in CasADi (module doc).

    >>> dyn = arm_dynamics(arm)                       # brakes released
    >>> eq = dyn.equilibrium([np.pi / 2, 0, 0])       # upright: x*, u*
    >>> A, B = dyn.discrete_jacobians(eq.x, eq.u, dt=0.01, substeps=4)

    Attributes
    ----------
    arm : the arm.  locked : (n,) bool, the locked joints.  q_locked : (n_L,) their angles.
    free : (n_f,) indices of the free joints.  nx = 2 n_f.  nu = r (motors).
    angle_rows : (k,) state rows that are hinge angles (wrapped in errors, :meth:`error`).
    f : casadi.Function (x, u) -> xdot.
    """

    def __init__(self, arm, locked=None, q_locked=None):
        from passivearm.model.symbolic.model import symbolic_arm

        self.arm = arm
        n = arm.n
        self.locked = _lock_mask(arm, locked)
        self.free = np.flatnonzero(~self.locked)
        nf = self.free.size
        if self.locked.any():
            if q_locked is None:
                raise ConfigError("brakes are locked: give q_locked, the joint angles (n,) at "
                                  "which they hold (the free joints' entries are ignored)")
            ql = real_array("q_locked", q_locked, (n,))[self.locked]
        else:
            ql = np.zeros(0)
        self.q_locked = np.array(ql, dtype=float)
        act = arm.actuation
        self.nx, self.nu = 2 * nf, act.r
        kinds = arm.joint_kinds
        self.angle_rows = np.array([k for k, j in enumerate(self.free) if kinds[j] == "hinge"],
                                   dtype=np.int64)
        sa = symbolic_arm(arm)
        x = ca.SX.sym("x", self.nx)
        u = ca.SX.sym("u", self.nu)
        q, qd = self._joint_expr(x)
        M = ca.substitute(sa.M, ca.vertcat(sa.q, sa.qd), ca.vertcat(q, qd))
        b = ca.substitute(sa.b, ca.vertcat(sa.q, sa.qd), ca.vertcat(q, qd))
        S = np.zeros((n, self.nu))
        S[list(act.active), range(self.nu)] = 1.0
        fr = [int(i) for i in self.free]
        rhs = ca.mtimes(ca.DM(S[fr, :]), u) - b[fr]
        qdd = ca.solve(M[fr, fr], rhs)
        self.f = ca.Function("f", [x, u], [ca.vertcat(x[nf:], qdd)], ["x", "u"], ["xdot"])
        self._AB_c = ca.Function("AB_c", [x, u], [ca.jacobian(self.f(x, u), x),
                                                  ca.jacobian(self.f(x, u), u)])
        # M and b at any joint state, for the equilibria (rest: qd = 0)
        self._Mb = ca.Function("Mb", [sa.q, sa.qd], [ca.densify(sa.M), ca.densify(sa.b)])
        self._maps: dict = {}  # (dt, substeps) -> (Phi, AB): private cache, same numbers

    def _joint_expr(self, x):
        """(q (n,), qd (n,)) SX of the state x: the locked joints at q_L, at rest."""
        n, nf = self.arm.n, self.free.size
        q: dict[int, ca.SX] = {}  # joint -> its SX (the free and the locked joints: all n)
        qd: dict[int, ca.SX] = {}
        for k, j in enumerate(self.free):
            q[int(j)], qd[int(j)] = x[k], x[nf + k]
        for k, j in enumerate(np.flatnonzero(self.locked)):
            q[int(j)], qd[int(j)] = ca.SX(float(self.q_locked[k])), ca.SX(0.0)
        return ca.vertcat(*(q[j] for j in range(n))), ca.vertcat(*(qd[j] for j in range(n)))

    # -- states ------------------------------------------------------------------------------
    def state(self, q, qd=None) -> np.ndarray:
        """x = (q_f, qd_f) (2 n_f,) of a joint state q, qd (n,) (qd default zero)."""
        q, qd = self.arm.check_state(q, qd)
        return np.concatenate([q[self.free], qd[self.free]])

    def joint_state(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(q (n,), qd (n,)) of a state x (2 n_f,): the locked joints at q_L, at rest."""
        x = self._x(x)
        nf = self.free.size
        q = np.zeros(self.arm.n)
        qd = np.zeros(self.arm.n)
        q[self.free], qd[self.free] = x[:nf], x[nf:]
        q[self.locked] = self.q_locked
        return q, qd

    def error(self, x, x_ref) -> np.ndarray:
        """x - x_ref (2 n_f,) with the hinge angles' differences wrapped to [-pi, pi)."""
        e = np.asarray(x, dtype=float) - np.asarray(x_ref, dtype=float)
        r = self.angle_rows
        e[r] = (e[r] + math.pi) % (2 * math.pi) - math.pi
        return e

    def _x(self, x) -> np.ndarray:
        return real_array("x", x, (self.nx,))

    def _u(self, u) -> np.ndarray:
        return real_array("u", u, (self.nu,), allow_scalar=True)

    # -- continuous ----------------------------------------------------------------------------
    def xdot(self, x, u) -> np.ndarray:
        """f(x, u) (2 n_f,) (module doc)."""
        return np.array(self.f(self._x(x), self._u(u))).ravel()

    def jacobians(self, x, u) -> tuple[np.ndarray, np.ndarray]:
        """(A_c = df/dx (2 n_f, 2 n_f), B_c = df/du (2 n_f, r)) at (x, u), by AD."""
        A, B = self._AB_c(self._x(x), self._u(u))
        return np.array(A), np.array(B)

    # -- discrete ------------------------------------------------------------------------------
    def discrete(self, dt: float, substeps: int = 1) -> ca.Function:
        """casadi.Function (x, u) -> x_next: ``substeps`` RK4 steps of dt / substeps s with u
        held (module doc); built once per (dt, substeps)."""
        return self._map(dt, substeps)[0]

    def _map(self, dt, substeps):
        dt = real_number("dt", dt, positive=True)
        if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) \
                or substeps < 1:
            raise ConfigError(f"substeps = {substeps!r} must be a whole number >= 1")
        key = (float(dt), int(substeps))
        if key not in self._maps:
            h = key[0] / key[1]
            x = ca.MX.sym("x", self.nx)
            u = ca.MX.sym("u", self.nu)
            f = self.f
            xn = x
            for _ in range(key[1]):
                k1 = f(xn, u)
                k2 = f(xn + 0.5 * h * k1, u)
                k3 = f(xn + 0.5 * h * k2, u)
                k4 = f(xn + h * k3, u)
                xn = xn + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
            Phi = ca.Function("Phi", [x, u], [xn], ["x", "u"], ["x_next"])
            AB = ca.Function("AB", [x, u], [ca.jacobian(xn, x), ca.jacobian(xn, u)],
                             ["x", "u"], ["A", "B"])
            if self.nx <= 8:  # small arms: one straight-line SX graph evaluates faster
                Phi, AB = Phi.expand(), AB.expand()
            self._maps[key] = (Phi, AB)
        return self._maps[key]

    def step(self, x, u, dt: float, substeps: int = 1) -> np.ndarray:
        """Phi(x, u) (2 n_f,): one control period of dt s (module doc)."""
        return np.array(self._map(dt, substeps)[0](self._x(x), self._u(u))).ravel()

    def discrete_jacobians(self, x, u, dt: float,
                           substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(A = dPhi/dx (2 n_f, 2 n_f), B = dPhi/du (2 n_f, r)) at (x, u), by AD."""
        A, B = self._map(dt, substeps)[1](self._x(x), self._u(u))
        return np.array(A), np.array(B)

    def rollout(self, x0, U, dt: float, substeps: int = 1) -> np.ndarray:
        """X (N + 1, 2 n_f): x_0 = x0 and x_k+1 = Phi(x_k, U[k]) for U (N, r) N m, the open
        loop on the map (a nominal for TVLQR)."""
        x0 = self._x(x0)
        U = np.asarray(U, dtype=float)
        if U.ndim == 1 and self.nu == 1:
            U = U[:, None]
        N = U.shape[0] if U.ndim == 2 else -1
        if N < 1:
            raise InputError(f"U has shape {U.shape}; it must be (N, {self.nu}) with N >= 1")
        U = real_array("U", U, (N, self.nu))
        Phi = self._map(dt, substeps)[0]
        X = np.array(Phi.mapaccum(N)(x0, U.T)).T
        return np.vstack([x0, X])

    def jacobians_along(self, X, U, dt: float,
                        substeps: int = 1) -> tuple[np.ndarray, np.ndarray]:
        """(A_k (N, 2 n_f, 2 n_f), B_k (N, 2 n_f, r)) of Phi at the N pairs (X[k], U[k]),
        X (N, 2 n_f) (or (N + 1, ...): the last row is not used), U (N, r); one mapped call."""
        U = np.asarray(U, dtype=float)
        if U.ndim == 1 and self.nu == 1:
            U = U[:, None]
        N = U.shape[0] if U.ndim == 2 else -1
        U = real_array("U", U, (N, self.nu))
        X = np.asarray(X, dtype=float)
        if X.ndim != 2 or X.shape[0] not in (N, N + 1) or N < 1:
            raise InputError(f"X has shape {X.shape}; it must be ({N} or {N + 1}, {self.nx})")
        X = real_array("X", X[:N], (N, self.nx))
        AB = self._map(dt, substeps)[1]
        A, B = AB.map(N)(X.T, U.T)
        A = np.array(A).reshape(self.nx, N, self.nx).transpose(1, 0, 2)
        B = np.array(B).reshape(self.nx, N, self.nu).transpose(1, 0, 2)
        return A, B

    # -- equilibria ----------------------------------------------------------------------------
    def equilibrium(self, q, *, tol: float = 1e-8) -> Equilibrium:
        """The torque that holds the posture q (n,) at rest (module doc): u* = b_a(q, 0),
        brake = b_L(q, 0). The locked joints' entries of q must be their q_L.

        Raises :class:`NotAnEquilibriumError` if a free passive joint needs |b_p(q, 0)| > tol
        N m (nothing can hold it there), :class:`ConfigError` if q moves a locked joint."""
        arm = self.arm
        q, _ = arm.check_state(q)
        tol = real_number("tol", tol, positive=True)
        if self.locked.any():
            off = np.abs(q[self.locked] - self.q_locked)
            if off.max() > 1e-12 * (1.0 + np.abs(self.q_locked).max()):
                raise ConfigError(f"q moves locked joints {self._names(self.locked)} away "
                                  f"from q_locked {self.q_locked.tolist()}; build the dynamics "
                                  "at this posture (arm_dynamics(arm, locked, q_locked=q))")
        _, b = self._Mb(q, np.zeros(arm.n))
        g = np.array(b).ravel()
        act = list(arm.actuation.active)
        free_passive = np.array([j for j in self.free if j in arm.actuation.passive], int)
        res = g[free_passive]
        bad = np.abs(res) > tol
        if bad.any():
            which = ", ".join(f"{arm.joint_names[j]} {g[j]:.3g}"
                              for j in free_passive[bad])
            raise NotAnEquilibriumError(
                f"passive joints need torque to hold this posture (N m: {which}) and have no "
                "motor or locked brake; choose a posture where their gravity torque is zero "
                "(e.g. the links above them vertical) or lock their brakes")
        x = self.state(q)
        return Equilibrium(x, g[act].copy(), g[self.locked].copy(), res)

    def _names(self, mask):
        return [self.arm.joint_names[i] for i in np.flatnonzero(mask)]

    def __repr__(self):
        lk = self._names(self.locked)
        return f"ArmDynamics({self.arm!r}, nx={self.nx}, nu={self.nu}, locked={lk})"


def arm_dynamics(arm, locked=None, q_locked=None) -> ArmDynamics:
    """The :class:`ArmDynamics` of a PlanarArm, UrdfArm or MjcfArm (module doc).

    Parameters
    ----------
    arm : the arm (its actuation: motors, passive joints, brakes).
    locked : the joints whose brakes are engaged: (n,) bool, or joint names / indices;
        default none (every brake released).
    q_locked : (n,) joint angles at which the locked joints are held (rad; the free joints'
        entries are ignored); needed when a brake is locked.

    Raises :class:`~passivearm.errors.UnsupportedArmError` for an arm the symbolic model does
    not support, :class:`~passivearm.errors.ActuationError` for a lock on a joint without a
    brake.
    """
    return ArmDynamics(arm, locked, q_locked)
