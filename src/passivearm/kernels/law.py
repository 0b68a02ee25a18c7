"""The stacked coupling law and the singularity measure (docs/method.md section 3, eqs 6-8;
readable API and derivation in passivearm.control.law).

    A qdd = rhs,   A = [ M_p ; J_y ] (rows scaled),   rhs = [ -b_p ; ydd - Jdot_y qd ]
    tau   = M_a qdd + b_a,                             mu = det(A) in [-1, 1]

Passive rows are divided by their norm, controlled row k by max(|J_y,k|, jscale_k) (docs/
method.md section 5). A locked passive joint contributes the row e_p^T qdd = 0. Below
|mu| = threshold, or where a torque would exceed the stated bound (torque_bound_n), the policy
(RAISE, DAMPED, SATURATE) decides; no policy returns NaN, inf or a torque beyond the bound.
"""

from __future__ import annotations

import math

from numba import njit

import passivearm.kernels.cache  # noqa: F401  (must precede the kernels)
from passivearm.kernels.cache import called
from passivearm.kernels.limits import clip_value
from passivearm.kernels.linalg import det_inplace_n, solve_inplace_call, solve_inplace_n
from passivearm.kernels.planar import planar_kinematics, planar_kinematics_call
from passivearm.kernels.scratch import _A, _B, _QDD, _RHS, _TAU, _ZERO

RAISE, DAMPED, SATURATE = 0, 1, 2

#: status codes returned by the kernels: OK, SINGULAR (|mu| < threshold under "raise"),
#: NONFINITE (the fused control step was given a non-finite state)
OK, SINGULAR = 0, 1
NONFINITE = 2
#: status: the law would demand a torque beyond the stated bound (torque_bound_n) under
#: "raise" (docs/method.md section 5)
TORQUE = 3


#: the torque bound (docs/method.md section 5): B_i = BOUND_LIMIT tau_max,i where motor i
#: has a torque limit, else BOUND_ACCEL (rad/s^2) times the largest diagonal entry of M
BOUND_LIMIT = 10.0
BOUND_ACCEL = 1000.0


@njit(cache=True, _nrt=False, inline="always")
def torque_bound_n(n, M, tau_max, i):
    """B_i (N m), the stated bound of motor i's torque (see BOUND_LIMIT, BOUND_ACCEL)."""
    t = tau_max[i]
    if t < math.inf:
        return BOUND_LIMIT * t
    m = 0.0
    for j in range(n):
        if M[j, j] > m:
            m = M[j, j]
    return BOUND_ACCEL * m


@njit(cache=True, _nrt=False)
def torque_bound_kernel(M, tau_max, out):
    """out (r,) = the stated torque bound B (N m) of every motor at the inertia M (n, n)."""
    for i in range(tau_max.shape[0]):
        out[i] = torque_bound_n(M.shape[0], M, tau_max, i)


@njit(cache=True, _nrt=False, inline="always")
def build_stacked(M, b, Jy, ay, ydd, passive, locked, jscale, A, rhs):
    """Fill the row-scaled A (n, n) and rhs (n,) of the stacked law (module doc)."""
    build_stacked_n(M.shape[0], M, b, Jy, ay, ydd, passive, locked, jscale, A, rhs, True)


@njit(cache=True, _nrt=False, inline="always")
def build_stacked_n(n, M, b, Jy, ay, ydd, passive, locked, jscale, A, rhs, with_rhs):
    """:func:`build_stacked` with n given (see :func:`solve_inplace_n`); rhs is filled only
    if ``with_rhs`` (a constant at each call site; the measure alone needs only A).

    A passive row is divided by its norm, controlled row k by max(|J_y,k|, jscale[k]) (the
    row's characteristic size, :func:`measure_scales`), so that det A also vanishes with the
    row."""
    npas = passive.shape[0]
    for r in range(npas):
        pj = passive[r]
        if locked[pj]:
            for j in range(n):
                A[r, j] = 0.0
            A[r, pj] = 1.0
            if with_rhs:
                rhs[r] = 0.0
        else:
            nrm = 0.0
            for j in range(n):
                nrm += M[pj, j] * M[pj, j]
            nrm = math.sqrt(nrm)
            for j in range(n):
                A[r, j] = M[pj, j] / nrm
            if with_rhs:
                rhs[r] = -b[pj] / nrm
    for r in range(Jy.shape[0]):
        nrm = 0.0
        for j in range(n):
            nrm += Jy[r, j] * Jy[r, j]
        nrm = math.sqrt(nrm)
        if nrm < jscale[r]:
            nrm = jscale[r]
        if nrm == 0.0:
            nrm = 1.0
        for j in range(n):
            A[npas + r, j] = Jy[r, j] / nrm
        if with_rhs:
            rhs[npas + r] = (ydd[r] - ay[r]) / nrm


@njit(cache=True, _nrt=False, inline="always")
def damped_solve_n(n, A, rhs, lam2, A2, qdd):
    """qdd = (A^T A + lam2 I)^-1 A^T rhs (damped least squares on the scaled rows)."""
    for i in range(n):
        s = 0.0
        for k in range(n):
            s += A[k, i] * rhs[k]
        qdd[i] = s
        for j in range(n):
            s2 = 0.0
            for k in range(n):
                s2 += A[k, i] * A[k, j]
            A2[i, j] = s2
        A2[i, i] += lam2
    solve_inplace_n(n, A2, qdd)


@njit(cache=True, _nrt=False, inline="always")
def active_torques_n(n, M, b, active, tau_max, qdd, tau):
    """tau_i = M_a,i qdd + b_a,i for every motor; True if one is beyond its bound
    (:func:`torque_bound_n`) or not finite."""
    over = False
    for i in range(active.shape[0]):
        ai = active[i]
        s = b[ai]
        for j in range(n):
            s += M[ai, j] * qdd[j]
        tau[i] = s
        if not abs(s) <= torque_bound_n(n, M, tau_max, i):
            over = True
    return over


#: the largest product of the rows' squared norms the regular case takes (above it the
#: general law, which scales row by row: the product would leave float's range)
REGULAR_S2_MAX = 1e30


@njit(cache=True, _nrt=False, inline="always")
def regular_law_n(n, M, b, Jy, ay, ydd, active, passive, locked, jscale, policy, threshold,
                  tau_max, tau, qdd, A):
    """The stacked law's regular case (module doc): |mu| >= threshold and every torque
    within its bound, the rows solved before their scaling (which changes the measure, not
    the solution), so one square root, off the torque's path:

        A qdd = h,   A = [ M_p ; J_y ] (rows unscaled; e_p for a locked joint),
        h = [ -b_p ; ydd - Jdot_y qd ],   tau = M_a qdd + b_a,
        mu = det(A) / (s sqrt(s2)),   s2 = prod |row|^2 (unlocked passive, J_y rows at or
                                       above their floor), s = prod jscale_k (the others)

    Inputs as :func:`coupling_law_kernel`: M (n, n), b (n,), Jy (r, n), ay, ydd (r,),
    active (r,), passive (n-r,), locked (n,) bool, jscale (r,), policy code, threshold,
    tau_max (r,) N m. Outputs tau (r,) N m (clipped to tau_max under "saturate"), qdd (n,)
    rad/s^2; scratch A (n, n). Returns (mu, ok): ok False where the case does not apply
    (|mu| below the threshold or 0, a torque beyond its bound or not finite, s2 outside
    (0, REGULAR_S2_MAX]); then tau, qdd hold nothing, and :func:`coupling_law_kernel_n`
    decides. Where ok, that kernel gives the same tau, qdd, mu (to rounding: it solves the
    scaled rows). The straight-line forms are this source: the generated control period
    (model.symbolic.generate, unrolled on the closed-form solve) and the exported C's
    regular case (csource.formulas, translated).
    """
    npas = passive.shape[0]
    s2 = 1.0
    scale = 1.0
    for r in range(npas):
        pj = passive[r]
        if locked[pj]:  # the row e_p^T qdd = 0, of norm 1
            for j in range(n):
                A[r, j] = 0.0
            A[r, pj] = 1.0
            qdd[r] = 0.0
        else:
            nrm = 0.0
            for j in range(n):
                A[r, j] = M[pj, j]
                nrm += M[pj, j] * M[pj, j]
            qdd[r] = -b[pj]
            s2 *= nrm
    for k in range(Jy.shape[0]):
        nrm = 0.0
        for j in range(n):
            A[npas + k, j] = Jy[k, j]
            nrm += Jy[k, j] * Jy[k, j]
        if nrm < jscale[k] * jscale[k]:  # |J_y row| below its floor: the floor
            scale *= jscale[k]
        elif nrm > 0.0:
            s2 *= nrm
        qdd[npas + k] = ydd[k] - ay[k]
    mu = 0.0
    ok = s2 > 0.0 and s2 <= REGULAR_S2_MAX
    if ok:
        det = solve_inplace_n(n, A, qdd)
        mu = det / (scale * math.sqrt(s2))
        ok = abs(mu) >= threshold and mu != 0.0
        if ok:
            if active_torques_n(n, M, b, active, tau_max, qdd, tau):
                ok = False  # a torque beyond its bound or not finite
            elif policy == SATURATE:
                for i in range(active.shape[0]):
                    tau[i] = clip_value(tau[i], tau_max[i])
    return mu, ok


@njit(cache=True, _nrt=False, inline="always")
def coupling_law_kernel(M, b, Jy, ay, ydd, active, passive, locked, jscale, policy, threshold,
                        damping, tau_max, tau, qdd, A, A2, rhs):
    """The stacked coupling law (module doc) without allocation.

    Inputs: M (n, n), b (n,), Jy (r, n), ay = Jdot_y qd (r,), ydd (r,), active (r,) and
    passive (n-r,) int indices, locked (n,) bool, jscale (r,) row scales
    (:func:`measure_scales`), policy code, threshold, damping, tau_max (r,). Outputs: tau
    (r,), qdd (n,). Scratch: A, A2 (n, n), rhs (n,).
    Returns (mu, status): SINGULAR when |mu| < threshold (or A is exactly singular) under
    "raise" (tau, qdd zero); TORQUE when the law demands a torque beyond the bound
    (:func:`torque_bound_n`) under "raise" (tau holds the demand). The other policies damp
    until the torque is within the bound, then clip to it (and "saturate" to tau_max).
    """
    return coupling_law_call(M.shape[0], M, b, Jy, ay, ydd, active, passive, locked, jscale,
                             policy, threshold, damping, tau_max, tau, qdd, A, A2, rhs)


@njit(cache=True, _nrt=False, inline="always")
def coupling_law_kernel_n(n, M, b, Jy, ay, ydd, active, passive, locked, jscale, policy,
                          threshold, damping, tau_max, tau, qdd, A, A2, rhs):
    """:func:`coupling_law_kernel` with n given (see :func:`solve_inplace_n`)."""
    build_stacked_n(n, M, b, Jy, ay, ydd, passive, locked, jscale, A, rhs, True)
    for i in range(n):
        qdd[i] = rhs[i]
        for j in range(n):
            A2[i, j] = A[i, j]
    mu = solve_inplace_n(n, A2, qdd)
    status = OK
    lam2 = 0.0
    if abs(mu) < threshold or mu == 0.0:
        if policy == RAISE:
            status = SINGULAR
        else:
            # damped least squares on the scaled rows, damping fading in with |mu|
            ratio = mu / threshold if threshold > 0.0 else 0.0
            lam2 = damping * damping * (1.0 - ratio * ratio)
            if lam2 <= 1e-300:
                lam2 = 1e-300
            damped_solve_n(n, A, rhs, lam2, A2, qdd)
    if status == SINGULAR:
        for i in range(n):
            qdd[i] = 0.0
        for i in range(active.shape[0]):
            tau[i] = 0.0
        return mu, status
    if active_torques_n(n, M, b, active, tau_max, qdd, tau):
        if policy == RAISE:
            return mu, TORQUE
        # damp more until the torque is within the bound: as lam2 grows, qdd -> 0 and
        # tau -> b_a; then clip to the bound (the guarantee)
        if lam2 < damping * damping:
            lam2 = damping * damping
        if lam2 < 1e-8:
            lam2 = 1e-8
        for _ in range(40):
            damped_solve_n(n, A, rhs, lam2, A2, qdd)
            if not active_torques_n(n, M, b, active, tau_max, qdd, tau):
                break
            lam2 *= 10.0
        for i in range(active.shape[0]):
            B = torque_bound_n(n, M, tau_max, i)
            s = tau[i]
            if not s == s:
                s = 0.0
            if s > B:
                s = B
            elif s < -B:
                s = -B
            tau[i] = s
    if policy == SATURATE:
        for i in range(active.shape[0]):
            s = tau[i]
            if s > tau_max[i]:
                s = tau_max[i]
            elif s < -tau_max[i]:
                s = -tau_max[i]
            tau[i] = s
    return mu, status


#: :func:`coupling_law_kernel_n` compiled once as a call, its solves calls too
#: (kernels.cache.called): what the generic kernels (n at run time) use, so that each
#: compiles one call rather than a copy of the law (four eliminations) of its own
_damped_solve_call = called(damped_solve_n, "damped_solve_call", readonly=("A", "rhs"),
                            solve_inplace_n=solve_inplace_call)
coupling_law_call = called(coupling_law_kernel_n, "coupling_law_call",
                           readonly=("M", "b", "Jy", "ay", "ydd", "active", "passive", "locked",
                                     "jscale", "tau_max"),
                           solve_inplace_n=solve_inplace_call, damped_solve_n=_damped_solve_call)


@njit(cache=True, _nrt=False, inline="always")
def measure_from_ws(passive, locked, jscale, ws, n, r):
    """mu = det of the row-scaled [M_p; J_y] from M and J_y already in ``ws`` (jscale (r,):
    the rows' characteristic sizes, passivearm.control.law.measure_scales)."""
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
    planar_kinematics_call(n, P, g, kinds, idx, q, z, ws)
    return measure_from_ws(passive, locked, jscale, ws, n, r)


@njit(cache=True, _nrt=False)
def planar_law(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold, damping,
               tau_max, q, qd, ydd, ws):
    """The coupling law for one state: tau (r,) in ws's tau row, qdd (n,) in its qdd row.

    ydd : (r,) commanded acceleration of the controlled coordinates.
    Returns (mu, status) as :func:`coupling_law_kernel`.
    """
    n = q.shape[0]
    r = kinds.shape[0]
    base = 3 * n + r + 2
    planar_kinematics(P, g, kinds, idx, q, qd, ws)
    return coupling_law_kernel(ws[0:n], ws[base + _B], ws[3 * n:3 * n + r], ws[base + _A],
                               ydd, active, passive, locked, jscale, policy, threshold, damping,
                               tau_max, ws[base + _TAU], ws[base + _QDD], ws[n:2 * n],
                               ws[2 * n:3 * n], ws[base + _RHS])
