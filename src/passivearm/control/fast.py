"""Compiled single-state paths for the planar family: the measure, the law, one control step.

Each kernel here is a composition of the formula kernels, never a second copy of a formula:

    M, b            planar_mass_bias         (passivearm.model.planar)
    y, J_y, Jdot_y  planar_coords_sc         (passivearm.coords.planar; shares the sines)
    ydd* (eq 9)     pid_kernel               (this module; the readable twin is pid_acceleration)
    tau, qdd, mu    coupling_law_kernel      (passivearm.control.law)

All scratch lives in one float workspace ``ws`` of shape (ws_rows(n, r), n) laid out by
:func:`ws_rows`; the kernels are compiled without the numba runtime (no allocation, no
reference counting), so the cost at n = 2 is the arithmetic. The planar fast paths need
n >= 2 (a one-joint arm has nothing passive and runs the generic path).

:class:`FastPlanarStep` is the documented preallocated entry point for the Python API: one
object per controller, ``step(t, q, qd) -> tau`` in about a microsecond.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

import passivearm._kernel_cache  # noqa: F401  (must precede the kernels)
from passivearm._kernel_cache import copy_with_globals
from passivearm.control.law import (
    OK,
    build_stacked_n,
    coupling_law_kernel,
    coupling_law_kernel_n,
    det_inplace_n,
)
from passivearm.coords.planar import planar_coords_sc_n
from passivearm.errors import ActuationError, ConfigError, ModelError
from passivearm.model.planar import planar_mass_bias_n

# Row offsets in the workspace after M, A, A2 (3 n rows), J_y (r rows), tip J (2 rows).
_B, _WORK, _RHS, _TP, _TA, _P, _A, _QDD, _ZERO, _YDD, _TAU, _YD = (
    0, 1, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14)
_N_VEC = 15
#: status of the fused step when the state is not finite (OK = 0, SINGULAR = 1 as in law.py)
NONFINITE = 2


def ws_rows(n: int, r: int) -> int:
    """Rows of the workspace of the kernels in this module: 3 n + r + 2 + 15 (width n)."""
    return 3 * n + r + 2 + _N_VEC


def workspace(n: int, r: int) -> np.ndarray:
    """A fresh workspace, shape (ws_rows(n, r), n), float64."""
    if n < 2:
        raise ModelError("the compiled planar paths need at least two joints; use the generic API")
    return np.zeros((ws_rows(n, r), n))


class PlanarPlan(NamedTuple):
    """The packed arrays the compiled kernels take for (planar arm, controlled coordinates)."""

    P: np.ndarray
    g: np.ndarray
    kinds: np.ndarray
    idx: np.ndarray
    active: np.ndarray
    passive: np.ndarray
    n: int
    r: int


def _coords(arm, controlled):
    from passivearm.model.base import CoordinateSet

    if isinstance(controlled, CoordinateSet):
        return controlled
    if isinstance(controlled, str):
        controlled = [controlled]
    return arm.coordinates(list(controlled))


def planar_plan(arm, controlled) -> PlanarPlan | None:
    """The :class:`PlanarPlan` of ``arm`` and ``controlled`` (names or a CoordinateSet), or
    None if the compiled planar path does not apply (not a PlanarArm, n < 2, other
    coordinates). :class:`ActuationError` if the number of coordinates is not r."""
    from passivearm.coords.planar import PlanarCoordinates
    from passivearm.model.planar import PlanarArm

    coords = _coords(arm, controlled)
    r = arm.actuation.r
    if len(coords.names) != r:
        raise ActuationError(
            f"{len(coords.names)} controlled coordinate(s) {list(coords.names)} given, but "
            f"the arm has {r} motor(s): choose exactly {r}")
    if not (isinstance(arm, PlanarArm) and isinstance(coords, PlanarCoordinates)
            and (coords.arm is arm or (coords.arm.n == arm.n
                                       and np.array_equal(coords.arm.params, arm.params)))):
        return None
    if arm.n < 2:
        return None
    return PlanarPlan(arm.params, arm.gravity, coords.kinds, coords.idx,
                      np.array(arm.actuation.active, dtype=np.int64),
                      np.array(arm.actuation.passive, dtype=np.int64), arm.n, r)



@njit(cache=True, _nrt=False, inline="always")
def planar_kinematics(P, g, kinds, idx, q, qd, ws):
    """M, b (planar_mass_bias) and y, J_y, Jdot_y qd (planar_coords_sc) into ``ws``, sharing
    the sines and cosines of the absolute link angles."""
    planar_kinematics_n(q.shape[0], P, g, kinds, idx, q, qd, ws)


@njit(cache=True, _nrt=False, inline="always")
def planar_kinematics_n(n, P, g, kinds, idx, q, qd, ws):
    """:func:`planar_kinematics` with n given (a compile-time constant in the specialised
    rollout kernels, see passivearm.model.planar)."""
    r = kinds.shape[0]
    base = 3 * n + r + 2
    M = ws[0:n]
    Jy = ws[3 * n:3 * n + r]
    tipJ = ws[3 * n + r:3 * n + r + 2]
    work = ws[base + _WORK:base + _WORK + 4]
    planar_mass_bias_n(n, P, g, q, qd, M, ws[base + _B], work)
    planar_coords_sc_n(n, P, kinds, idx, work[0], work[1], q, qd, ws[base + _P], Jy,
                       ws[base + _A], ws[base + _TP], tipJ, ws[base + _TA])


@njit(cache=True, _nrt=False, inline="always")
def measure_from_ws(passive, locked, jscale, ws, n, r):
    """mu = det of the row-scaled [M_p; J_y] from M and J_y already in ``ws`` (jscale (r,):
    the rows' characteristic sizes, :func:`passivearm.control.law.measure_scales`)."""
    base = 3 * n + r + 2
    z = ws[base + _ZERO]
    for i in range(n):
        z[i] = 0.0
    A = ws[n:2 * n]
    rhs = ws[base + _RHS]
    build_stacked_n(n, ws[0:n], z, ws[3 * n:3 * n + r], z, z, passive, locked, jscale, A, rhs,
                    False)
    return det_inplace_n(n, A)


@njit(cache=True, _nrt=False, inline="always")
def planar_measure(P, g, kinds, idx, passive, locked, jscale, q, ws):
    """Singularity measure mu(q) (dimensionless, see passivearm.control.law) of a planar arm.

    q : (n,) rad.  ws : workspace (:func:`workspace`); its zero row is used as qd = 0.
    """
    n = q.shape[0]
    r = kinds.shape[0]
    z = ws[3 * n + r + 2 + _ZERO]
    for i in range(n):
        z[i] = 0.0
    planar_kinematics(P, g, kinds, idx, q, z, ws)
    return measure_from_ws(passive, locked, jscale, ws, n, r)


@njit(cache=True, _nrt=False, inline="always")
def pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, y, yd, z, t_prev, saturated, ydd):
    """docs/method.md eq (9) in place, the compiled twin of
    :func:`passivearm.control.pid.pid_acceleration`:

        z += (y_d - y) (t - t_prev)   (unless t_prev is NaN, dt <= 0 or ``saturated``),
        z clipped to |z| <= zlim (per component, inf for none),
        ydd* = ydd_d + K_v (yd_d - yd) + K_p (y_d - y) + K_i z.

    Inputs (r,) arrays; z (r,) is updated; ydd (r,) is the output.
    """
    r = kp.shape[0]
    dt = 0.0 if math.isnan(t_prev) else t - t_prev
    advance = dt > 0 and not saturated
    for i in range(r):
        e = y_d[i] - y[i]
        if advance:
            zi = z[i] + e * dt
            lim = zlim[i]
            if zi > lim:
                zi = lim
            elif zi < -lim:
                zi = -lim
            z[i] = zi
        ydd[i] = ydd_d[i] + kv[i] * (yd_d[i] - yd[i]) + kp[i] * e + ki[i] * z[i]


@njit(cache=True, _nrt=False)
def planar_law(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold, damping,
               tau_max, q, qd, ydd, ws):
    """The coupling law for one state: tau (r,) in ws's tau row, qdd (n,) in its qdd row.

    ydd : (r,) commanded acceleration of the controlled coordinates.
    Returns (mu, status) as :func:`~passivearm.control.law.coupling_law_kernel`.
    """
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    planar_kinematics(P, g, kinds, idx, q, qd, ws)
    return coupling_law_kernel(ws[0:n], ws[base + _B], ws[3 * n:3 * n + r], ws[base + _A],
                               ydd, active, passive, locked, jscale, policy, threshold, damping,
                               tau_max, ws[base + _TAU], ws[base + _QDD], ws[n:2 * n],
                               ws[2 * n:3 * n], ws[base + _RHS])


@njit(cache=True, _nrt=False)
def planar_control_step(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold,
                        damping,
                        tau_max, kp, kv, ki, zlim, t, q, qd, y_d, yd_d, ydd_d, z, t_prev,
                        saturated, ws):
    """One step of :class:`~passivearm.control.coupling.CouplingController` (eq 9 + eq 8).

    M, b, y, J_y, Jdot_y qd at (q, qd); yd = J_y qd; ydd* from :func:`pid_kernel` (z (r,)
    updated in place); tau, qdd from the stacked law. tau is left in the workspace's tau row,
    y in its p row, ydd* in its ydd row. Returns (mu, status); status NONFINITE (2) if the
    state is not finite (nothing computed).
    """
    return planar_control_step_n(q.shape[0], P, g, kinds, idx, active, passive, locked, jscale,
                                 policy,
                                 threshold, damping, tau_max, kp, kv, ki, zlim, t, q, qd, y_d,
                                 yd_d, ydd_d, z, t_prev, saturated, ws)


@njit(cache=True, _nrt=False, inline="always")
def planar_control_step_n(n, P, g, kinds, idx, active, passive, locked, jscale, policy,
                          threshold,
                          damping, tau_max, kp, kv, ki, zlim, t, q, qd, y_d, yd_d, ydd_d, z,
                          t_prev, saturated, ws):
    """:func:`planar_control_step` with n given (the one copy of the fused step)."""
    r = kinds.shape[0]
    base = 3 * n + r + 2
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
            return math.nan, NONFINITE
    planar_kinematics_n(n, P, g, kinds, idx, q, qd, ws)
    Jy = ws[3 * n:3 * n + r]
    yd = ws[base + _YD]
    for i in range(r):
        s = 0.0
        for j in range(n):
            s += Jy[i, j] * qd[j]
        yd[i] = s
    ydd = ws[base + _YDD]
    pid_kernel(kp, kv, ki, zlim, t, y_d, yd_d, ydd_d, ws[base + _P], yd, z, t_prev, saturated,
               ydd)
    return coupling_law_kernel_n(n, ws[0:n], ws[base + _B], Jy, ws[base + _A], ydd, active,
                                 passive, locked, jscale, policy, threshold, damping, tau_max,
                                 ws[base + _TAU], ws[base + _QDD], ws[n:2 * n],
                                 ws[2 * n:3 * n], ws[base + _RHS])


def _control_step_nj(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold,
                     damping,
                     tau_max, kp, kv, ki, zlim, t, q, qd, y_d, yd_d, ydd_d, z, t_prev, saturated,
                     ws):
    # NJ: a global of the copies made by control_step_for, a compile-time constant
    return planar_control_step_n(NJ, P, g, kinds, idx, active, passive, locked,  # noqa: F821
                                 jscale, policy, threshold, damping, tau_max, kp, kv, ki, zlim,
                                 t, q, qd, y_d, yd_d, ydd_d, z, t_prev, saturated, ws)


_CONTROL_STEP_FOR = {}


def control_step_for(n: int):
    """:func:`planar_control_step` compiled for n joints (n a compile-time constant: the
    loops unrolled; the same operations, the same numbers), inlined into its callers."""
    k = _CONTROL_STEP_FOR.get(n)
    if k is None:
        k = _CONTROL_STEP_FOR[n] = njit(cache=True, _nrt=False, inline="always")(
            copy_with_globals(_control_step_nj, f"planar_control_step_n{n}", NJ=n))
    return k


# -- references compiled: Step, Ramp, ConstantVelocity (the readable twins in reference.py) --
REF_EXTERNAL, REF_STEP, REF_RAMP, REF_CONSTVEL = 0, 1, 2, 3


@njit(cache=True, _nrt=False, inline="always")
def reference_kernel(kind, R, t, y_d, yd_d, ydd_d):
    """y_d, yd_d, ydd_d (r,) at time t of a packed reference (:func:`pack_reference`).

    REF_STEP      R = [t0, has_initial, target (r), initial (r)]:
                  y_d = target if t >= t0 or no initial, else initial.
    REF_RAMP      R = [t0, rise_time, start (r), speed (r)]: up at speed until t0 + rise_time,
                  back down until t0 + 2 rise_time (velocity -speed), then hold.
    REF_CONSTVEL  R = [t0, start (r), velocity (r)]: start + velocity (t - t0) after t0.
    REF_EXTERNAL  the arrays are left as they are (filled by the caller).
    """
    r = y_d.shape[0]
    if kind == REF_EXTERNAL:
        return
    for i in range(r):
        yd_d[i] = 0.0
        ydd_d[i] = 0.0
    if kind == REF_STEP:
        use_target = t >= R[0] or R[1] == 0.0
        for i in range(r):
            y_d[i] = R[2 + i] if use_target else R[2 + r + i]
    elif kind == REF_RAMP:
        t0 = R[0]
        tr = t0 + R[1]
        te = t0 + 2 * R[1]
        for i in range(r):
            start = R[2 + i]
            speed = R[2 + r + i]
            if t < t0:
                y_d[i] = start
            elif t < tr:
                y_d[i] = start + speed * (t - t0)
                yd_d[i] = speed
            elif t < te:
                y_d[i] = start + speed * (te - t)
                yd_d[i] = -speed
            else:
                y_d[i] = start
    elif kind == REF_CONSTVEL:
        t0 = R[0]
        for i in range(r):
            if t < t0:
                y_d[i] = R[1 + i]
            else:
                y_d[i] = R[1 + i] + R[1 + r + i] * (t - t0)
                yd_d[i] = R[1 + r + i]


def pack_reference(reference, r: int) -> tuple[int, np.ndarray]:
    """(kind, R) of a :class:`~passivearm.control.reference.Step`, ``Ramp`` or
    ``ConstantVelocity`` with r components; (REF_EXTERNAL, empty) for anything else."""
    from passivearm.control.reference import ConstantVelocity, Ramp, Step

    def vec(v):
        return np.broadcast_to(np.asarray(v, float), (r,))

    if type(reference) is Step:
        init = np.zeros(r) if reference.initial is None else vec(reference.initial)
        return REF_STEP, np.concatenate([[reference.t0, reference.initial is not None],
                                         vec(reference.target), init])
    if type(reference) is Ramp:
        return REF_RAMP, np.concatenate([[reference.t0, reference.rise_time],
                                         vec(reference.start), vec(reference.speed)])
    if type(reference) is ConstantVelocity:
        return REF_CONSTVEL, np.concatenate([[reference.t0], vec(reference.start),
                                             vec(reference.velocity)])
    return REF_EXTERNAL, np.zeros(0)


def integral_bounds(gains, r: int) -> np.ndarray:
    """zlim (r,): |z| bound of the anti-windup clamp, integral_limit / K_i (inf if none), as
    :func:`passivearm.control.pid.pid_acceleration` computes it."""
    if np.isfinite(gains.integral_limit):
        return np.where(gains.ki > 0, gains.integral_limit / np.maximum(gains.ki, 1e-300),
                        np.inf).astype(float)
    return np.full(r, np.inf)


# -- the preallocated single-step object ------------------------------------------------------
# Float parameter/state vector F layout (offsets computed in FastPlanarStep): P (n*8), g (2),
# threshold, damping, tau_max (r), kp, kv, ki, zlim (r each), R (reference), y_d, yd_d, ydd_d,
# z (r each), t_prev, saturated, mu.  Int vector I: n, r, policy, ref kind, feedforward,
# status, kinds (r), idx (r), active (r), passive (n - r), offsets (see _OFF).
_I_N, _I_R, _I_POL, _I_REF, _I_FF, _I_STATUS, _I_OFF = range(7)
(_F_G, _F_THR, _F_DAMP, _F_TMAX, _F_KP, _F_KV, _F_KI, _F_ZLIM, _F_R, _F_YD, _F_YDD_D0, _F_YDDD,
 _F_Z, _F_TPREV, _F_SAT, _F_MU, _F_JS, _F_END) = range(18)
@njit(cache=True, _nrt=False)
def fast_step_kernel(t, q, qd, F, I, locked, ws):
    """One control step of a packed controller (see :class:`FastPlanarStep`): reference,
    eq (9), law. Updates the integral and t_prev in F, leaves tau in ws; returns mu and
    stores the status in I (0 ok, 1 singular, 2 non-finite state)."""
    n = I[_I_N]
    r = I[_I_R]
    o = I[_I_OFF:_I_OFF + _F_END]
    k0 = _I_OFF + _F_END
    kinds = I[k0:k0 + r]
    idx = I[k0 + r:k0 + 2 * r]
    active = I[k0 + 2 * r:k0 + 3 * r]
    passive = I[k0 + 3 * r:k0 + 2 * r + n]
    P = F[0:8 * n].reshape((n, 8))
    y_d = F[o[_F_YD]:o[_F_YD] + r]
    yd_d = F[o[_F_YDD_D0]:o[_F_YDD_D0] + r]
    ydd_d = F[o[_F_YDDD]:o[_F_YDDD] + r]
    reference_kernel(I[_I_REF], F[o[_F_R]:o[_F_YD]], t, y_d, yd_d, ydd_d)
    if I[_I_FF] == 0:
        for i in range(r):
            ydd_d[i] = 0.0
    z = F[o[_F_Z]:o[_F_Z] + r]
    mu, status = planar_control_step(
        P, F[o[_F_G]:o[_F_G] + 2], kinds, idx, active, passive, locked,
        F[o[_F_JS]:o[_F_JS] + r], I[_I_POL],
        F[o[_F_THR]], F[o[_F_DAMP]], F[o[_F_TMAX]:o[_F_TMAX] + r], F[o[_F_KP]:o[_F_KP] + r],
        F[o[_F_KV]:o[_F_KV] + r], F[o[_F_KI]:o[_F_KI] + r], F[o[_F_ZLIM]:o[_F_ZLIM] + r], t, q,
        qd, y_d, yd_d, ydd_d, z, F[o[_F_TPREV]], F[o[_F_SAT]] != 0.0, ws)
    F[o[_F_TPREV]] = t
    F[o[_F_MU]] = mu
    I[_I_STATUS] = status
    return mu


class FastPlanarStep:
    """A compiled, preallocated :class:`~passivearm.control.coupling.CouplingController` for
    a planar arm: ``tau = fast.step(t, q, qd)`` runs reference, eq (9) and the stacked law
    (eq 8) in one compiled call and keeps the PID memory inside.

    >>> fast = controller.fast()      # or FastPlanarStep(controller)
    >>> fast.reset()
    >>> tau = fast.step(t, q, qd)     # (r,) N m, a view overwritten by the next call
    >>> fast.measure                  # mu of the last step

    Same numbers as ``controller.compute`` (to rounding; a test checks 1e-12). The reference
    is compiled when it is a Step, Ramp or ConstantVelocity; any other callable is evaluated
    in Python each step. ``saturated`` (anti-windup) is set with :meth:`step` 's keyword.
    Gains, policy, limits and a compiled reference are a snapshot taken at construction
    (build a new one after changing them). One object per thread: it owns its scratch.

    Parameters
    ----------
    controller : a CouplingController of a PlanarArm (n >= 2) with planar coordinates and a
        reference. locked : (n,) bool brake states (default all released; change with
        :meth:`set_locked`).
    """

    def __init__(self, controller, *, locked=None):
        plan = planar_plan(controller.arm, controller.coords)
        if plan is None or controller.reference is None:
            raise ConfigError("the compiled step needs a planar arm (n >= 2), planar "
                              "coordinates and a reference; use controller.compute instead")
        n, r = plan.n, plan.r
        self.controller = controller
        self.n, self.r = n, r
        kind, R = pack_reference(controller.reference, r)
        self._external = kind == REF_EXTERNAL
        pol = controller.policy
        g = controller.gains
        parts = [np.asarray(plan.P, float).ravel(), plan.g, [pol.threshold], [pol.damping],
                 controller.arm.actuation.torque_limit_array, g.kp, g.kv, g.ki,
                 integral_bounds(g, r), R, np.zeros(r), np.zeros(r), np.zeros(r), np.zeros(r),
                 [np.nan], [0.0], [np.nan], controller._jscale]
        offs = np.cumsum([0] + [len(np.atleast_1d(p)) for p in parts])
        self.F = np.concatenate([np.atleast_1d(np.asarray(p, float)) for p in parts])
        self._off = offs[1:]  # offsets of the parts after P
        self.I = np.concatenate([
            np.array([n, r, pol.code, kind, int(controller.feedforward), 0], np.int64),
            self._off[:_F_END].astype(np.int64), plan.kinds, plan.idx, plan.active,
            plan.passive]).astype(np.int64)
        self.locked = np.zeros(n, np.bool_)
        if locked is not None:
            self.set_locked(locked)
        self.ws = workspace(n, r)
        self.tau = self.ws[row(n, r, "tau"), :r]
        self._sat = self._off[_F_SAT]
        self._z = self.F[self._off[_F_Z]:self._off[_F_Z] + r]
        self._yref = self.F[self._off[_F_YD]:self._off[_F_YD] + 3 * r].reshape(3, r)

    def reset(self, memory=None):
        """Zero the integral (or load a :class:`~passivearm.control.pid.PIDMemory`)."""
        if memory is None:
            self._z[:] = 0.0
            self.F[self._off[_F_TPREV]] = np.nan
        else:
            _, _, _, memory, _ = self.controller.check_call(
                0.0, np.zeros(self.n), np.zeros(self.n), memory, None)
            self._z[:] = memory.integral
            self.F[self._off[_F_TPREV]] = memory.t_prev
        self.F[self._sat] = 0.0

    def set_locked(self, locked):
        """Brake states (n,) bool for the following steps (locks only on braked joints)."""
        _, _, _, _, lk = self.controller.check_call(
            0.0, np.zeros(self.n), np.zeros(self.n), self.controller.reset(), locked)
        self.locked[:] = lk

    @property
    def memory(self):
        """The PID memory as a :class:`~passivearm.control.pid.PIDMemory` (a copy)."""
        from passivearm.control.pid import PIDMemory

        return PIDMemory(self._z.copy(), float(self.F[self._off[_F_TPREV]]))

    @property
    def measure(self) -> float:
        """Singularity measure mu of the last step."""
        return float(self.F[self._off[_F_MU]])

    def step(self, t, q, qd, saturated: bool = False):
        """tau (r,) N m for time t (s) and the state q, qd (n,) (see the class doc).

        Raises DynamicSingularityError (policy "raise") and NonFiniteError like compute.
        """
        if not (type(t) is float and math.isfinite(t)):
            from passivearm._checks import real_number

            t = real_number("t", t)
        n = self.n
        if not (type(q) is np.ndarray and q.shape == (n,) and q.dtype == np.float64):
            from passivearm._checks import real_array

            q = real_array("q", q, (n,), finite=False)
        if not (type(qd) is np.ndarray and qd.shape == (n,) and qd.dtype == np.float64):
            from passivearm._checks import real_array

            qd = real_array("qd", qd, (n,), finite=False)
        if self._external:
            from passivearm._checks import check_reference_output

            y, yd, ydd = check_reference_output(self.controller.reference(t), self.r, t)
            self._yref[0] = y
            self._yref[1] = yd
            self._yref[2] = ydd
        self.F[self._sat] = 1.0 if saturated else 0.0
        fast_step_kernel(t, q, qd, self.F, self.I, self.locked, self.ws)
        if self.I[_I_STATUS]:
            self._fail(t, q, qd)
        for v in self.tau:
            if not math.isfinite(v):
                from passivearm.errors import NonFiniteError

                raise NonFiniteError(f"the coupling law gave a non-finite torque "
                                     f"{self.tau.tolist()} at t={t:g} s")
        return self.tau

    def _fail(self, t, q, qd):
        from passivearm.control.law import law_error
        from passivearm.errors import NonFiniteError

        if self.I[_I_STATUS] == NONFINITE:
            raise NonFiniteError(f"state is not finite at t={t:g} s: q={np.asarray(q).tolist()}"
                                 f", qd={np.asarray(qd).tolist()}")
        n = self.n
        raise law_error(int(self.I[_I_STATUS]), self.measure, self.tau,
                        self.controller.arm.actuation.torque_limit_array, self.ws[0:n],
                        threshold=self.controller.policy.threshold,
                        where=f" at t={t:.4g} s controlling {list(self.controller.controlled)}")


def row(n: int, r: int, name: str) -> int:
    """Index of the named vector row (``"tau"``, ``"qdd"``, ``"p"``, ``"ydd"``, ...) of ws."""
    names = {"b": _B, "rhs": _RHS, "p": _P, "a": _A, "qdd": _QDD, "ydd": _YDD, "tau": _TAU,
             "yd": _YD}
    return 3 * n + r + 2 + names[name]


__all__ = ["FastPlanarStep", "NONFINITE", "OK", "REF_CONSTVEL", "REF_EXTERNAL", "REF_RAMP",
           "REF_STEP",
           "fast_step_kernel", "integral_bounds", "measure_from_ws", "pack_reference",
           "pid_kernel", "planar_control_step", "planar_kinematics", "planar_law",
           "planar_measure", "reference_kernel", "row", "workspace", "ws_rows"]
