"""The unit of work of a sweep: a chunk of rollouts of one (controller, perturbation, size) cell.

:func:`run_chunk` runs rollouts lo..hi-1 of a cell and returns their metrics (arrays, one
entry per rollout). Rollouts whose :class:`~passivearm.robustness.spec.Effects` change only
the start posture (the nominal cell and ``initial_offset`` of the coupling controllers) run
as ONE compiled batched rollout (:func:`passivearm.analysis.batch.rollout_batch`, one thread: the
workers are the parallelism); every other perturbation runs the readable sample-and-hold
simulator (:func:`passivearm.sim.simulate`) with the plant, sensor and actuator effects
below, rollout after rollout (docs/robustness.md lists which runs where).

Effects in the readable path (each off unless its perturbation sets it):

* model error: the plant is a copy of the controller's arm with one parameter scaled by
  (1 + e) on every link; the controller keeps the nominal model;
* position noise, encoder resolution: :class:`passivearm.sim.simulate.Sensor` (the controller
  sees q + noise, rounded to the count grid; velocities are not perturbed);
* torque (:class:`Actuator`, at the control rate): tau_applied,k = lag(delay(tau_cmd))_k +
  noise_k with delay(u)_k = u_{k-d} (zero before), the lag a first-order filter sampled at
  the control period, s_k = s_{k-1} + (1 - exp(-dt / T)) (u_k - s_{k-1}), and noise_k ~
  N(0, sigma^2) drawn once per period;
* brake delay: a brake command takes effect d control periods after it was given.

Every random draw comes from the rollout's own generators (:func:`rollout_rngs`).
"""

from __future__ import annotations

import hashlib
import json
import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from passivearm.control.interface import ControlOutput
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
DT_CONTROL = 1e-3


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
    """(task, effects, simulation) generators of rollout k of a cell: three children of
    SeedSequence(seed, spawn_key=(cell, k)); independent of chunking and of the worker."""
    ss = np.random.SeedSequence(seed, spawn_key=(cell, k))
    return tuple(np.random.default_rng(s) for s in ss.spawn(3))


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


class Actuator:
    """Wraps a controller: the torque it commands is delayed, lagged and made noisy, and its
    brake commands are delayed (module doc). Everything else passes through."""

    def __init__(self, controller, effects: Effects, rng, dt: float):
        self.c = controller
        self.arm = controller.arm
        self.controlled = getattr(controller, "controlled", ())
        self.reference = getattr(controller, "reference", None)
        self.e = effects
        self.rng = rng
        self.alpha = 1.0 - math.exp(-dt / effects.torque_lag) if effects.torque_lag > 0 else 1.0
        if hasattr(controller, "brake_command"):
            self.brake_command = self._brake_command

    def reset(self):
        r = self.arm.actuation.r
        self.taus = deque([np.zeros(r)] * self.e.delay)
        self.state = np.zeros(r)
        self.brakes = deque([None] * self.e.brake_delay)
        return self.c.reset()

    def _brake_command(self, t, q, qd, memory, locked):
        cmd = self.c.brake_command(t, q, qd, memory, locked)
        if not self.e.brake_delay:
            return cmd
        self.brakes.append(cmd)
        return self.brakes.popleft()

    def compute(self, t, q, qd, memory, locked=None, saturated=False):
        tau, memory, mu = self.c.compute(t, q, qd, memory, locked, saturated)
        tau = np.asarray(tau, float)
        if self.e.delay:
            self.taus.append(tau)
            tau = self.taus.popleft()
        self.state = self.state + self.alpha * (tau - self.state)
        tau = self.state
        if self.e.torque_noise:
            tau = tau + self.e.torque_noise * self.rng.standard_normal(tau.shape)
        return ControlOutput(tau, memory, mu)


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


def _coupling_readable(cspec, arm, plant, q0, eff, rng, criteria):
    from passivearm.control import ConstantVelocity, CouplingController, Step
    from passivearm.motion.switching import SwitchingController
    from passivearm.sim.simulate import Sensor, simulate

    name = cspec.controlled
    if cspec.kind == "switching":
        y0 = float(arm.tip(q0)[1])
        ref = ConstantVelocity([y0], [cspec.velocity])
        ctrl = SwitchingController(arm, (("y",), ("x",)), reference=ref)
        target_of = lambda t: y0 + cspec.velocity * t  # noqa: E731
    else:
        ctrl = CouplingController(arm, [name], reference=Step(list(cspec.target)))
        target_of = lambda t: cspec.target[0]  # noqa: E731
    sensor = Sensor(resolution=eff.resolution, noise=eff.position_noise) if (
        eff.resolution or eff.position_noise) else None
    status = OK
    try:
        res = simulate(plant, Actuator(ctrl, eff, rng, DT_CONTROL), q0=q0,
                       duration=cspec.duration, dt_control=DT_CONTROL, log=[name],
                       sensor=sensor, rng=rng)
    except DynamicSingularityError as e:
        res, status = e.result, SINGULAR
    except NonFiniteError as e:
        res, status = e.result, DIVERGED
    if len(res.t) == 0:
        return math.inf, math.inf, status, math.nan
    err = np.abs(res.p[:, 0] - np.array([target_of(t) for t in res.t]))
    peak = float(np.abs(res.tau).max())
    return float(err[-1]), peak, status, _time_within(err, criteria.tol, DT_CONTROL)


def _ptp_readable(cspec, arm, plant, q0, goal, eff, rng, criteria):
    """One point-to-point run as :func:`passivearm.motion.run.goto` runs it (the run ends
    once the executor holds the goal and 1.5 x the nominal schedule + 1 s has elapsed, or at
    ``duration``), with the effects."""
    from passivearm.motion.ptp import PTPController, PTPOptions, plan_ptp
    from passivearm.motion.run import measure_run
    from passivearm.sim.simulate import Sensor, simulate

    opt = PTPOptions(dt=DT_CONTROL)
    try:
        plan = plan_ptp(arm, q0, goal, options=opt)
    except (PlanningError, UnreachableError, DynamicSingularityError):
        return math.inf, math.inf, PLAN_FAILED, math.nan, False
    ctrl = PTPController(arm, goal, options=opt, plan=plan)
    sensor = Sensor(resolution=eff.resolution, noise=eff.position_noise) if (
        eff.resolution or eff.position_noise) else None
    t_first = min(cspec.duration, 1.5 * plan.duration + 1.0)
    status = OK
    try:
        res = simulate(plant, Actuator(ctrl, eff, rng, DT_CONTROL), q0=q0,
                       duration=cspec.duration, dt_control=DT_CONTROL, sensor=sensor, rng=rng,
                       until=lambda t, q, qd, m: m.done and t >= t_first - 1e-9)
    except DynamicSingularityError as e:
        res, status = e.result, SINGULAR
    except NonFiniteError as e:
        res, status = e.result, DIVERGED
    except PassiveArmError as e:
        res, status = getattr(e, "result", None), CONTROL_ERROR
    if res is None or len(res.t) == 0:
        return math.inf, math.inf, status, math.nan, False
    peak = res.memory.peak if res.memory is not None else math.inf
    m = measure_run(res, goal, torque_limit=arm.actuation.torque_limit_array, peak=peak,
                    tol=criteria.tol, rest_speed=criteria.rest_speed)
    t = m["time_to_goal"] if m["success"] else math.nan
    return float(m["tip_error"]), float(peak), status, t, bool(m["success"])


def run_chunk(spec: ChunkSpec, *, readable: bool = False) -> dict:
    """Run the chunk's rollouts; returns {field: (len,) array} (:data:`FIELDS`).

    ``success`` applies the stated criteria; ``error`` is the final error of the checked
    coordinate (m or rad; ptp: tip distance to the goal, m); ``time`` the first time after
    which it stays within the tolerance (NaN if never); ``compiled`` whether the compiled
    batched rollout ran it. ``readable=True`` forces the readable simulator (to cross-check
    the two paths).
    """
    cspec = CONTROLLERS[spec.controller]
    arm = model_arm()
    n = arm.n
    crit = spec.criteria
    limit = TORQUE_LIMIT
    ks = list(range(spec.lo, spec.hi))
    m = len(ks)
    out = {"sample": np.array(ks, np.int64), "success": np.zeros(m, bool),
           "error": np.full(m, np.nan), "peak_torque": np.full(m, np.nan),
           "status": np.zeros(m, np.int64), "time": np.full(m, np.nan),
           "compiled": np.zeros(m, bool)}
    rows = []
    for k in ks:
        r_task, r_eff, r_sim = rollout_rngs(spec.seed, spec.cell, k)
        eff = _effects(spec, r_eff, n)
        q0 = start_posture(arm, cspec, r_task, 0 if spec.perturbation == "workspace" else k)
        if eff.q_offset:
            q0 = q0 + np.asarray(eff.q_offset)
        rows.append((k, eff, q0, r_sim))
    compiled = (cspec.kind == "coupling" and cspec.compiled and not readable
                and all(e.compiled for _, e, _, _ in rows))
    if compiled and m:
        from passivearm.analysis.batch import rollout_batch

        b = rollout_batch(arm, [cspec.controlled], np.array([r[2] for r in rows]),
                          target=list(cspec.target), duration=cspec.duration,
                          dt_control=DT_CONTROL, band=crit.tol, parallel=False)
        out["error"][:] = b.final_error
        out["peak_torque"][:] = b.peak_torque
        out["status"][:] = np.where(b.status == 1, SINGULAR, np.where(b.status == 0, OK,
                                                                       DIVERGED))
        out["time"][:] = b.settling_time
        out["compiled"][:] = True
        out["success"][:] = ((out["status"] == OK) & (b.final_error <= crit.tol)
                             & (b.peak_torque < limit))
        return out
    for i, (k, eff, q0, rng) in enumerate(rows):
        plant = perturbed_arm(arm, eff.model)
        if cspec.kind == "ptp":
            goal = spec.goals[k] if spec.perturbation == "workspace" else cspec.target
            err, peak, st, t, ok = _ptp_readable(cspec, arm, plant, q0, np.asarray(goal),
                                                 eff, rng, crit)
            ok = ok and st == OK
        else:
            err, peak, st, t = _coupling_readable(cspec, arm, plant, q0, eff, rng, crit)
            ok = st == OK and err <= crit.tol and peak < limit
        out["error"][i], out["peak_torque"][i], out["status"][i] = err, peak, st
        out["time"][i], out["success"][i] = t, ok
    return out


__all__ = ["FIELDS", "STATUS_NAMES", "Actuator", "ChunkSpec", "model_arm", "perturbed_arm",
           "rollout_rngs", "run_chunk", "start_posture"]
