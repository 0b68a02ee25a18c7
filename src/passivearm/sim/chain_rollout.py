"""Compiled closed-loop rollouts of a CouplingController on a URDF or MJCF arm (the
counterpart of :func:`passivearm.sim.rollout.rollout` for planar arms).

The arm's M, b and the controlled coordinates' y, J_y, Jdot_y qd are straight-line code
generated from its symbolic model when first asked for (passivearm.model.symbolic.chain;
CasADi, the ``codegen`` extra) and compiled with numba once per arm and coordinates (cached
on disk); the loop is :mod:`passivearm.kernels.chain`: what
:func:`~passivearm.sim.simulate.simulate` runs for the controller (reference, eq 9, the
stacked law, torque clipping and anti-windup, RK4 with the brakes held), with the same
numbers to rounding (tests/sim/test_chain_rollout.py: 1e-9 over the run).
"""

from __future__ import annotations

import numpy as np

from passivearm.control.law import TORQUE
from passivearm.errors import ConfigError
from passivearm.kernels.chain import RK_ROWS, chain_rollout_kernel, chain_scratch_rows
from passivearm.kernels.law import NONFINITE, SINGULAR
from passivearm.kernels.record import I_FF, I_POLICY, I_REF
from passivearm.sim.engine import new_stops, stop_hits
from passivearm.sim.result import SimResult
from passivearm.sim.rollout import rollout_record, stop_error
from passivearm.sim.simulator import Simulator
from passivearm.sim.status import assess, default_settle_time
from passivearm.sim.timing import whole_period_note, whole_steps


def chain_rollout(controller, *, q0, qd0=None, duration: float, dt_control: float = 1e-3,
                  substeps: int = 1, locked=None, meta=None, limits: bool = True) -> SimResult:
    """Compiled ``simulate(controller.arm, controller, ...)`` for a URDF or MJCF arm (module
    doc): q0, qd0 (n,) rad (m for slides), duration s, dt_control s, substeps RK4 steps per
    period, locked joints held throughout (whole control periods up to ``duration``, as
    :func:`~passivearm.sim.rollout.rollout`, with its note when that ends before);
    ``limits``: the joints' stops at the file's ranges, as the built-in
    :class:`~passivearm.sim.simulate.Simulator` models them (hits in
    ``meta["joint_stops"]``). Returns the SimResult (t, q, qd, tau, measure, ref; p holds the
    controlled coordinates y; ``status`` judged as simulate's, on first read); raises
    DynamicSingularityError / NonFiniteError like simulate, with ``result`` attached.
    ConfigError for a planar arm (use rollout) or a reference that is not a Step, Ramp or
    ConstantVelocity."""
    from passivearm._optional import require

    require("casadi", "codegen", "compiled rollouts of URDF/MJCF arms")
    from passivearm.model.symbolic.chain import chain_terms

    arm = controller.arm
    if type(arm).__name__ not in ("UrdfArm", "MjcfArm"):
        raise ConfigError("chain_rollout runs URDF and MJCF arms; for a PlanarArm use "
                          "passivearm.sim.rollout.rollout")
    if not (np.isfinite(duration) and duration > 0):
        raise ConfigError(f"duration must be a positive time in s, got {duration}")
    r = controller.r
    rec = rollout_record(controller, planar=False)  # the controller's parameter record
    kind = int(rec.I[I_REF])
    fns = chain_terms(arm, controller.coords)
    sim = Simulator(arm, dt_control=dt_control, substeps=substeps, limits=limits)
    q, qd = sim.reset(q0, qd0, locked)
    q, qd = q.copy(), qd.copy()
    lk = sim.locked.copy()
    n = arm.n
    N = whole_steps(duration, sim.dt_control) + 1  # whole periods, as rollout
    act = arm.actuation
    T = dict(q=np.empty((N, n)), qd=np.empty((N, n)), tau=np.empty((N, r)), mu=np.empty(N),
             y=np.empty((N, r)), ref=np.empty((N, r)))
    W = np.zeros((chain_scratch_rows(n, r), max(n, 1)))
    L = np.asarray(getattr(arm, "joint_limits", np.tile([-np.inf, np.inf], (n, 1))), float)
    use_stops = bool(limits and np.isfinite(L).any())
    stops = new_stops(n)
    status, done = chain_rollout_kernel(
        fns.addresses, rec["active"], rec["passive"], lk, rec["jscale"], int(rec.I[I_POLICY]),
        float(rec["threshold"][0]), float(rec["damping"][0]), rec["tau_max"], rec["kp"],
        rec["kv"], rec["ki"], rec["zlim"], bool(rec.I[I_FF]), kind, rec["R"], q, qd,
        float(dt_control), int(substeps), N, W, np.zeros((RK_ROWS, n)), T["q"], T["qd"],
        T["tau"], T["mu"], T["y"], T["ref"], use_stops, np.ascontiguousarray(L[:, 0]),
        np.ascontiguousarray(L[:, 1]), np.zeros(n, np.bool_), np.zeros(n), stops)
    from passivearm.model.describe import describe_arm

    res = SimResult(t=np.arange(done) * dt_control, q=T["q"][:done], qd=T["qd"][:done],
                    tau=T["tau"][:done], locked=np.repeat(lk[None], done, axis=0),
                    arm_spec=describe_arm(arm),  # the viewer draws the arm
                    measure=T["mu"][:done], p=T["y"][:done], ref=T["ref"][:done],
                    joint_names=tuple(arm.joint_names),
                    coord_names=tuple(controller.coords.names),
                    controlled=tuple(controller.controlled),
                    meta={"arm": getattr(arm, "name", type(arm).__name__),
                          "controller": repr(controller), "dt_control": dt_control,
                          "substeps": substeps, "duration": duration,
                          "t_settle": default_settle_time(controller, duration),
                          "engine": "compiled chain rollout (generated terms)",
                          **({"joint_stops": stop_hits(arm, stops, L[:, 0], L[:, 1],
                                                       "the built-in engine's inelastic stop")}
                             if use_stops else {}),
                          **whole_period_note(duration, sim.dt_control, N - 1),
                          **(meta or {})},
                    active=tuple(int(i) for i in act.active),
                    joint_kinds=tuple(arm.joint_kinds))
    tmax = act.torque_limit_array

    def verdict(error=None):
        return lambda rr: assess(rr, torque_limit=tmax, joint_limits=L, error=error,
                                 controlled_values=rr.p)

    res.defer_status(verdict())
    if status in (SINGULAR, TORQUE, NONFINITE):
        e = stop_error(status, done * dt_control, controller, float(T["mu"][done]),
                       W[3 * n + r + 5, :r], W[0:n])
        res.defer_status(verdict(e))
        e.result = res
        raise e
    return res


__all__ = ["chain_rollout"]
