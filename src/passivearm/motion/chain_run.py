"""Run a chain goto (:mod:`passivearm.motion.chain_goto`) on MuJoCo and measure it from the
arrays.

:func:`goto_chain` plans (the plan is checked before anything moves; where none exists it
raises with the reason), runs the :class:`~passivearm.motion.chain_goto.ChainGotoController`
once on the plant, and returns a :class:`ChainGotoRun` whose metrics come from the recorded
arrays, not from the executor's word:

* ``tool_error`` -- goal position error at the end, m (joint goal: max joint error, rad);
  ``rot_error`` -- orientation error at the end, rad (pose goals, else 0);
* ``max_speed`` -- max |qd| at the end, rad/s; ``peak_speed`` -- over the run, rad/s;
* ``time_to_goal`` -- first time after which the goal stays met at rest (NaN if never), s;
* ``peak_torque`` -- largest |tau| commanded, N m; ``peak_torque_ratio`` -- largest
  |tau_i| / limit_i commanded; ``torque_over_limit`` -- max(0, max |tau_i| - limit_i) over
  the run, N m (0 when the limits held);
* ``range_violation`` -- how far any joint went past its range at any sample, rad (0 inside);
  ``joint_limits_engaged`` -- joints whose MuJoCo limit constraint engaged;
* ``passive_torque`` -- largest motor force on a passive joint (MuJoCo's record), N m;
* ``brake_cycles`` -- brake releases;  ``replans`` -- re-plans of the last lock;
* ``success`` -- the goal met at rest at the end, every joint in range at every sample, no
  limit engaged, the torque limits respected, no motor torque on a passive joint.
"""

from __future__ import annotations

import json
import math

import numpy as np

from passivearm.errors import ConfigError
from passivearm.motion.chain_goto import (
    ChainGotoController,
    ChainOptions,
    ChainPlan,
    _locked_all,
    _simulate,
    effective_options,
    plan_chain_goto,
)
from passivearm.motion.chain_ik import goal_distance
from passivearm.motion.run_record import PTPRun, executed_schedule
from passivearm.sim.result import SimResult, read_npz, read_run_csv
from passivearm.sim.saving import unpack
from passivearm.sim.status import Event, RunStatus


class ChainGotoRun(PTPRun):
    """A chain goto run: ``result`` (SimResult), ``plan`` (:class:`ChainPlan`), ``executed``
    (the phases that ran), ``metrics`` (module doc). Saved as :class:`PTPRun` is."""

    plan: ChainPlan

    @classmethod
    def _from(cls, result: SimResult, state: dict) -> ChainGotoRun:
        from passivearm.motion.ptp.plan import Phase

        return cls(result, ChainPlan.from_dict(state["plan"]),
                   tuple(Phase.from_dict(p) for p in state["executed"]), state["metrics"])

    @classmethod
    def from_npz(cls, path) -> ChainGotoRun:
        d = read_npz(path, "ChainGotoRun.to_npz", "goto run")
        if "ptp" not in d:
            raise ConfigError(f"{path} holds no goto plan (no 'ptp' member); write it with "
                              "ChainGotoRun.to_npz")
        return cls._from(SimResult.from_arrays(d, path), unpack(str(d["ptp"]), d))

    @classmethod
    def from_csv(cls, path) -> ChainGotoRun:
        info, _ = read_run_csv(path)
        if "ptp" not in info:
            raise ConfigError(f"{path} holds no goto plan; write it with ChainGotoRun.to_csv")
        return cls._from(SimResult.from_csv(path), unpack(json.dumps(info["ptp"]), {}))

    def summary(self) -> dict:
        """JSON-ready summary: goal, start, metrics, planned and executed schedules."""
        return {"goal": self.plan.goal.as_dict(), "q_start": self.plan.q_start.tolist(),
                "q_goal": self.plan.q_goal.tolist(), "metrics": self.metrics,
                "planning_checks": list(self.plan.checks),
                "planned_schedule": [p.as_dict() for p in self.plan.schedule],
                "executed_schedule": [p.as_dict() for p in self.executed]}


def measure_chain_run(arm, res: SimResult, plan: ChainPlan, opt: ChainOptions) -> dict:
    """Metrics of a run from its arrays (module doc)."""
    goal = plan.goal
    speed = np.abs(res.qd).max(axis=1)
    tol = opt.tol_joint if goal.kind == "joints" else opt.tol_pos

    def met(k):
        e, er = goal_distance(arm, goal, res.q[k])
        return e <= tol and er <= opt.tol_rot and speed[k] <= opt.rest_speed, e, er

    ok_end, err_end, rot_end = met(len(res.t) - 1)
    t_goal = math.nan
    if ok_end:
        # the first sample of the final stretch at the goal at rest, scanned from the end
        k = len(res.t) - 1
        while k > 0 and speed[k - 1] <= opt.rest_speed and met(k - 1)[0]:
            k -= 1
        t_goal = float(res.t[k])
    lims = np.asarray(arm.joint_limits, float)
    viol = float(max(0.0, np.max(lims[:, 0] - res.q), np.max(res.q - lims[:, 1])))
    mem = res.memory
    tmax = arm.actuation.torque_limit_array
    over = float(max(0.0, mem.peak_torque - float(np.min(tmax)))) if np.all(
        tmax == tmax[0]) else float(max(0.0, (mem.peak - 1.0) * float(np.min(tmax))))
    lk = res.locked[:, list(arm.actuation.brakes)]
    releases = int(np.sum(lk[:-1] & ~lk[1:]) + np.sum(~lk[0])) if lk.size else 0
    engaged = list(res.meta.get("joint_limits_engaged", []))
    passive = float(res.meta.get("max_passive_motor_force", 0.0))
    torque_ok = mem.peak <= 1.0 + 1e-9
    success = bool(ok_end and viol == 0.0 and not engaged and torque_ok and passive == 0.0)
    return {"tool_error": float(err_end), "rot_error": float(rot_end),
            "max_speed": float(speed[-1]), "peak_speed": float(speed.max()),
            "time_to_goal": t_goal, "peak_torque": float(mem.peak_torque),
            "peak_torque_ratio": float(mem.peak), "torque_over_limit": over,
            "range_violation": viol, "joint_limits_engaged": engaged,
            "passive_torque": passive, "brake_cycles": releases, "replans": int(mem.cycle),
            "executor_failure": mem.failure, "success": success,
            "duration": float(res.t[-1]), "planning_time": plan.planning_time}


def chain_status(metrics: dict, opt: ChainOptions, goal) -> RunStatus:
    """The verdict of a chain goto from its metrics: achieved only when ``success``."""
    ok = bool(metrics["success"])
    events = []
    t_end = metrics["duration"]
    if metrics["range_violation"] > 0 or metrics["joint_limits_engaged"]:
        events.append(Event("joint_limit", math.nan, {
            "joint": ", ".join(metrics["joint_limits_engaged"]) or "a joint",
            "how": f"past its range by {metrics['range_violation']:.3g} rad"}))
    if metrics["torque_over_limit"] > 0 or metrics["peak_torque_ratio"] > 1 + 1e-9:
        events.append(Event("torque_over_limit", math.nan, {
            "ratio": metrics["peak_torque_ratio"]}))
    if not ok:
        events.append(Event("goal_missed", t_end, {
            "tip_error_m": metrics["tool_error"], "tol_m": opt.tol_pos,
            "max_speed": metrics["max_speed"]}))
    unit = "rad" if goal.kind == "joints" else "m"
    msg = (f"goal reached: within {metrics['tool_error']:.3g} {unit} at rest, every joint in "
           "range, torques within the limits" if ok else
           f"task NOT achieved: goal missed by {metrics['tool_error']:.3g} {unit}"
           + (f" ({metrics['executor_failure']})" if metrics["executor_failure"] else ""))
    return RunStatus("achieved" if ok else "goal_missed", ok, tuple(events),
                     (float(metrics["tool_error"]),), (float(opt.tol_pos),), math.nan, msg)


def goto_chain(arm, goal, *, q0, options: ChainOptions | None = None,
               dt_control: float = 1e-3, engine: str = "mujoco", plant=None,
               time_limit: float = 60.0, plan: ChainPlan | None = None) -> ChainGotoRun:
    """Move a URDF or MJCF ``arm`` from rest at q0 (n,) rad to ``goal`` and stop there
    (:mod:`passivearm.motion.chain_goto`); the plan is checked before the run.

    Parameters
    ----------
    arm : the controller's model (UrdfArm, MjcfArm) with braked passive joints.
    goal : ``"FRAME X Y Z [ROLL PITCH YAW]"``, ``"joints Q1 ... Qn"``, a
        :class:`~passivearm.motion.chain_ik.ChainGoal`, an (n,) array or (frame, xyz[, rpy]).
    options : :class:`ChainOptions` (velocity limit, tolerances, ...).
    dt_control : control period, s.  engine : ``"mujoco"`` (default) or ``"builtin"``.
    plant : the simulated arm (default ``arm``).  time_limit : longest simulated time, s.
    plan : a plan already made by :func:`plan_chain_goto` from q0 for this goal.

    Returns
    -------
    ChainGotoRun
    """
    from passivearm.sim.timing import control_timing

    dt_control, _ = control_timing(dt_control)
    if engine not in ("mujoco", "builtin"):
        raise ConfigError(f"engine must be 'mujoco' or 'builtin', got {engine!r}")
    opt = effective_options(arm, options or ChainOptions())
    if plan is None:
        plan = plan_chain_goto(arm, q0, goal, options=opt, dt_control=dt_control,
                               engine=engine)
    total = int(math.floor(time_limit / dt_control + 1e-9))
    need = int(math.ceil(plan.duration / dt_control))
    if total < need:
        raise ConfigError(f"time_limit = {time_limit:g} s is shorter than the plan's "
                          f"{plan.duration:.2f} s; give a longer time limit")
    ctrl = ChainGotoController(arm, plan, opt)
    # meta "goal": the point the viewer marks (a frame goal's position, m)
    meta = {"task": "goto", "goal_spec": plan.goal.as_dict(), "engine_requested": engine,
            "options": {k: (list(v) if isinstance(v, tuple) else v)
                        for k, v in vars(opt).items()}}
    if plan.goal.position is not None:
        meta["goal"] = [float(v) for v in plan.goal.position]
    t_first = plan.duration
    res = _simulate(engine, arm, ctrl, q0=plan.q_start, duration=total * dt_control,
                    dt=dt_control, locked=_locked_all(arm), meta=meta, plant=plant,
                    until=lambda t, q, qd, m: m.done and t >= t_first - 1e-9)
    metrics = measure_chain_run(arm, res, plan, opt)
    res.status = chain_status(metrics, opt, plan.goal)
    return ChainGotoRun(res, plan, executed_schedule(res.memory.events, float(res.t[-1])),
                        metrics)
