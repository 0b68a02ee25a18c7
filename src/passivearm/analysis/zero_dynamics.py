"""The uncontrolled motion: zero dynamics of a controlled set at a posture (docs/method.md
section 9).

The coupling law fixes the r controlled coordinates y; the arm keeps n - r = p degrees of
freedom, the motion of the passive joints with y held. With y(q) = y* and ydd = 0 the law
(docs/method.md eq 8, stacked form) gives

    [ M_p(q) ] qdd = [ -b_p(q, qd)     ]          tau = M_a(q) qdd + b_a(q, qd)      (ZD)
    [ J_y(q) ]       [ -Jdot_y(q) qd   ]

on the self-motion manifold Y* = {q : y(q) = y*}, of dimension p. Chart: with J0 = J_y(q0)
and N0 (n, p) an orthonormal basis of its null space, q(s) = q0 + N0 s + J0^T lambda(s) with
lambda solved (Newton) so that y(q(s)) = y*; then s = N0^T (q - q0) exactly and the zero
dynamics are the ODE

    s'' = f(s, s') = N0^T qdd(q(s), qd(s, s')),   qd solves [N0^T; J_y(q)] qd = [s'; 0].

Linearised about s = 0 (the posture q0; or, with ``equilibrium=True``, about an
equilibrium s_e, f(s_e, 0) = 0, where the passive joints rest with y held, found by Newton),

    d/dt [ds; ds'] = Z [ds; ds'],    Z = [[0, I], [df/ds, df/ds']]     (2p x 2p)

(central differences, step ``eps``). The eigenvalues of Z classify what the motors cannot
control: ``"divergent"`` if some Re(lambda) > tol (the passive joints fall away from the
posture, e-folding time 1 / Re(lambda): with gravity, an inverted pendulum), ``"oscillatory"``
if a complex pair has Re <= tol (a pendulum the motors do not damp), ``"stable"`` if every
eigenvalue is real and negative, ``"marginal"`` if all are ~0 (no restoring force, e.g. no
gravity on the passive joint). ``tol = 1e-6 max(1, max |lambda|)``.

The torque the motors need: ``hold_torque`` = tau of (ZD) at rest at the posture examined (the
equilibrium if found, else q0), and ``swing`` a short nonlinear run of the ideal closed loop
(perfect model, PID on y, no limits) from rest at q0 over ``horizon`` s: the largest |tau_i| /
limit_i (``torque_ratio``; > 1 means the file's motors cannot follow), the smallest |mu| and
the passive joints' excursion. ``torque_margin`` = 1 - torque_ratio.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from passivearm.control.law import singularity_measure
from passivearm.errors import ConfigError, KinematicSingularityError
from passivearm.model.base import CoordinateSet
from passivearm.sim.saving import SavesFields

#: kinds of zero dynamics
KINDS = ("divergent", "oscillatory", "stable", "marginal")


@dataclass(frozen=True)
class ZeroDynamics(SavesFields):
    """The linearised zero dynamics of one controlled set at one posture (module doc).

    Attributes
    ----------
    controlled : names of y.  q0 : (n,) the posture asked about, rad.
    q_eq : (n,) the equilibrium on the manifold y = y(q0) (q0 itself if it is one; NaN if
        none was found within ``max_shift`` rad).
    eigenvalues : (2p,) complex, 1/s.  kind : one of :data:`KINDS`.
    growth_rate : max Re(lambda), 1/s (> 0: divergent; e-folding time 1 / growth_rate).
    frequencies : (m,) |Im(lambda)| / 2 pi of the oscillatory pairs, Hz.
    drift : (p,) passive joints' acceleration from rest at q0 with y held, rad/s^2
        (0 at an equilibrium).
    measure : mu at q0 (docs/method.md section 5).
    hold_torque : (r,) N m at rest at the posture examined.  torque_limit : (r,) N m.
    torque_ratio : max_i max_t |tau_i| / limit_i over the swing (0 for unlimited motors).
    torque_margin : 1 - torque_ratio.  min_measure : min |mu| over the swing.
    excursion : max |q_p(t) - q_p(0)| over the swing, rad.  horizon : s.
    swing_ok : the swing stayed finite and away from the singularity (|mu| >= 1e-3).

    Saved with ``to_npz(path)`` and read with ``ZeroDynamics.from_npz(path)``.
    """

    controlled: tuple
    q0: np.ndarray
    q_eq: np.ndarray
    eigenvalues: np.ndarray
    kind: str
    growth_rate: float
    frequencies: np.ndarray
    drift: np.ndarray
    measure: float
    hold_torque: np.ndarray
    torque_limit: np.ndarray
    torque_ratio: float
    torque_margin: float
    min_measure: float
    excursion: float
    horizon: float
    swing_ok: bool

    def describe(self) -> str:
        """One line: the kind, rates, margin."""
        if self.kind == "divergent":
            what = (f"divergent: the passive motion grows e-fold every "
                    f"{1 / self.growth_rate:.3g} s")
        elif self.kind == "oscillatory":
            what = (f"oscillatory at {', '.join(f'{f:.3g}' for f in self.frequencies)} Hz "
                    f"(max Re {self.growth_rate:.2g} 1/s)")
        elif self.kind == "stable":
            what = f"stable (slowest decay {-self.growth_rate:.3g} 1/s)"
        else:
            what = "marginal (no restoring force on the passive motion)"
        return (f"{', '.join(self.controlled)}: zero dynamics {what}; |mu| {abs(self.measure):.3g}"
                f"; torque {100 * self.torque_ratio:.0f} % of the limit over {self.horizon:g} s"
                f" (swing {self.excursion:.3g} rad, min |mu| {self.min_measure:.3g})")


class _Manifold:
    """The self-motion manifold y(q) = y* through q0 and the zero dynamics on it."""

    def __init__(self, arm, coords, q0):
        self.arm, self.coords = arm, coords
        self.q0 = np.asarray(q0, float)
        self.ystar = coords.value(self.q0)
        J0 = coords.jacobian(self.q0)
        U, sv, Vt = np.linalg.svd(J0)
        r = J0.shape[0]
        if sv[-1] < 1e-9 * max(1.0, sv[0]):
            raise KinematicSingularityError(
                f"controlled coordinates {list(coords.names)} are dependent at this posture "
                f"(J_y has rank < {r}); choose another set")
        self.J0 = J0
        self.N0 = Vt[r:].T  # (n, p)
        self.p = self.N0.shape[1]
        self.passive = np.array(arm.actuation.passive, dtype=int)
        self.active = np.array(arm.actuation.active, dtype=int)

    def point(self, s):
        """q(s) on the manifold (Newton on lambda); None if it does not converge."""
        q = self.q0 + self.N0 @ s
        lam = np.zeros(self.J0.shape[0])
        for _ in range(30):
            qq = q + self.J0.T @ lam
            res = self.coords.value(qq) - self.ystar
            if np.max(np.abs(res)) < 1e-13:
                return qq
            Jl = self.coords.jacobian(qq) @ self.J0.T
            try:
                lam = lam - np.linalg.solve(Jl, res)
            except np.linalg.LinAlgError:
                return None
        qq = q + self.J0.T @ lam
        return qq if np.max(np.abs(self.coords.value(qq) - self.ystar)) < 1e-10 else None

    def velocity(self, q, sd):
        """qd (n,) tangent to the manifold at q with N0^T qd = sd."""
        A = np.vstack([self.N0.T, self.coords.jacobian(q)])
        return np.linalg.solve(A, np.concatenate([sd, np.zeros(self.J0.shape[0])]))

    def terms(self, q, qd):
        """(M, b, y, J_y, Jdot_y qd) in one engine pass where the arm has one."""
        if hasattr(self.arm, "control_terms"):
            return self.arm.control_terms(self.coords, q, qd)
        M, b = self.arm.mass_and_bias(q, qd)
        return (M, b, *self.coords.evaluate(q, qd))

    def law(self, q, qd, ydd, terms=None):
        """(qdd (n,), tau (r,), mu) of the stacked law at (q, qd) with ydd."""
        M, b, _, Jy, ay = self.terms(q, qd) if terms is None else terms
        p = self.passive
        A = np.vstack([M[p], Jy])
        rhs = np.concatenate([-b[p], ydd - ay])
        qdd = np.linalg.solve(A, rhs)
        tau = M[self.active] @ qdd + b[self.active]
        mu = singularity_measure(M, Jy, passive=p)
        return qdd, tau, mu

    def f(self, s, sd):
        q = self.point(s)
        if q is None:
            raise KinematicSingularityError("the self-motion chart failed (J_y near singular)")
        qd = self.velocity(q, sd)
        qdd, _, _ = self.law(q, qd, np.zeros(self.J0.shape[0]))
        return self.N0.T @ qdd


def _jac(fun, x, eps):
    f0 = fun(x)
    J = np.empty((f0.size, x.size))
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        J[:, i] = (fun(x + e) - fun(x - e)) / (2 * eps)
    return J


def classify(eigenvalues) -> tuple[str, float, np.ndarray]:
    """(kind, growth rate max Re (1/s), oscillation frequencies (Hz)) of Z's eigenvalues."""
    lam = np.asarray(eigenvalues, complex)
    scale = max(1.0, float(np.max(np.abs(lam)))) if lam.size else 1.0
    tol = 1e-6 * scale
    growth = float(np.max(lam.real)) if lam.size else 0.0
    osc = lam[np.abs(lam.imag) > tol]
    freqs = np.unique(np.round(np.abs(osc.imag) / (2 * np.pi), 12))
    if growth > tol:
        kind = "divergent"
    elif osc.size:
        kind = "oscillatory"
    elif np.all(np.abs(lam) <= tol):
        kind = "marginal"
    elif np.all(lam.real < -tol):
        kind = "stable"
    else:
        kind = "marginal"
    return kind, growth, freqs


def zero_dynamics(arm, controlled, q0, *, eps: float = 1e-6, equilibrium: bool = False,
                  max_shift: float = 1.0, horizon: float = 1.0, dt: float = 1e-2,
                  omega: float = 10.0) -> ZeroDynamics:
    """Linearised zero dynamics of ``controlled`` on ``arm`` at ``q0`` (module doc).

    Parameters
    ----------
    arm : an :class:`~passivearm.model.Arm` with passive joints.
    controlled : r coordinate names (one per motor), or a CoordinateSet of the arm (e.g.
        orientation coordinates with their branch ``about`` the posture).
    q0 : (n,) posture, rad (m for slide joints).
    eps : finite-difference step, rad and rad/s.
    equilibrium : linearise about the nearest equilibrium on the manifold y = y(q0) (Newton
        from q0, which may find the unstable one of a pendulum); default False: about q0
        itself, the local behaviour of the passive motion where the task starts (``drift``
        then says how far q0 is from an equilibrium).
    max_shift : largest |s| (rad) accepted for the equilibrium.
    horizon, dt : the swing run from rest at q0, s (0 to skip) and its RK4 step, s.
    omega : PID pole of the swing run's outer loop, rad/s (docs/method.md eq 10).

    Raises
    ------
    KinematicSingularityError
        The controlled coordinates are dependent at q0 (J_y rank-deficient).
    ConfigError
        An arm without passive joints, or the wrong number of coordinates.
    """
    given = controlled if isinstance(controlled, CoordinateSet) else None
    if given is not None:
        controlled = list(given.names)
    names = [controlled] if isinstance(controlled, str) else list(controlled)
    if not arm.actuation.passive:
        raise ConfigError("zero dynamics need passive joints; this arm has none")
    if len(names) != arm.actuation.r:
        raise ConfigError(f"{len(names)} controlled coordinates for {arm.actuation.r} motors; "
                          f"give exactly {arm.actuation.r}")
    coords = given if given is not None else arm.coordinates(names)
    q0 = np.asarray(q0, float)
    man = _Manifold(arm, coords, q0)
    p = man.p
    zero = np.zeros(p)
    qdd0, tau0, mu0 = man.law(q0, np.zeros(arm.n), np.zeros(len(names)))
    drift = qdd0[man.passive]
    s_eq = zero
    q_eq = q0.copy()
    if equilibrium:
        s = zero.copy()
        found = False
        for _ in range(25):
            g = man.f(s, zero)
            if np.max(np.abs(g)) < 1e-9:
                found = True
                break
            try:
                step = np.linalg.lstsq(_jac(lambda x: man.f(x, zero), s, eps), -g,
                                       rcond=None)[0]
            except (np.linalg.LinAlgError, KinematicSingularityError):
                break
            nrm = np.linalg.norm(step)
            if nrm > 0.25:
                step *= 0.25 / nrm
            s = s + step
            if np.linalg.norm(s) > max_shift:
                break
        if found and man.point(s) is not None:
            s_eq, q_eq = s, man.point(s)
        else:
            q_eq = np.full(arm.n, np.nan)
    Fs = _jac(lambda x: man.f(x, zero), s_eq, eps)
    Fsd = _jac(lambda v: man.f(s_eq, v), zero, eps)
    Z = np.block([[np.zeros((p, p)), np.eye(p)], [Fs, Fsd]])
    lam = np.linalg.eigvals(Z)
    kind, growth, freqs = classify(lam)
    qh = q_eq if np.all(np.isfinite(q_eq)) else q0
    _, tau_h, _ = man.law(qh, np.zeros(arm.n), np.zeros(len(names)))
    lim = arm.actuation.torque_limit_array
    ratio, min_mu, exc, ok = _swing(man, q0, horizon, dt, omega, lim, mu0)
    return ZeroDynamics(tuple(names), q0, q_eq, lam, kind, growth, freqs, drift, float(mu0),
                        tau_h, lim, ratio, 1.0 - ratio, min_mu, exc, float(horizon), ok)


def _swing(man, q0, horizon, dt, omega, lim, mu0):
    """The ideal closed loop from rest at q0 (module doc): (torque ratio, min |mu|,
    passive excursion, finite and non-singular)."""
    arm = man.arm
    fin = np.isfinite(lim)
    kp, kv = omega ** 2, 2 * omega

    def acc(q, qd):
        terms = man.terms(q, qd)
        y, Jy = terms[2], terms[3]
        ydd = -kp * (y - man.ystar) - kv * (Jy @ qd)
        return man.law(q, qd, ydd, terms)

    def ratio_of(tau):
        return float(np.max(np.abs(tau[fin]) / lim[fin])) if fin.any() else 0.0

    q, qd = q0.copy(), np.zeros(arm.n)
    _, tau, mu = acc(q, qd)
    worst, min_mu, exc = ratio_of(tau), abs(mu0), 0.0
    steps = int(round(horizon / dt)) if horizon > 0 else 0
    try:
        for _ in range(steps):
            k1 = acc(q, qd)[0]
            k2 = acc(q + 0.5 * dt * qd, qd + 0.5 * dt * k1)[0]
            q2 = q + 0.5 * dt * (qd + 0.5 * dt * k1)
            k3 = acc(q2, qd + 0.5 * dt * k2)[0]
            q3 = q + dt * (qd + 0.5 * dt * k2)
            k4 = acc(q3, qd + dt * k3)[0]
            q = q + dt * qd + dt * dt / 6 * (k1 + k2 + k3)
            qd = qd + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
                return max(worst, np.inf), min_mu, exc, False
            _, tau, mu = acc(q, qd)
            worst = max(worst, ratio_of(tau))
            min_mu = min(min_mu, abs(mu))
            exc = max(exc, float(np.max(np.abs(q[man.passive] - q0[man.passive]))))
            if min_mu < 1e-3 or np.max(np.abs(qd)) > 1e3:
                return worst, min_mu, exc, False
    except (np.linalg.LinAlgError, ArithmeticError, ValueError):
        return np.inf, min_mu, exc, False
    return worst, min_mu, exc, True


__all__ = ["KINDS", "ZeroDynamics", "classify", "zero_dynamics"]
