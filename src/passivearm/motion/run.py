"""Run a point-to-point motion in the simulator and measure it.

:func:`goto` plans (:func:`~passivearm.motion.ptp.plan_ptp`), runs the
:class:`~passivearm.motion.ptp.PTPController` in :func:`passivearm.sim.simulate` unchanged
(one run, ended by ``until`` once the executor holds the goal; its final memory is the
result's ``memory``),
and returns a :class:`PTPRun`: the trajectory (:class:`~passivearm.sim.SimResult`), the
nominal and the executed phase schedules, and the metrics

* ``tip_error`` -- |tip(t_end) - goal|, m;  ``max_speed`` -- max |qd(t_end)|, rad/s;
* ``time_to_goal`` -- first time after which the tip stays within ``tol`` of the goal with
  every joint slower than ``rest_speed`` (NaN if never), s;
* ``peak_torque`` -- largest |tau| the executor commanded (before the motor's clip), N m;
* ``brake_cycles`` -- how many times a brake was released (a run that starts released
  counts that release);
* ``success`` -- tip within ``tol`` and at rest at the end, and the torque limit respected.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from passivearm._checks import real_number
from passivearm.errors import ConfigError, OptimisationError
from passivearm.motion.ptp import PTPController, PTPOptions, plan_ptp
from passivearm.motion.run_record import PTPRun, executed_schedule  # noqa: F401 (re-exported)
from passivearm.sim import simulate
from passivearm.sim.result import SimResult
from passivearm.sim.status import Event, RunStatus, assess
from passivearm.sim.timing import control_timing, record_plan

if TYPE_CHECKING:
    from passivearm.optimal.track import ModeTracker

#: tip tolerance of a reached goal, m (the brief's 0.1 mm)
GOAL_TOL = 1e-4
#: largest joint speed that counts as rest, rad/s
REST_SPEED = 1e-3
#: longest control period of a brake point-to-point run, s (the brake must be caught within
#: a few milliseconds of its target)
MAX_DT = 0.01


def measure_run(result: SimResult, goal, *, torque_limit, peak: float, tol: float = GOAL_TOL,
                rest_speed: float = REST_SPEED) -> dict:
    """Metrics of a run (module doc). torque_limit (r,) N m; peak N m."""
    goal = np.asarray(goal, float)
    tip = np.column_stack([result.coord("x"), result.coord("y")])
    err = np.hypot(*(tip - goal).T)
    speed = np.abs(result.qd).max(axis=1)
    ok = (err <= tol) & (speed <= rest_speed)
    bad = np.flatnonzero(~ok)
    if not ok[-1]:
        t_goal = math.nan
    else:
        t_goal = float(result.t[bad[-1] + 1]) if bad.size else float(result.t[0])
    braked = result.locked.any(axis=0)
    lk = result.locked[:, braked]
    # released intervals of any braked joint (a run may start released)
    releases = int(np.sum(lk[:-1] & ~lk[1:]) + np.sum(~lk[0]))
    limit = float(np.min(torque_limit))
    torque_ok = bool(peak <= limit * (1 + 1e-9))
    return {"tip_error": float(err[-1]), "max_speed": float(speed[-1]),
            "time_to_goal": t_goal, "peak_torque": float(peak),
            "peak_applied_torque": float(np.abs(result.tau).max()),
            "brake_cycles": releases, "torque_ok": torque_ok,
            "success": bool(ok[-1] and torque_ok), "duration": float(result.t[-1])}


def stick_frames(arm, result, *, count: int = 24):
    """(times (k,), frames (k, n+1, 2)) of the arm's posture at ``count`` instants, m."""
    idx = np.unique(np.linspace(0, len(result.t) - 1, count).astype(int))
    return result.t[idx], np.array([arm.joint_positions(result.q[i]) for i in idx])


def goto(arm, goal, *, q0, options=None, time_limit: float | None = None,
         dt_control: float = 1e-3, plant=None, margin: float = 4.0,
         engine: str | None = None, progress=None, planner: str = "heuristic",
         mode_options=None) -> PTPRun:
    """Move the tip of ``arm`` from rest at ``q0`` to ``goal`` and stop (module doc).

    A URDF or MJCF arm goes to :func:`passivearm.motion.chain_run.goto_chain` (goal a frame
    position or pose, or a joint configuration; ``options`` a
    :class:`~passivearm.motion.chain_goto.ChainOptions`; ``engine`` ``"mujoco"`` by default
    or ``"builtin"``; ``time_limit`` default 60 s) and returns its
    :class:`~passivearm.motion.chain_run.ChainGotoRun`.

    Parameters
    ----------
    arm : the controller's model (PlanarArm with braked passive joints).
    goal : (x, y) m.  q0 : (n,) start posture at rest, rad.
    options : :class:`PTPOptions`.  time_limit : longest simulated time, s (default 30).
    dt_control : control period, s.  plant : the simulated arm (default ``arm``).
    margin : simulated time after the nominal schedule, s: the run lasts at least
        min(time_limit, 1.5 nominal + margin) and ends at the first control instant after
        that at which the executor holds the goal, or at time_limit.
    progress : ``progress(t)`` at every control instant, t the simulated time (s).
    planner : ``"heuristic"`` (:func:`~passivearm.motion.ptp.plan_ptp` and its executor) or
        ``"optimal"``: the heuristic run (simulated first) warm-starts the minimum-time
        optimiser (:func:`passivearm.motion.optimal_goto.optimal_plan`), whose trajectory the
        :class:`~passivearm.optimal.track.ModeTracker` executes; the arm needs a finite torque
        limit. If no start converges, the heuristic run is returned (its meta says
        ``planner: heuristic`` and why, ``optimal_failed``). The result's
        ``meta["optimal"]`` holds the optimum (``trajectory``:
        :meth:`~passivearm.optimal.modes.ModeTrajectory.as_dict`, saved with the run).
    mode_options : the optimiser's :class:`~passivearm.optimal.modes.ModeOptions`.

    Returns
    -------
    PTPRun
    """
    from passivearm.model.planar import PlanarArm

    if not isinstance(arm, PlanarArm) and hasattr(arm, "frame_motion"):
        from passivearm.motion.chain_run import goto_chain

        return goto_chain(arm, goal, q0=q0, options=options, dt_control=dt_control,
                          engine=engine or "mujoco", plant=plant,
                          time_limit=60.0 if time_limit is None else time_limit)
    if engine not in (None, "builtin"):
        raise ConfigError(f"goto on a planar arm runs on the built-in engine, got engine="
                          f"{engine!r}; load the arm from a file for MuJoCo")
    dt_control, _ = control_timing(dt_control)
    time_limit = real_number("time_limit", 30.0 if time_limit is None else time_limit,
                             positive=True)
    margin = real_number("margin", margin, nonneg=True)
    # whole control periods: every chunk advances by at least one period
    total = int(math.floor(time_limit / dt_control + 1e-9))
    if total < 1:
        raise ConfigError(f"time_limit = {time_limit:g} s is shorter than one control period "
                          f"of {dt_control:g} s; give a longer time limit")
    n, r = arm.n, arm.actuation.r
    record_plan(total, 1, 8 * (2 * n + r + 4) + n, None,  # refuse before running
                advice=f"give a shorter time limit than {time_limit:g} s")
    opt = options or PTPOptions(dt=dt_control)
    if dt_control > MAX_DT:
        raise ConfigError(f"the control period {dt_control:g} s is too long for brake "
                          f"point-to-point control (at most {MAX_DT:g} s); choose a shorter dt")
    if planner not in ("heuristic", "optimal"):
        raise ConfigError(f"planner must be 'heuristic' or 'optimal', got {planner!r}")
    plan = plan_ptp(arm, q0, goal, options=opt)
    ctrl: PTPController | ModeTracker = PTPController(arm, goal, options=opt, plan=plan)
    tracker: ModeTracker | None = None
    meta: dict[str, Any] = {"task": "goto", "goal": list(map(float, goal)),
                            "released": opt.released, "planner": planner,
                            "options": {k: v for k, v in vars(opt).items() if k != "gains"}}
    if planner == "optimal":
        from passivearm.motion.optimal_goto import optimal_plan
        from passivearm.optimal.track import ModeTracker

        if not np.all(np.isfinite(arm.actuation.torque_limit_array)):
            raise ConfigError("planner='optimal' needs a finite motor torque limit; give the "
                              "arm a torque_limit")
        warm = goto(arm, goal, q0=q0, options=opt, time_limit=time_limit,
                    dt_control=dt_control, plant=plant, margin=margin)
        try:
            traj, plan_o = optimal_plan(arm, q0, goal, warm.result, options=mode_options)
        except OptimisationError as e:
            # no optimum from any start: the heuristic's run stands, and says so
            warm.result.meta["planner"] = "heuristic"
            warm.result.meta["optimal_failed"] = str(e)
            warm.metrics.update(optimal_duration=math.nan,
                                heuristic_time_to_goal=warm.metrics["time_to_goal"])
            return warm
        plan = plan_o
        ctrl = tracker = ModeTracker(arm, traj, tip=goal, options=mode_options,
                                     dt_control=dt_control)
        meta["optimal"] = {"duration_s": traj.duration,
                           "modes": [list(m) for m in traj.modes],
                           "durations_s": traj.durations.tolist(),
                           "heuristic_time_to_goal_s": warm.metrics["time_to_goal"],
                           "trajectory": traj.as_dict()}
    # one run, stopped once the executor holds the goal and the nominal schedule (with
    # the margin) has elapsed; re-plans make the time unknown, time_limit (floored to whole
    # control periods) bounds it
    t_first = min(time_limit, 1.5 * plan.duration + margin)
    def until(t, q, qd, m):
        if progress is not None:
            progress(t)
        if tracker is not None:
            return tracker.plan_at_end(m, t) and t >= t_first - 1e-9
        return m.done and t >= t_first - 1e-9

    res = simulate(plant or arm, ctrl, q0=q0, duration=total * dt_control, dt_control=dt_control,
                   meta=meta, until=until)
    mem = res.memory
    metrics = measure_run(res, plan.goal, torque_limit=arm.actuation.torque_limit_array,
                          peak=mem.peak)
    done = bool(mem.done) if tracker is None else bool(
        tracker.plan_at_end(mem, float(res.t[-1])))
    metrics.update(replans=int(mem.cycle), executor_done=done)
    if planner == "optimal":
        metrics.update(optimal_duration=meta["optimal"]["duration_s"],
                       heuristic_time_to_goal=meta["optimal"]["heuristic_time_to_goal_s"])
    res.status = goal_status(res, arm, metrics, GOAL_TOL)
    return PTPRun(res, plan, executed_schedule(mem.events, float(res.t[-1])), metrics)


def goal_status(res: SimResult, arm, metrics: dict, tol: float):
    """The :class:`~passivearm.sim.status.RunStatus` of a point-to-point run: the engine
    events (saturation, singularity) and, when the goal was missed, a ``goal_missed`` event
    with the tip error against ``tol`` (m)."""
    base = assess(res, torque_limit=arm.actuation.torque_limit_array)
    ok = bool(metrics["success"])
    events = list(base.events)
    if not ok:
        events.append(Event("goal_missed", float(res.t[-1]), {
            "tip_error_m": float(metrics["tip_error"]), "tol_m": float(tol),
            "max_speed": float(metrics["max_speed"])}))
    msg = (f"goal reached: tip within {tol:g} m, at rest" if ok else
           f"task NOT achieved: goal missed by {metrics['tip_error']:.3g} m (tol {tol:g} m)")
    return RunStatus("achieved" if ok else "goal_missed", ok, tuple(events),
                     (float(metrics["tip_error"]),), (float(tol),), base.t_settle, msg)
