"""Compiled closed-loop rollouts of the coupling controller on a planar arm.

One kernel runs what :func:`passivearm.sim.simulate.simulate` runs for a
:class:`~passivearm.control.coupling.CouplingController` on a planar arm, sample by sample:

    t_k = k dt_control,  k = 0 .. N - 1  (N = duration / dt_control + 1 samples)
    (y_d, yd_d, ydd_d) = reference(t_k)                    (reference_kernel)
    ydd* = eq (9),  tau = eq (8) stacked                   (planar_control_step)
    tau clipped to the torque limits; saturated -> integral frozen next period
    (q, qd) <- RK4 over dt_control with tau held          (planar_rk4_core)

so :func:`rollout` returns the same :class:`~passivearm.sim.result.SimResult` as
``simulate`` (a test checks the trajectories agree to 1e-12) at compiled speed, and
:func:`passivearm.batch.rollout_batch` runs many of them over the cores. The first RK4 stage
reuses the controller's M and b (the same kernel at the same state gives the same numbers).

Metrics of a run (:data:`METRICS` order):

    final_error    max_i |y_d,i - y_i| at the last sample (units of y)
    settling_time  first time after which max_i |y_d,i - y_i| <= band stays true (s; NaN if
                   the last sample is outside the band). Default band (band < 0): 2 % of
                   max_i |y_d,i(t_end) - y_i(0)|, at least 1e-9.
    peak_torque    max |tau| over the run, after clipping (N m)
    min_measure    min |mu| over the run;  measure0 = |mu| at t = 0
    steps          samples computed;  status 0 ok, 1 dynamic singularity, 3 torque beyond
                   the bound (both policy "raise"), 2 non-finite state
    max_error      max over the run of max_i |y_d,i - y_i|
    last_measure   mu of the last control step computed (the offending one if status 1)
    band           the settling band used
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

import passivearm._kernel_cache  # noqa: F401  (must precede the kernels)
from passivearm._kernel_cache import copy_with_globals
from passivearm.control.fast import (
    _B,
    _P,
    _TAU,
    _TP,
    NONFINITE,
    REF_EXTERNAL,
    control_step_for,
    integral_bounds,
    pack_reference,
    planar_control_step,
    planar_plan,
    reference_kernel,
    row,
    workspace,
)
from passivearm.control.law import OK, SINGULAR, TORQUE, law_error, measure_scales
from passivearm.errors import ConfigError, NonFiniteError
from passivearm.sim.dynamics import planar_rk4_first, planar_workspace, rk4_first_for

#: length of the state vector S a chunked rollout carries between calls
N_STATE = 12
#: control periods per compiled call of :func:`rollout` (Ctrl-C acts between calls)
CHUNK = 20_000

METRICS = ("final_error", "settling_time", "peak_torque", "min_measure", "measure0", "steps",
           "status", "max_error", "last_measure", "band")
N_METRICS = len(METRICS)


def _planar_rollout_kernel(P, g, kinds, idx, active, passive, locked, jscale, policy, threshold,
                           damping, tau_max, kp, kv, ki, zlim, feedforward, ref_kind, R, q, qd,
                           dt, nsub, N, band, ws, rk, tau_full, yref, z, keep, T_q, T_qd, T_tau,
                           T_mu, T_y, T_ref, T_tip, metrics, S, k0, k1):
    """Samples k0 <= k < min(k1, N) of one closed-loop run (module doc); q, qd (n,) are
    advanced in place. A run is one call with k0 = 0, k1 = N, or consecutive calls (k0 = 0,
    then k0 = the previous k1) that leave Python in between, so Ctrl-C acts between chunks.

    yref (3, r), z (r,), tau_full (n,) scratch; ws :func:`~passivearm.control.fast.workspace`,
    rk :func:`~passivearm.sim.dynamics.planar_workspace`. If ``keep``, row k of T_q, T_qd (N, n),
    T_tau, T_y, T_ref (N, r), T_mu (N,), T_tip (N, 2) is sample k. metrics (10,) out (METRICS,
    of the run so far). S (N_STATE,): the loop's state carried from chunk to chunk (with z).
    Returns the status (OK while the run may continue).
    """
    # The one copy of the run. Its globals NJ, _CONTROL_STEP and _RK4_FIRST are 0, the
    # generic control step and RK4 here; in the copies of rollout_kernel_for(n) they are n and
    # the control step and RK4 compiled for n (numba freezes globals as constants).
    n = q.shape[0] if NJ == 0 else NJ
    r = kinds.shape[0]
    base = 3 * n + r + 2
    h = dt / nsub
    y_d = yref[0]
    yd_d = yref[1]
    ydd_d = yref[2]
    if k0 == 0:
        for i in range(r):
            z[i] = 0.0
        S[0] = math.nan   # t_prev
        S[1] = 0.0        # saturated
        S[2] = 0.0        # peak
        S[3] = math.inf   # min |mu|
        S[4] = math.nan   # |mu| at t = 0
        S[5] = 0.0        # max error
        S[6] = math.nan   # error of the last sample
        S[7] = -1.0       # last sample outside the band
        S[8] = OK         # status
        S[9] = 0.0        # samples done
        S[10] = math.nan  # last mu
        S[11] = band
    t_prev = S[0]
    saturated = S[1] != 0.0
    peak = S[2]
    min_mu = S[3]
    mu0 = S[4]
    max_err = S[5]
    err = S[6]
    last_bad = int(S[7])
    status = int(S[8])
    done = int(S[9])
    last_mu = S[10]
    band = S[11]
    tau = ws[base + _TAU]
    y = ws[base + _P]
    if k0 == 0 and band < 0.0:  # default band: 2 % of max |y_d(t_end) - y(0)| (floor 1e-9)
        reference_kernel(ref_kind, R, (N - 1) * dt, y_d, yd_d, ydd_d)
        for i in range(r):
            tau_full[i] = y_d[i]
    kend = k1 if k1 < N else N
    if status != OK:
        kend = k0
    for k in range(k0, kend):
        t = k * dt
        reference_kernel(ref_kind, R, t, y_d, yd_d, ydd_d)
        if not feedforward:
            for i in range(r):
                ydd_d[i] = 0.0
        mu, status = _CONTROL_STEP(P, g, kinds, idx, active, passive, locked, jscale, policy,
                                   threshold, damping, tau_max, kp, kv, ki, zlim, t, q, qd, y_d,
                                   yd_d, ydd_d, z, t_prev, saturated, ws)
        t_prev = t
        last_mu = mu
        if status != OK:
            break
        if k == 0 and band < 0.0:
            band = 0.0
            for i in range(r):
                d = 0.02 * abs(tau_full[i] - y[i])
                if d > band:
                    band = d
            if band < 1e-9:
                band = 1e-9
        sat = False
        for i in range(n):
            tau_full[i] = 0.0
        err = 0.0
        for i in range(r):
            c = tau[i]
            if c > tau_max[i]:
                c = tau_max[i]
                sat = True
            elif c < -tau_max[i]:
                c = -tau_max[i]
                sat = True
            tau[i] = c
            tau_full[active[i]] = c
            if abs(c) > peak:
                peak = abs(c)
            e = abs(y_d[i] - y[i])
            if e > err:
                err = e
        saturated = sat
        if err > max_err:
            max_err = err
        if err > band:
            last_bad = k
        a = abs(mu)
        if k == 0:
            mu0 = a
        if a < min_mu:
            min_mu = a
        if keep:
            for i in range(n):
                T_q[k, i] = q[i]
                T_qd[k, i] = qd[i]
            for i in range(r):
                T_tau[k, i] = tau[i]
                T_y[k, i] = y[i]
                T_ref[k, i] = y_d[i]
            T_mu[k] = mu
            T_tip[k, 0] = ws[base + _TP, 0]
            T_tip[k, 1] = ws[base + _TP, 1]
        done = k + 1
        if k < N - 1:
            _RK4_FIRST(P, g, q, qd, tau_full, locked, h, nsub, rk, ws[0:n], ws[base + _B])
            for i in range(n):
                if not (math.isfinite(q[i]) and math.isfinite(qd[i])):
                    status = NONFINITE
            if status != OK:
                done = k  # as simulate(): the run so far excludes the diverging sample
                break
    S[0] = t_prev
    S[1] = 1.0 if saturated else 0.0
    S[2] = peak
    S[3] = min_mu
    S[4] = mu0
    S[5] = max_err
    S[6] = err
    S[7] = last_bad
    S[8] = status
    S[9] = done
    S[10] = last_mu
    S[11] = band
    metrics[0] = err
    if status != OK or last_bad == done - 1:
        metrics[1] = math.nan
    else:
        metrics[1] = (last_bad + 1) * dt
    metrics[2] = peak
    metrics[3] = min_mu
    metrics[4] = mu0
    metrics[5] = done
    metrics[6] = status
    metrics[7] = max_err
    metrics[8] = last_mu
    metrics[9] = band
    return status


NJ = 0
_CONTROL_STEP = planar_control_step
_RK4_FIRST = planar_rk4_first
planar_rollout_kernel = njit(cache=True, _nrt=False)(copy_with_globals(
    _planar_rollout_kernel, "planar_rollout_kernel"))

#: joint counts for which :func:`rollout_kernel_for` compiles a specialised kernel
SPECIALISED_N = (2, 3)
_SPECIALISED = {}


def rollout_kernel_for(n: int):
    """:func:`planar_rollout_kernel` compiled for n joints: the same source with n a
    compile-time constant, calling the control step and the RK4 step compiled for n
    (:func:`~passivearm.control.fast.control_step_for`,
    :func:`~passivearm.sim.dynamics.rk4_first_for`), so LLVM unrolls every loop over the
    joints and keeps the small arrays in registers; the same operations in the same order,
    hence the same numbers (tested). For n outside :data:`SPECIALISED_N` the generic kernel.
    """
    if n not in SPECIALISED_N:
        return planar_rollout_kernel
    k = _SPECIALISED.get(n)
    if k is None:
        k = _SPECIALISED[n] = njit(cache=True, _nrt=False)(copy_with_globals(
            _planar_rollout_kernel, f"planar_rollout_kernel_n{n}", NJ=n,
            _CONTROL_STEP=control_step_for(n), _RK4_FIRST=rk4_first_for(n)))
    return k


def controller_arrays(controller):
    """The packed arrays of a CouplingController for the rollout kernel:
    (plan, kp, kv, ki, zlim, ref_kind, R). :class:`ConfigError` if it cannot be compiled."""
    plan = planar_plan(controller.arm, controller.coords)
    if plan is None:
        raise ConfigError("compiled rollouts need a planar arm (n >= 2) and planar coordinates;"
                          " use passivearm.sim.simulate for other arms")
    if controller.reference is None:
        raise ConfigError("compiled rollouts need a reference (e.g. Step([0.05])); the "
                          "controller has none")
    kind, R = pack_reference(controller.reference, plan.r)
    if kind == REF_EXTERNAL:
        raise ConfigError(f"compiled rollouts support Step, Ramp and ConstantVelocity "
                          f"references, not {type(controller.reference).__name__}; use "
                          "passivearm.sim.simulate")
    g = controller.gains
    return (plan, np.ascontiguousarray(g.kp, float), np.ascontiguousarray(g.kv, float),
            np.ascontiguousarray(g.ki, float), integral_bounds(g, plan.r), kind, R)


def rollout(controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
            substeps: int = 1, locked=None, band: float | None = None, meta=None):
    """Compiled :func:`~passivearm.sim.simulate.simulate` of a CouplingController on its own
    (planar) arm: the same :class:`~passivearm.sim.result.SimResult` (module doc).

    Parameters
    ----------
    controller : CouplingController of a PlanarArm with a Step, Ramp or ConstantVelocity
        reference.  q0, qd0 : (n,) initial state (rad, rad/s).  duration : s.
    dt_control : control period, s.  substeps : RK4 steps per period.
    locked : joints locked throughout (their brakes engage at t = 0 with the impact).
    band : settling band for the metrics, units of y (default: 2 % of the step, see the
        module doc).

    Returns
    -------
    SimResult, with ``meta["metrics"]`` the run's metrics (dict, module doc).
    Raises DynamicSingularityError / NonFiniteError like simulate, with ``result`` attached.
    """
    from passivearm.sim.result import SimResult
    from passivearm.sim.simulate import Simulator, control_steps, record_plan

    arm = controller.arm
    plan, kp, kv, ki, zlim, kind, R = controller_arrays(controller)
    sim = Simulator(arm, dt_control=dt_control, substeps=substeps)
    N = control_steps(duration, sim.dt_control) + 1
    n, r = plan.n, plan.r
    record_plan(N - 1, 1, 8 * (3 * n + 4 * r + 3) + n, None,
                advice="shorten the run, or use passivearm.sim.simulate with record_every")
    q, qd = sim.reset(q0, qd0, locked)
    q, qd = q.copy(), qd.copy()
    lk = sim.locked.copy()
    T = dict(q=np.empty((N, n)), qd=np.empty((N, n)), tau=np.empty((N, r)),
             measure=np.empty(N), y=np.empty((N, r)), ref=np.empty((N, r)), tip=np.empty((N, 2)))
    metrics = np.empty(N_METRICS)
    band = -1.0 if band is None else float(band)
    pol = controller.policy
    ws = workspace(n, r)
    kernel = rollout_kernel_for(n)
    args = (plan.P, plan.g, plan.kinds, plan.idx, plan.active, plan.passive, lk,
            measure_scales(controller.coords), pol.code, pol.threshold, pol.damping,
            arm.actuation.torque_limit_array, kp, kv, ki, zlim, bool(controller.feedforward),
            kind, R, q, qd, float(dt_control), int(substeps), N, band, ws, planar_workspace(n),
            np.zeros(n), np.zeros((3, r)), np.zeros(r), True, T["q"], T["qd"], T["tau"],
            T["measure"], T["y"], T["ref"], T["tip"], metrics, np.zeros(N_STATE))
    # in chunks of CHUNK periods (fewer when the RK4 substeps are many): Python runs
    # between them, so Ctrl-C stops a long run promptly
    step = max(1, CHUNK // max(1, int(substeps)))
    k0 = 0
    while True:
        status = kernel(*args, k0, k0 + step)
        k0 += step
        if status != OK or k0 >= N:
            break
    done = int(metrics[5])
    mdict = {k: float(v) for k, v in zip(METRICS, metrics, strict=True)}
    res = SimResult(t=np.arange(done) * dt_control, q=T["q"][:done], qd=T["qd"][:done],
                    tau=T["tau"][:done], locked=np.repeat(lk[None], done, axis=0),
                    measure=T["measure"][:done], p=T["tip"][:done], ref=T["ref"][:done],
                    joint_names=tuple(arm.joint_names), coord_names=("x", "y"),
                    controlled=tuple(controller.controlled),
                    meta={"arm": getattr(arm, "name", type(arm).__name__),
                          "controller": repr(controller), "dt_control": dt_control,
                          "substeps": substeps, "duration": duration,
                          "q0": np.asarray(q0).tolist(), "engine": "compiled rollout",
                          "metrics": mdict, **(meta or {})})
    if status in (SINGULAR, TORQUE):
        t = done * dt_control
        mu = mdict["last_measure"]
        e = law_error(status, mu, ws[row(n, r, "tau"), :r], arm.actuation.torque_limit_array,
                      ws[0:n], threshold=pol.threshold,
                      where=f" at t={t:.4g} s controlling {list(controller.controlled)}")
        e.result = res
        raise e
    if status == NONFINITE:
        e = NonFiniteError(f"simulation diverged at t={done * dt_control:g} s (the state is "
                           "no longer finite): check that the reference is reachable, then "
                           "reduce the gains or the time step")
        e.result = res
        raise e
    return res


__all__ = ["CHUNK", "METRICS", "N_METRICS", "N_STATE", "SPECIALISED_N", "controller_arrays",
           "planar_rollout_kernel", "rollout", "rollout_kernel_for"]
