"""The unit of work of a sweep: a chunk of rollouts of one (controller, perturbation, size) cell.

:func:`run_chunk` runs rollouts lo..hi-1 of a cell and returns their metrics (arrays, one
entry per rollout). Every perturbation is one of the hardware effects of
:mod:`passivearm.sim.effects` (docs/method.md section 12) or a model error
(:func:`passivearm.model.perturb.perturb`), through
:meth:`passivearm.robustness.spec.Effects.hardware`:

* model error: the plant is a copy of the controller's arm with one parameter scaled by
  (1 + e) on every link; the controller keeps the nominal model;
* position noise, encoder resolution: ``Sensor(noise=, resolution=)`` (the controller sees
  q + noise, rounded to the count grid; the velocity is the tachometer's, unperturbed);
* torque noise, torque lag: ``Actuator(noise_std=, lag=)`` (noise drawn once per period, the
  lag a first-order filter of the motor torque inside the plant's integration);
* computation delay: ``Effects(delay=k)``; brake delay and holding torque:
  ``Brake(engage_delay=, release_delay=, holding_torque=)`` (a finite brake slips when the
  load exceeds its holding torque, sticks again when the joint stops).

The coupling controllers (``coupling_y``, ``coupling_x``, ``joint_space``) run a chunk as ONE
compiled batched call, :func:`passivearm.analysis.batch.rollout_batch` with per-rollout
``plant=``, ``effects=`` and ``seeds=`` (the hardware-effects kernel
:func:`passivearm.kernels.hw.hw_batch_kernel`, one thread: the workers are the parallelism);
the switching supervisor and brake point-to-point are Python controllers and run the readable
simulator :func:`passivearm.sim.simulate` with the same effects, rollout after rollout. Both
draw rollout k's noise from ``default_rng(seed_k)`` (:func:`rollout_rngs`), so the readable
simulator equals the compiled batch on the same rollouts (tested to 1e-12).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass

import numpy as np

from passivearm.errors import (
    DynamicSingularityError,
    NonFiniteError,
    PassiveArmError,
    PlanningError,
    UnreachableError,
)
from passivearm.model.perturb import perturb
from passivearm.robustness.spec import (
    CONTROLLERS,
    PERTURBATIONS,
    TORQUE_LIMIT,
    Criteria,
    Effects,
)

#: status codes of a rollout
OK, SINGULAR, DIVERGED, PLAN_FAILED, CONTROL_ERROR = 0, 1, 2, 3, 4
STATUS_NAMES = {OK: "ok", SINGULAR: "dynamic singularity", DIVERGED: "diverged",
                PLAN_FAILED: "planning failed", CONTROL_ERROR: "controller error"}
#: the metrics of a chunk, one array entry per rollout
FIELDS = ("sample", "success", "error", "peak_torque", "status", "time", "compiled")
#: the dtype of each field (a stored chunk with another is not used:
#: :meth:`passivearm.robustness.store.ChunkStore.load`)
DTYPES = {"sample": np.int64, "success": np.bool_, "error": np.float64,
          "peak_torque": np.float64, "status": np.int64, "time": np.float64,
          "compiled": np.bool_}
DT_CONTROL = 1e-3
#: status of the compiled kernels -> status of a rollout (3: the coupling law's torque bound,
#: an UnboundedTorqueError, a dynamic singularity in the readable path)
_KERNEL_STATUS = {0: OK, 1: SINGULAR, 2: DIVERGED, 3: SINGULAR}


def package_version() -> str:
    from passivearm._version import __version__

    return __version__


@dataclass(frozen=True)
class ChunkSpec:
    """Rollouts lo..hi-1 of one cell. perturbation ``"nominal"`` (no effect) or
    ``"workspace"`` (ptp map: sample k is goal k of ``goals``) or a name of
    :data:`~passivearm.robustness.spec.PERTURBATIONS`."""

    controller: str
    perturbation: str
    size: float
    lo: int
    hi: int
    seed: int
    criteria: Criteria = Criteria()
    goals: tuple = ()
    version: str = ""

    def config(self) -> dict:
        """Everything the chunk's numbers depend on (JSON-ready)."""
        c = CONTROLLERS[self.controller]
        return {"controller": c.as_dict(), "perturbation": self.perturbation,
                "size": self.size, "lo": self.lo, "hi": self.hi, "seed": self.seed,
                "criteria": vars(self.criteria), "goals": [list(g) for g in self.goals],
                "dt_control": DT_CONTROL, "torque_limit": TORQUE_LIMIT,
                "version": self.version or package_version()}

    @property
    def key(self) -> str:
        """Hash of :meth:`config` (hex, 24 characters): the chunk's name in the store."""
        blob = json.dumps(self.config(), sort_keys=True, default=float).encode()
        return hashlib.sha256(blob).hexdigest()[:24]

    @property
    def cell(self) -> int:
        """Integer id of the cell (controller, perturbation, size) for the random streams."""
        blob = json.dumps([self.controller, self.perturbation, float(self.size)]).encode()
        return int.from_bytes(hashlib.sha256(blob).digest()[:8], "little")

    def __len__(self):
        return self.hi - self.lo


def rollout_rngs(seed: int, cell: int, k: int):
    """(task generator, effects generator, simulation seed) of rollout k of a cell, from the
    three children of SeedSequence(seed, spawn_key=(cell, k)): independent of chunking and of
    the worker. The simulation draws its noise from ``default_rng(simulation seed)`` (an int
    < 2**63, the ``seeds=`` of :func:`passivearm.analysis.batch.rollout_batch`)."""
    ss = np.random.SeedSequence(seed, spawn_key=(cell, k))
    task, eff, sim = ss.spawn(3)
    return (np.random.default_rng(task), np.random.default_rng(eff),
            int(sim.generate_state(1, np.uint64)[0] >> np.uint64(1)))


def model_arm():
    """The controllers' model: the paper's arm with the motor limited to TORQUE_LIMIT."""
    from passivearm.model.planar import paper_arm

    return paper_arm(torque_limit=TORQUE_LIMIT)


def perturbed_arm(arm, model_error):
    """A copy of PlanarArm ``arm`` with each (parameter, e) of ``model_error`` scaled by
    (1 + e) on every link (parameters: PlanarArm argument names), through
    :func:`passivearm.model.perturb.perturb` (the one model-error implementation)."""
    if not model_error:
        return arm
    spec: dict[str, float] = {}
    for name, e in model_error:
        spec[name] = spec.get(name, 1.0) * (1.0 + e)
    return perturb(arm, spec)


def start_posture(arm, cspec, rng_task, k: int) -> np.ndarray:
    """Start posture of sample k: the tip in a disc of radius ``jitter`` around the nominal
    start (area-uniform; sample 0 exactly the nominal start), inverse kinematics on the
    controller's branch."""
    x, y = cspec.start
    if k > 0 and cspec.jitter > 0:
        rad = cspec.jitter * math.sqrt(rng_task.uniform())
        ang = rng_task.uniform(-math.pi, math.pi)
        x, y = x + rad * math.cos(ang), y + rad * math.sin(ang)
    return arm.inverse_kinematics(x, y, branch=cspec.branch)


def _effects(spec: ChunkSpec, rng, n) -> Effects:
    if spec.perturbation in ("nominal", "workspace"):
        return Effects()
    return PERTURBATIONS[spec.perturbation].effects(spec.size, rng, n)


def _time_within(err, tol, dt):
    """First time after which err <= tol holds to the end (NaN if the last sample fails)."""
    bad = np.flatnonzero(~(err <= tol))
    if bad.size and bad[-1] == err.size - 1:
        return math.nan
    return float((bad[-1] + 1) * dt) if bad.size else 0.0


def _coupling_readable(cspec, arm, plant, q0, eff, sim_seed, criteria):
    """One coupling or switching run in the readable simulator: (final error, peak torque,
    status, time within tolerance)."""
    from passivearm.control import ConstantVelocity, CouplingController, Step
    from passivearm.motion.switching import SwitchingController
    from passivearm.sim.simulate import simulate

    name = cspec.controlled
    if cspec.kind == "switching":
        y0 = float(arm.tip(q0)[1])
        ref = ConstantVelocity([y0], [cspec.velocity])
        ctrl: SwitchingController | CouplingController = SwitchingController(
            arm, (("y",), ("x",)), reference=ref)
        target_of = lambda t: y0 + cspec.velocity * t  # noqa: E731
    else:
        ctrl = CouplingController(arm, [name], reference=Step(list(cspec.target)))
        target_of = lambda t: cspec.target[0]  # noqa: E731
    status = OK
    try:
        res = simulate(plant, ctrl, q0=q0, duration=cspec.duration, dt_control=DT_CONTROL,
                       log=[name], effects=eff.hardware(DT_CONTROL),
                       rng=np.random.default_rng(sim_seed))
    except DynamicSingularityError as e:
        res, status = e.result, SINGULAR
    except NonFiniteError as e:
        res, status = e.result, DIVERGED
    if res is None or len(res.t) == 0:
        return math.inf, math.inf, status, math.nan
    err = np.abs(res.p[:, 0] - np.array([target_of(t) for t in res.t]))
    peak = float(np.abs(res.tau).max())
    return float(err[-1]), peak, status, _time_within(err, criteria.tol, DT_CONTROL)


#: plans of this process by (start, goal): the plan depends on the controller's model, the
#: start and the goal only (a frozen PTPPlan), and most point-to-point cells share the nominal
#: start, so a worker plans it once
_PLANS: dict = {}


def _ptp_readable(cspec, arm, plant, q0, goal, eff, sim_seed, criteria):
    """One point-to-point run as :func:`passivearm.motion.run.goto` runs it (the run ends
    once the executor holds the goal and 1.5 x the nominal schedule + 1 s has elapsed, or at
    ``duration``), with the effects: (error, peak torque, status, time, success)."""
    from passivearm.motion.ptp import PTPController, PTPOptions, plan_ptp
    from passivearm.motion.run import measure_run
    from passivearm.sim.simulate import simulate

    opt = PTPOptions(dt=DT_CONTROL)
    key = (np.asarray(q0, float).tobytes(), np.asarray(goal, float).tobytes())
    plan = _PLANS.get(key)
    if plan is None:
        try:
            plan = plan_ptp(arm, q0, goal, options=opt)
        except (PlanningError, UnreachableError, DynamicSingularityError):
            return math.inf, math.inf, PLAN_FAILED, math.nan, False
        if len(_PLANS) >= 64:
            _PLANS.clear()
        _PLANS[key] = plan
    ctrl = PTPController(arm, goal, options=opt, plan=plan)
    t_first = min(cspec.duration, 1.5 * plan.duration + 1.0)
    status = OK
    try:
        res = simulate(plant, ctrl, q0=q0, duration=cspec.duration, dt_control=DT_CONTROL,
                       effects=eff.hardware(DT_CONTROL), rng=np.random.default_rng(sim_seed),
                       until=lambda t, q, qd, m: m.done and t >= t_first - 1e-9)
    except DynamicSingularityError as e:
        res, status = e.result, SINGULAR
    except NonFiniteError as e:
        res, status = e.result, DIVERGED
    except PassiveArmError as e:
        res, status = e.result, CONTROL_ERROR
    if res is None or len(res.t) == 0:
        return math.inf, math.inf, status, math.nan, False
    peak = res.memory.peak if res.memory is not None else math.inf
    m = measure_run(res, goal, torque_limit=arm.actuation.torque_limit_array, peak=peak,
                    tol=criteria.tol, rest_speed=criteria.rest_speed)
    t = m["time_to_goal"] if m["success"] else math.nan
    return float(m["tip_error"]), float(peak), status, t, bool(m["success"])


def _compiled(cspec, arm, rows, crit, out):
    """The coupling controller's rollouts of a chunk as one compiled batched call
    (:func:`passivearm.analysis.batch.rollout_batch`, per-rollout plant, effects, seed)."""
    from passivearm.analysis.batch import rollout_batch
    from passivearm.sim.effects import Effects as Hardware

    b = rollout_batch(arm, [cspec.controlled], np.array([r[2] for r in rows]),
                      target=list(cspec.target), duration=cspec.duration,
                      dt_control=DT_CONTROL, band=crit.tol, parallel=False,
                      plant=[perturbed_arm(arm, e.model) for _, e, _, _ in rows],
                      effects=[e.hardware(DT_CONTROL) or Hardware() for _, e, _, _ in rows],
                      seeds=[s for _, _, _, s in rows])
    out["error"][:] = b.final_error
    out["peak_torque"][:] = b.peak_torque
    out["status"][:] = [_KERNEL_STATUS.get(int(v), CONTROL_ERROR) for v in b.status]
    out["time"][:] = b.settling_time
    out["compiled"][:] = True
    out["success"][:] = ((out["status"] == OK) & (b.final_error <= crit.tol)
                         & (b.peak_torque < TORQUE_LIMIT))
    return out


def run_chunk(spec: ChunkSpec, *, readable: bool = False) -> dict:
    """Run the chunk's rollouts; returns {field: (len,) array} (:data:`FIELDS`) and
    ``cpu_s``, the CPU seconds the chunk took in this process (for the scaling estimates
    of the benchmark; not part of the results).

    ``success`` applies the stated criteria; ``error`` is the final error of the checked
    coordinate (m or rad; ptp: tip distance to the goal, m); ``time`` the first time after
    which it stays within the tolerance (NaN if never); ``compiled`` whether the compiled
    batched rollout ran it. ``readable=True`` runs the coupling controllers in the readable
    simulator instead (to cross-check the two paths).
    """
    import time

    c0 = time.process_time()
    out = _run(spec, readable)
    out["cpu_s"] = np.array(time.process_time() - c0)
    return out


def _run(spec: ChunkSpec, readable: bool) -> dict:
    cspec = CONTROLLERS[spec.controller]
    arm = model_arm()
    n = arm.n
    crit = spec.criteria
    ks = list(range(spec.lo, spec.hi))
    m = len(ks)
    out: dict[str, np.ndarray] = {f: np.zeros(m, DTYPES[f]) for f in FIELDS}
    out["sample"][:] = ks
    for f in ("error", "peak_torque", "time"):
        out[f][:] = np.nan
    rows = []
    for k in ks:
        r_task, r_eff, sim_seed = rollout_rngs(spec.seed, spec.cell, k)
        eff = _effects(spec, r_eff, n)
        q0 = start_posture(arm, cspec, r_task, 0 if spec.perturbation == "workspace" else k)
        if eff.q_offset:
            q0 = q0 + np.asarray(eff.q_offset)
        rows.append((k, eff, q0, sim_seed))
    if not m:
        return out
    if cspec.kind == "coupling" and cspec.compiled and not readable:
        return _compiled(cspec, arm, rows, crit, out)
    for i, (k, eff, q0, sim_seed) in enumerate(rows):
        plant = perturbed_arm(arm, eff.model)
        if cspec.kind == "ptp":
            goal = spec.goals[k] if spec.perturbation == "workspace" else cspec.target
            err, peak, st, t, ok = _ptp_readable(cspec, arm, plant, q0, np.asarray(goal),
                                                 eff, sim_seed, crit)
            ok = ok and st == OK
        else:
            err, peak, st, t = _coupling_readable(cspec, arm, plant, q0, eff, sim_seed, crit)
            ok = st == OK and err <= crit.tol and peak < TORQUE_LIMIT
        out["error"][i], out["peak_torque"][i], out["status"][i] = err, peak, st
        out["time"][i], out["success"][i] = t, ok
    return out


def warm() -> float:
    """Load (or, once per machine, compile) every compiled kernel a chunk uses, in this
    process: one tiny batched rollout with effects (one and two rollouts) and one readable
    step of each controller kind. Returns the seconds it took. Run once per worker before a
    sweep, so that no chunk pays for it."""
    import time

    t0 = time.perf_counter()
    arm = model_arm()
    cspec = CONTROLLERS["coupling_y"]
    q0 = arm.inverse_kinematics(*cspec.start, branch=cspec.branch)
    eff = Effects(position_noise=1e-6, torque_noise=1e-3, torque_lag=1e-3)
    from passivearm.analysis.batch import rollout_batch

    for m in (1, 2):
        rollout_batch(arm, ["y"], np.tile(q0, (m, 1)), target=list(cspec.target),
                      duration=0.005, dt_control=DT_CONTROL, band=1e-4, parallel=False,
                      plant=[arm] * m, effects=[eff.hardware(DT_CONTROL)] * m,
                      seeds=list(range(m)))
    from passivearm.control import CouplingController, Step
    from passivearm.sim.simulate import simulate

    for e in (None, eff.hardware(DT_CONTROL)):
        simulate(arm, CouplingController(arm, ["y"], reference=Step([0.05])), q0=q0,
                 duration=0.005, dt_control=DT_CONTROL, effects=e,
                 rng=np.random.default_rng(0))
    return time.perf_counter() - t0


__all__ = ["DTYPES", "FIELDS", "STATUS_NAMES", "ChunkSpec", "model_arm", "perturbed_arm",
           "rollout_rngs", "run_chunk", "start_posture", "warm"]
