"""The plant with hardware effects: stick-slip friction, finite and delayed brakes, actuator
lag, ripple and reflected rotor inertia, disturbances (models in :mod:`passivearm.sim.effects`,
docs/method.md section 12).

State beyond (q, qd): the actuator outputs a (r,), which joints stick (a sticking joint and a
joint held by an ideal brake are constraints, docs/method.md section 8), the slip direction of
every joint, the brakes' engaged states and their pending (delayed) commands.

One integrator step of length h (the modes fixed during it)::

    1. modes: every joint with friction or an engaged finite brake and qd_i = 0 sticks; the
       torque that holds the sticking joints, tau_c = (M qdd + b - tau)_L with qdd of the
       constrained system, is checked against each joint's static limit S_i (static friction
       plus the engaged brake's holding torque); while some |tau_c,i| > S_i, the joint with
       the largest excess breaks away in the direction -sgn(tau_c,i) and tau_c is recomputed.
    2. RK4 of  (M + diag(N^2 J_r)) qdd + b + D qd + s K(|qd|) = tau(t) + tau_ext,
       qd_L = qdd_L = 0, with s the slip direction (fixed over the step), K the kinetic
       friction (Stribeck plus the engaged brake's kinetic torque), tau(t) the actuator's
       lagged output a(t) = u + (a_0 - u) exp(-t / T) plus ripple, tau_ext the disturbance.
    3. a slipping joint whose velocity reached zero (qd_i s_i <= 0) sticks: the impact of
       docs/method.md section 8 on the new constrained set (qd_i = 0, the free rows' momentum
       kept).

This is the readable path; :mod:`passivearm.sim.rollout` runs the same steps compiled.
"""

from __future__ import annotations

import math

import numpy as np

from passivearm.errors import ActuationError, NonFiniteError
from passivearm.sim.dynamics import constrained_qdd, impact_velocity
from passivearm.sim.effects import Effects, disturbance_map, stribeck


class EffectPlant:
    """Integrates ``arm`` with the plant-side parts of ``effects`` (module doc).

    Parameters
    ----------
    arm : the plant.  effects : :class:`~passivearm.sim.effects.Effects`.
    """

    def __init__(self, arm, effects: Effects):
        self.arm = arm
        n, r = arm.n, arm.actuation.r
        self.n, self.r = n, r
        self.active = np.array(arm.actuation.active, dtype=np.int64)
        brakes = np.array(arm.actuation.brakes, dtype=np.int64)
        self.brakes = brakes
        # friction per joint
        fr = effects.friction.arrays(n) if effects.friction is not None else None
        z = np.zeros(n)
        self.D = fr["viscous"] if fr else z.copy()
        self.Fc = fr["coulomb"] if fr else z.copy()
        self.Fs = fr["static"] if fr else z.copy()
        self.vs = fr["stribeck_velocity"] if fr else z.copy()
        # brakes per joint (inf holding = ideal)
        self.H = np.full(n, math.inf)
        self.Hk = np.full(n, math.inf)
        self.t_engage = np.zeros(n)
        self.t_release = np.zeros(n)
        if effects.brake is not None and brakes.size:
            b = effects.brake.arrays(brakes.size)
            self.H[brakes] = b["holding_torque"]
            self.Hk[brakes] = b["kinetic_torque"]
            self.t_engage[brakes] = b["engage_delay"]
            self.t_release[brakes] = b["release_delay"]
        # actuator per motor
        act = effects.actuator.arrays(r) if effects.actuator is not None else None
        self.lag = act["lag"] if act else np.zeros(r)
        self.ripple = act["ripple"] if act else np.zeros(r)
        self.ripple_k = (act["ripple_cycles"] * act["gear"]) if act else np.zeros(r)
        self.ripple_phase = act["ripple_phase"] if act else np.zeros(r)
        self.J_extra = np.zeros(n)
        if act:
            self.J_extra[self.active] = act["gear"] ** 2 * act["rotor_inertia"]
        self.dist = disturbance_map(arm, effects.disturbances)
        self._has_lag = bool(np.any(self.lag > 0))
        self._has_ripple = bool(np.any(self.ripple != 0))
        self._has_rotor = bool(np.any(self.J_extra != 0))
        self._has_visc = bool(np.any(self.D != 0))
        self._has_stribeck = bool(np.any((self.vs > 0) & (self.Fs != self.Fc)))
        self._vs_safe = np.where(self.vs > 0, self.vs, 1.0)
        self._lag_safe = np.where(self.lag > 0, self.lag, 1.0)
        self._A = np.empty((n, n))
        self.reset_state(np.zeros(n), np.zeros(n), np.zeros(n, bool))

    # -- state ----------------------------------------------------------------------------
    def reset_state(self, q, qd, engaged):
        """Set (q, qd) and the engaged brakes (no delay at t = 0); ideal brakes on moving
        joints apply the impact."""
        self.q = np.array(q, float)
        self.qd = np.array(qd, float)
        self.a = np.zeros(self.r)
        self.engaged = np.array(engaged, bool)
        self.commanded = self.engaged.copy()
        self.pending: list[tuple[float, int, bool]] = []
        self.stuck = np.zeros(self.n, bool)
        self.sdir = np.sign(self.qd)
        self.t = 0.0
        if self.rigid.any():
            self._impact(self.rigid)
        self.stuck = self.capable() & (self.qd == 0.0) & ~self.rigid

    @property
    def rigid(self) -> np.ndarray:
        """Joints held by an engaged ideal (infinite holding torque) brake."""
        return self.engaged & np.isinf(self.H)

    @property
    def constrained(self) -> np.ndarray:
        return self.rigid | self.stuck

    def static_limit(self) -> np.ndarray:
        """S (n,) N m: static friction plus the engaged finite brakes' holding torque."""
        return self.Fs + np.where(self.engaged & np.isfinite(self.H), self.H, 0.0)

    def kinetic(self, v) -> np.ndarray:
        """K(|v|) (n,) N m: Stribeck friction plus the engaged finite brakes' kinetic torque
        (:func:`~passivearm.sim.effects.stribeck`)."""
        k = (stribeck(np.abs(v), self.Fc, self.Fs, self.vs) if self._has_stribeck
             else self.Fc)
        return k + np.where(self.engaged & np.isfinite(self.H), self.Hk, 0.0)

    def _lagged(self, s: float, a0, u):
        """a(s) = u + (a0 - u) exp(-s / T) (a = u where T = 0)."""
        if not self._has_lag:
            return u
        return np.where(self.lag > 0, u + (a0 - u) * np.exp(-s / self._lag_safe), u)

    def capable(self) -> np.ndarray:
        """Joints that can stick: a positive static limit."""
        return self.static_limit() > 0

    # -- brakes ---------------------------------------------------------------------------
    def command_brakes(self, t: float, mask):
        """Brake commands (n,) bool at time t: each change takes effect after its delay."""
        mask = np.asarray(mask, bool)
        for i in np.flatnonzero(mask != self.commanded):
            if i not in self.arm.actuation.brakes:
                raise ActuationError(f"joint {self.arm.joint_names[i]!r} has no brake to lock")
            delay = self.t_engage[i] if mask[i] else self.t_release[i]
            self.pending = [p for p in self.pending if p[1] != i]
            self.pending.append((t + delay, int(i), bool(mask[i])))
        self.commanded = mask.copy()
        self.apply_pending(t)

    def apply_pending(self, t: float):
        """Brake transitions due at or before t (1e-12 s tolerance)."""
        due = [p for p in self.pending if p[0] <= t + 1e-12]
        if not due:
            return
        self.pending = [p for p in self.pending if p[0] > t + 1e-12]
        new = self.engaged.copy()
        for _, i, state in due:
            new[i] = state
        before = self.rigid
        self.engaged = new
        if np.any(self.rigid & ~before):
            self._impact(self.constrained)
        for i in np.flatnonzero(~new).tolist():
            if self.stuck[i] and self.Fs[i] <= 0:
                self.stuck[i] = False

    # -- dynamics -------------------------------------------------------------------------
    def _mass_bias(self, q, qd):
        M, b = self.arm.mass_and_bias(q, qd)
        if self._has_rotor:
            M[np.diag_indices(self.n)] += self.J_extra
        return M, b

    def _impact(self, mask):
        M = self._mass_bias(self.q, np.zeros(self.n))[0]
        out = np.empty(self.n)
        impact_velocity(M, self.qd, mask, out, self._A)
        self.qd = out
        self.qd[mask] = 0.0

    def joint_torque(self, s: float, q, a0, u, tau_ext) -> np.ndarray:
        """Joint torques (n,) at time s into the step: lagged actuator output plus ripple plus
        the disturbance."""
        tau = np.zeros(self.n)
        a = self._lagged(s, a0, u)
        if self._has_ripple:
            a = a + self.ripple * np.sin(self.ripple_k * q[self.active] + self.ripple_phase)
        tau[self.active] = a
        if tau_ext is not None:
            tau = tau + tau_ext(q)
        return tau

    def accel(self, q, qd, tau, L, slipping, sdir):
        """qdd (n,) and the holding torque tau_c (n,) (zero off L) of the constrained plant."""
        M, b = self._mass_bias(q, qd)
        if self._has_visc:
            b = b + self.D * qd
        if slipping.any():
            b = b + np.where(slipping, sdir * self.kinetic(qd), 0.0)
        qdd = np.empty(self.n)
        constrained_qdd(M, b, tau, L, qdd, np.empty((self.n, self.n)))
        tc = np.where(L, M @ qdd + b - tau, 0.0)
        return qdd, tc

    def _modes(self, tau0, tau_ext):
        """Step 1 of the module doc at the current state."""
        cap = self.capable()
        self.stuck = (self.stuck | (cap & (self.qd == 0.0))) & cap & ~self.rigid
        S = self.static_limit()
        while self.stuck.any():
            L = self.constrained
            _, tc = self.accel(self.q, self.qd, tau0, L, cap & ~L, self.sdir)
            excess = np.where(self.stuck, np.abs(tc) - S, -np.inf)
            i = int(np.argmax(excess))
            if not excess[i] > 0:
                break
            self.stuck[i] = False
            self.sdir[i] = -math.copysign(1.0, tc[i])
        moving = ~self.constrained & (self.qd != 0.0)
        self.sdir = np.where(moving, np.sign(self.qd), self.sdir)

    def integrate(self, u, h: float, nsub: int, t: float):
        """Hold the actuator input u (r,) for nsub RK4 steps of h s from time t."""
        u = np.asarray(u, float)
        ext = None
        if self.dist is not None:
            # the disturbance is sampled at the start of each period (held), mapped at q
            dist, td = self.dist, t

            def ext(q):
                return dist(td, q)
        for _ in range(nsub):
            a0 = self.a
            self._modes(self.joint_torque(0.0, self.q, a0, u, ext), ext)
            L = self.constrained
            slip = self.capable() & ~L
            sd = self.sdir.copy()
            free = ~L

            def f(qq, vv, s, a0=a0, L=L, slip=slip, sd=sd, free=free):
                qdd, _ = self.accel(qq, vv, self.joint_torque(s, qq, a0, u, ext), L, slip, sd)
                return vv * free, qdd

            q, qd = self.q, self.qd
            k1q, k1v = f(q, qd, 0.0)
            k2q, k2v = f(q + 0.5 * h * k1q, qd + 0.5 * h * k1v, 0.5 * h)
            k3q, k3v = f(q + 0.5 * h * k2q, qd + 0.5 * h * k2v, 0.5 * h)
            k4q, k4v = f(q + h * k3q, qd + h * k3v, h)
            self.q = q + h / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
            self.qd = qd + h / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
            self.a = self._lagged(h, a0, u)
            stop = slip & (self.qd * sd <= 0.0)
            if stop.any():
                self.stuck |= stop
                self._impact(self.constrained)
            if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))):
                raise NonFiniteError(f"simulation diverged at t={t:g} s: reduce the time step "
                                     "or the gains")
