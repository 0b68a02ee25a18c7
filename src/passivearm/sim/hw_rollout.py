"""Compiled rollouts with hardware effects and model error: packing and the Python entry
points of the kernels in :mod:`passivearm.kernels.hw` (model and equations there, docs/method.md
section 12): :func:`rollout_effects` (one run, equal to ``simulate`` on the same seed) and
the tables of the batched rollouts (:func:`passivearm.analysis.batch.rollout_batch` with
``plant=``, ``effects=``, ``seeds=``).
"""

from __future__ import annotations

import numpy as np

from passivearm.control.estimation import FiniteDifference, ModelKalman
from passivearm.control.law import SINGULAR, TORQUE
from passivearm.errors import ConfigError, InputError
from passivearm.kernels.effects import J_K0, J_K1
from passivearm.kernels.hw import (
    V_DIFFERENCE,
    V_KALMAN,
    V_MEASURED,
    hw_batch_kernel,
    hw_rollout_kernel,
    plant_scratch,
)
from passivearm.kernels.law import NONFINITE
from passivearm.kernels.scratch import TRACE, block_views, block_widths, row, workspace
from passivearm.model.planar import PlanarArm
from passivearm.sim.effects import Effects
from passivearm.sim.pipeline import velocity_estimator
from passivearm.sim.plant import EffectPlant, effect_tables
from passivearm.sim.result import SimResult
from passivearm.sim.rollout import METRICS, N_METRICS, rollout_record, stop_error
from passivearm.sim.simulator import Simulator
from passivearm.sim.timing import (
    control_steps,
    control_timing,
    record_plan,
    whole_period_note,
    whole_steps,
)


# -- packing and the Python entry points ------------------------------------------------------
def pack_effects(plant, effects, dt_control: float, model=None):
    """The packed tables of ``effects`` on ``plant`` (module doc), the effect fields of the
    parameter record (:func:`passivearm.control.fast.controller_record`): a dict with PP,
    gp, EJ, EA, vmode, valpha, delay, jitter, has_force. :class:`ConfigError` for what the
    kernel does not run (schedules of brake events, forces at frames other than the tip, an
    explicit estimator object other than the built-in ones)."""
    effects = effects or Effects()
    effects.check(plant, dt_control)
    EJ, EA = effect_tables(plant, effects, dt_control)
    est = velocity_estimator(effects, plant, model if model is not None else plant,
                             dt_control)
    vmode, valpha = V_MEASURED, 0.0
    if isinstance(est, FiniteDifference):
        vmode, valpha = V_DIFFERENCE, est.a
    elif isinstance(est, ModelKalman):
        vmode = V_KALMAN
        EJ[:, J_K0], EJ[:, J_K1] = est.K[:, 0], est.K[:, 1]
    elif est is not None:
        raise ConfigError(f"the compiled rollout runs the built-in velocity estimators, not "
                          f"{type(est).__name__}; use passivearm.sim.simulate")
    for d in effects.disturbances:
        if d.force is not None and d.frame != "tip":
            raise ConfigError("the compiled rollout applies forces at the tip only")
    # PP and gp: writable copies, like the record's views the rollout kernel hands the plant
    # step: numba compiles one copy of a kernel per array type, and the read-only
    # plant.params or plant.gravity would be another (the plant step called directly on
    # these tables, tests/sim/test_effect_plant.py, compiled _plant_steps twice)
    return {"PP": np.array(plant.params, dtype=float, order="C"),
            "gp": np.array(plant.gravity, dtype=float, order="C"), "EJ": EJ, "EA": EA,
            "vmode": vmode, "valpha": float(valpha), "delay": int(effects.delay),
            "jitter": float(effects.jitter),
            "has_force": any(d.force is not None for d in effects.disturbances)}


def disturbance_tables(plant, effects, N: int, dt_control: float):
    """DTQ (N, n) joint torques and DF (N, 2) tip force at the control instants, and whether
    there is a force; :func:`disturbance_block` packs them for the kernel."""
    n = plant.n
    DTQ, DF = np.zeros((N, n)), np.zeros((N, 2))
    has_force = False
    for d in (effects.disturbances if effects is not None else ()):
        for k in range(N):
            v = d.value(k * dt_control)
            if d.torque is not None:
                DTQ[k, plant.joint_index(d.joint)] += v
            else:
                DF[k] += v
        has_force = has_force or d.force is not None
    return DTQ, DF, has_force


def disturbance_block(DTQ, DF) -> np.ndarray:
    """The disturbance block X of the kernel (kernels.scratch.DISTURBANCE: DTQ, then DF)."""
    return np.concatenate([np.ravel(DTQ), np.ravel(DF)])


def draws_block(d) -> np.ndarray:
    """The draws block Z of the kernel (kernels.scratch.DRAWS: zq, zqd, ztau, ujit) of the
    EffectDraws d."""
    return np.concatenate([np.ravel(d.zq), np.ravel(d.zqd), np.ravel(d.ztau), np.ravel(d.ujit)])


def rollout_effects(controller, *, plant=None, effects=None, rng=None, q0, qd0=None,
                    duration: float, dt_control: float = 1e-3, substeps: int = 1, locked=None,
                    band: float | None = None, meta=None):
    """Compiled :func:`~passivearm.sim.simulate.simulate` of a CouplingController (on its
    model arm) driving ``plant`` (default the model) with ``effects``, random numbers drawn
    from ``rng`` exactly as ``simulate`` draws them: the same SimResult (with ``signals``
    q_meas, qd_meas, tau_applied) and ``meta["metrics"]`` as
    :func:`passivearm.sim.rollout.rollout` (whole control periods up to ``duration``,
    with its note when that ends before it)."""
    dt_control, substeps = control_timing(dt_control, substeps)
    steps = whole_steps(duration, dt_control)  # whole periods (rollout's rule)
    drawn = control_steps(duration, dt_control) + 1  # as many draws as simulate makes
    if effects is not None and not isinstance(effects, Effects):
        raise InputError(f"effects = {effects!r} must be a passivearm.sim.effects.Effects")
    model = controller.arm
    plant = plant if plant is not None else model
    if plant.n != model.n or plant.actuation.active != model.actuation.active:
        raise ConfigError("the plant and the controller's arm must have the same joints and "
                          "motors")
    if not isinstance(plant, PlanarArm):
        raise ConfigError("the compiled rollout needs a planar plant; use simulate")
    effects = effects or Effects()
    pk = pack_effects(plant, effects, dt_control, model)
    rec = rollout_record(controller, effects=pk)
    sim = Simulator(plant, dt_control=dt_control)
    lk = sim._lock_mask(locked)
    ep = EffectPlant(plant, effects)
    q, qd = plant.check_state(q0, qd0)
    ep.reset_state(q, qd, lk)
    q, qd = ep.q.copy(), ep.qd.copy()
    N = steps + 1
    n, r = model.n, controller.r
    record_plan(steps, 1, 8 * (5 * n + 5 * r + 3), None, bytes_per_step=8 * (3 * n + r + 3),
                advice="shorten the run, or use passivearm.sim.simulate with record_every")
    d = effects.draws(rng, drawn, n, r)
    Z = draws_block(type(d)(*(a[:N] for a in d)))
    DTQ, DF, _ = disturbance_tables(plant, effects, N, dt_control)
    widths = block_widths(TRACE, n, r)
    block = np.empty(N * sum(w for _, w in widths))
    T = block_views(block, N, widths)
    metrics = np.empty(N_METRICS)
    ws = workspace(n, r)
    status = hw_rollout_kernel(
        rec.F, rec.I, lk, q, qd, disturbance_block(DTQ, DF), Z, ws, plant_scratch(n, r),
        float(dt_control), int(substeps), N, -1.0 if band is None else float(band), True,
        block, metrics)
    done = int(metrics[5])
    mdict = {k: float(v) for k, v in zip(METRICS, metrics, strict=True)}
    from passivearm.model.describe import describe_arm

    res = SimResult(t=np.arange(done) * dt_control, q=T["q"][:done], qd=T["qd"][:done],
                    tau=T["tau"][:done], locked=np.repeat(lk[None], done, axis=0),
                    arm_spec=describe_arm(plant),  # the viewer draws the arm
                    measure=T["measure"][:done], p=T["tip"][:done], ref=T["ref"][:done],
                    joint_names=tuple(plant.joint_names), coord_names=("x", "y"),
                    controlled=tuple(controller.controlled),
                    meta={"arm": getattr(plant, "name", "planar"),
                          "controller": repr(controller), "dt_control": dt_control,
                          "substeps": substeps, "duration": duration,
                          "q0": np.asarray(q0).tolist(), "engine": "compiled rollout (effects)",
                          "effects": repr(effects), "metrics": mdict,
                          **whole_period_note(duration, dt_control, N - 1), **(meta or {})},
                    signals={"q_meas": T["q_meas"][:done], "qd_meas": T["qd_meas"][:done],
                             "tau_applied": T["tau_applied"][:done]})
    if status in (SINGULAR, TORQUE, NONFINITE):
        e = stop_error(status, done * dt_control, controller, mdict["last_measure"],
                       ws[row(n, r, "tau"), :r], ws[0:n])
        e.result = res
        raise e
    return res


def batch_effects(arm, plants, effects, seeds, M: int, N: int, dt_control: float):
    """Per-rollout tables for :func:`hw_batch_kernel`: ``packs`` (M effect tables of
    :func:`pack_effects`, the effect fields of each rollout's record), ``ZS`` (M, ...) the
    draws blocks, ``X`` the shared disturbance block, the plants and effects. ``plants``:
    None, one arm or M arms; ``effects``: None, one Effects or M of them (their delay,
    jitter, velocity mode and disturbances must agree); ``seeds``: None or M ints (rng =
    default_rng(seed_m))."""
    def per(x, what):
        if x is None or not isinstance(x, (list, tuple)):
            return [x] * M
        if len(x) != M:
            raise ConfigError(f"{len(x)} {what} given for {M} rollouts; give one or {M}")
        return list(x)

    pl = [p if p is not None else arm for p in per(plants, "plants")]
    ef = [e if e is not None else Effects() for e in per(effects, "effects")]
    sd = per(None if seeds is None else list(seeds), "seeds")
    n, r = arm.n, arm.actuation.r
    packs = [pack_effects(p, e, dt_control, arm) for p, e in zip(pl, ef, strict=True)]
    shared = {(pk["vmode"], pk["delay"], pk["jitter"]) for pk in packs}
    if len(shared) > 1:
        raise ConfigError("the rollouts of one batch must share the delay, the jitter and the "
                          "velocity estimator; split the batch")
    if any(e.disturbances != ef[0].disturbances for e in ef):
        raise ConfigError("the rollouts of one batch must share the disturbances")
    for p in pl:
        if p.n != n or p.actuation.active != arm.actuation.active:
            raise ConfigError("every plant of a batch must have the controller arm's joints")
    ZS = np.array([draws_block(e.draws(None if s is None else np.random.default_rng(int(s)),
                                       N, n, r)) for e, s in zip(ef, sd, strict=True)])
    DTQ, DF, _ = disturbance_tables(pl[0], ef[0], N, dt_control)
    return dict(packs=packs, ZS=np.ascontiguousarray(ZS), X=disturbance_block(DTQ, DF),
                plants=pl, effects=ef)


__all__ = ["batch_effects", "disturbance_block", "disturbance_tables", "draws_block",
           "hw_batch_kernel", "pack_effects",
           "plant_scratch", "rollout_effects"]
