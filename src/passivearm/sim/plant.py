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

This is the readable path, for any arm: its M and b come from the arm's
:meth:`~passivearm.model.Arm.mass_and_bias`, every effect's formula from the kernels of
:mod:`passivearm.kernels.effects` on the packed tables of :func:`effect_tables` (the ones the
compiled rollout, :mod:`passivearm.kernels.hw`, takes), the RK4 tableau from
:func:`passivearm.sim.dynamics.rk4`.
"""

from __future__ import annotations

import math

import numpy as np

from passivearm._checks import bool_mask, real_array
from passivearm.errors import ActuationError, NonFiniteError
from passivearm.kernels import effects as fx
from passivearm.kernels.effects import (
    A_LAG,
    A_LIM,
    A_NS,
    A_RATE,
    A_RIP,
    A_RK,
    A_RPH,
    J_BQ,
    J_BV,
    J_D,
    J_FC,
    J_FS,
    J_H,
    J_HK,
    J_NQ,
    J_NV,
    J_RES,
    J_VS,
    J_X,
    N_EA,
    N_EJ,
)
from passivearm.sim.dynamics import rk4
from passivearm.sim.effects import Effects, disturbance_map


def effect_tables(arm, effects: Effects | None, dt_control: float = 1.0):
    """(EJ (n, N_EJ), EA (r, N_EA)): the packed tables of ``effects`` on ``arm`` (layout in
    :mod:`passivearm.kernels.effects`): per joint friction, brakes (H = H_k = inf: ideal),
    reflected rotor inertia N^2 J_r and the sensor; per motor the actuator, its rate limit
    per control period of dt_control s (N m). The Kalman gain columns are left zero (the
    compiled rollout's packer fills them)."""
    effects = effects or Effects()
    n, r = arm.n, arm.actuation.r
    EJ = np.zeros((n, N_EJ))
    EJ[:, J_H] = math.inf
    EJ[:, J_HK] = math.inf
    if effects.friction is not None:
        f = effects.friction.arrays(n)
        EJ[:, J_D], EJ[:, J_FC] = f["viscous"], f["coulomb"]
        EJ[:, J_FS], EJ[:, J_VS] = f["static"], f["stribeck_velocity"]
    brakes = list(arm.actuation.brakes)
    if effects.brake is not None and brakes:
        b = effects.brake.arrays(len(brakes))
        EJ[brakes, J_H], EJ[brakes, J_HK] = b["holding_torque"], b["kinetic_torque"]
    EA = np.zeros((r, N_EA))
    EA[:, A_LIM] = math.inf
    EA[:, A_RATE] = math.inf
    if effects.actuator is not None:
        a = effects.actuator.arrays(r)
        EA[:, A_LIM], EA[:, A_RATE] = a["torque_limit"], a["rate_limit"] * dt_control
        EA[:, A_LAG], EA[:, A_NS] = a["lag"], a["noise_std"]
        EA[:, A_RIP], EA[:, A_RK] = a["ripple"], a["ripple_cycles"] * a["gear"]
        EA[:, A_RPH] = a["ripple_phase"]
        EJ[list(arm.actuation.active), J_X] = a["gear"] ** 2 * a["rotor_inertia"]
    if effects.sensor is not None:
        sa = effects.sensor.arrays(n)
        EJ[:, J_RES], EJ[:, J_NQ], EJ[:, J_BQ] = sa["resolution"], sa["noise"], sa["bias"]
        EJ[:, J_NV], EJ[:, J_BV] = sa["velocity_noise"], sa["velocity_bias"]
    return EJ, EA


class EffectPlant:
    """Integrates ``arm`` with the plant-side parts of ``effects`` (module doc).

    Parameters
    ----------
    arm : the plant.  effects : :class:`~passivearm.sim.effects.Effects`.

    ``EJ``, ``EA`` are the packed tables (:func:`effect_tables`); the per-joint arrays
    ``D``, ``Fc``, ``Fs``, ``vs``, ``H``, ``Hk``, ``J_extra`` and the per-motor ``lag``,
    ``ripple``, ``ripple_k``, ``ripple_phase`` are views of their columns.
    """

    def __init__(self, arm, effects: Effects):
        self.arm = arm
        n, r = arm.n, arm.actuation.r
        self.n, self.r = n, r
        self.active = np.array(arm.actuation.active, dtype=np.int64)
        brakes = np.array(arm.actuation.brakes, dtype=np.int64)
        self.brakes = brakes
        self.EJ, self.EA = EJ, EA = effect_tables(arm, effects)
        self.D, self.Fc, self.Fs, self.vs = (EJ[:, J_D], EJ[:, J_FC], EJ[:, J_FS],
                                             EJ[:, J_VS])
        self.H, self.Hk, self.J_extra = EJ[:, J_H], EJ[:, J_HK], EJ[:, J_X]
        self.lag, self.ripple = EA[:, A_LAG], EA[:, A_RIP]
        self.ripple_k, self.ripple_phase = EA[:, A_RK], EA[:, A_RPH]
        # the brakes' delays (the schedule runs here, in Python)
        self.t_engage = np.zeros(n)
        self.t_release = np.zeros(n)
        if effects.brake is not None and brakes.size:
            b = effects.brake.arrays(brakes.size)
            self.t_engage[brakes] = b["engage_delay"]
            self.t_release[brakes] = b["release_delay"]
        self.dist = disturbance_map(arm, effects.disturbances)
        self._zero = np.zeros(n)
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
        """S (n,) N m: static friction plus the engaged finite brakes' holding torque
        (:func:`~passivearm.kernels.effects.static_limit`)."""
        S = np.empty(self.n)
        fx.static_limits(self.EJ, self.engaged, S)
        return S

    def kinetic(self, v) -> np.ndarray:
        """K(|v|) (n,) N m: Stribeck friction plus the engaged finite brakes' kinetic torque
        (:func:`~passivearm.kernels.effects.kinetic`, the formula of
        :func:`~passivearm.sim.effects.stribeck`)."""
        K = np.empty(self.n)
        fx.kinetics(self.EJ, self.engaged, _vec("v", v, self.n), K)
        return K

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
        """M + diag(N^2 J_r) (n, n) and b (n,) at (q, qd), the plant's own (writable) copies."""
        M, b = self.arm.mass_and_bias(q, qd)
        M, b = np.array(M, dtype=float, order="C"), np.array(b, dtype=float)
        fx.add_rotor(self.EJ, M)
        return M, b

    def _impact(self, mask):
        """qd <- the velocity after the joints ``mask`` are held (a new array)."""
        M = self._mass_bias(self.q, self._zero)[0]
        qd = np.array(self.qd, float)
        fx.hold_impact(M, qd, np.asarray(mask, bool), np.empty(self.n), self._A)
        self.qd = qd

    def joint_torque(self, s: float, q, a0, u, tau_ext) -> np.ndarray:
        """Joint torques (n,) at time s into the step: lagged actuator output plus ripple
        plus the disturbance (:func:`~passivearm.kernels.effects.joint_torque`)."""
        n, r = self.n, self.r
        q = _vec("q", q, n)
        ext = _vec("tau_ext(q)", tau_ext(q), n) if tau_ext is not None else self._zero
        tau = np.empty(n)
        fx.joint_torque(float(s), q, _vec("a0", a0, r), _vec("u", u, r), self.EA, self.active,
                        ext, tau)
        return tau

    def accel(self, q, qd, tau, L, slipping, sdir):
        """qdd (n,) and the holding torque tau_c (n,) (zero off L) of the constrained plant
        (:func:`~passivearm.kernels.effects.effect_accel`)."""
        n = self.n
        M, b = self._mass_bias(q, qd)
        qdd, tc = np.empty(n), np.empty(n)
        fx.effect_accel(self.EJ, self.engaged, _vec("qd", qd, n), _vec("tau", tau, n),
                        bool_mask("L", L, n), bool_mask("slipping", slipping, n),
                        _vec("sdir", sdir, n), qdd, tc, M, b, self._A)
        return qdd, tc

    def _modes(self, tau0):
        """Step 1 of the module doc at the current state: (L, slip, sd), the constrained
        set, the slipping joints and their slip direction, fixed for the step."""
        n, EJ, engaged = self.n, self.EJ, self.engaged
        cap, L, slip = np.empty(n, bool), np.empty(n, bool), np.empty(n, bool)
        if fx.modes_start(EJ, engaged, self.qd, self.stuck, cap):
            M, b = self._mass_bias(self.q, self.qd)
            fx.break_away(EJ, engaged, M, b, self.qd, tau0, self.stuck, self.sdir, cap, L,
                          slip, np.empty(n), np.empty(n), np.empty(n), self._A)
        sd = np.empty(n)
        fx.modes_end(EJ, engaged, self.qd, self.stuck, cap, self.sdir, L, slip, sd)
        return L, slip, sd

    def integrate(self, u, h: float, nsub: int, t: float):
        """Hold the actuator input u (r,) for nsub RK4 steps of h s from time t."""
        u = _vec("u", u, self.r)
        ext = None
        if self.dist is not None:
            # the disturbance is sampled at the start of each period (held), mapped at q
            dist, td = self.dist, t

            def ext(q):
                return dist(td, q)
        n = self.n
        self.q, self.qd = _vec("q", self.q, n), _vec("qd", self.qd, n)
        for _ in range(nsub):
            a0 = self.a
            L, slip, sd = self._modes(self.joint_torque(0.0, self.q, a0, u, ext))

            def f(qq, vv, s, a0=a0, L=L, slip=slip, sd=sd):
                qdd, _ = self.accel(qq, vv, self.joint_torque(s, qq, a0, u, ext), L, slip, sd)
                kq, kv = np.empty(n), np.empty(n)
                fx.stage_slopes(L, vv, qdd, kq, kv)
                return kq, kv

            self.q, self.qd = rk4(f, self.q, self.qd, h)
            self.a = np.empty(self.r)
            fx.lag_output(h, a0, u, self.EA, self.a)
            if fx.stick_stops(self.EJ, self.engaged, self.qd, slip, sd, self.stuck, L):
                self._impact(L)
            if not (np.all(np.isfinite(self.q)) and np.all(np.isfinite(self.qd))):
                raise NonFiniteError(f"simulation diverged at t={t:g} s: reduce the time step "
                                     "or the gains")


def _vec(name: str, x, n: int) -> np.ndarray:
    """x as a contiguous float64 (n,) array (the kernels' input); InputError otherwise."""
    return np.ascontiguousarray(real_array(name, x, (n,), finite=False))
